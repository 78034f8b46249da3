"""Performance benchmark of the direct (no-ROS) path: every figure with its baseline beside
it, both measured in this run on this machine (medians of repeats).

Figures
1. direct mode, default vehicle (high_speed_train), four MR dampers, nonlinear contact,
   1 kHz control, RK4 with 4 sub-steps, 3 mm initial disturbance at 300 km/h:
   real-time factor of ``ensemble.run_direct`` (the fused compiled loop that campaigns,
   sweeps and reliability runs use, every step recorded) and of ``DirectLoop.run`` (the
   per-step stations, as the ROS nodes compose them: same kernels, same numbers);
   baseline: the pre-optimisation pure-numpy RK4 period of the same model
   (bench/reference_numpy.py), step only, against the compiled step only;
2. ensemble throughput (Monte Carlo of 64 parameter sets, ``ensemble.run_ensemble``,
   batched 16 runs at a time): 10 s each, simulated seconds per wall second in one process
   and on all cores (wall time includes building every run and, on all cores, starting the
   worker pool); baseline the same runs one at a time through ``fused_run``;
3. critical-speed sweep: eigen-solves per second (``stability.least_damping_ratio`` over
   200 speeds, fresh model: assembly of A(V) + eigenvalues + damping ratios), baseline the
   bare ``numpy.linalg.eigvals`` of the same, pre-assembled matrices (the LAPACK floor);
4. damper control period: four dampers + current driver + controller through the public
   classes (µs), baseline the old numpy damper bank period alone;
5. first-call JIT cost: import + compile with an empty numba cache, and with the cache;
6. the Monte Carlo study as ``rigctl uncertainty --response time`` runs it (256 runs x
   10 s: build, run, indices, linear critical speed of each sample), batched on all
   cores, baseline the same samples one run at a time in one process.

Usage: python bench/bench_perf.py [--quick] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

DEFAULT_RUN = {"rig_sim": {"speed_kmh": 300.0, "initial_wheelset_lateral_m": 0.003}}


def _median(fn, repeats: int) -> float:
    return statistics.median(fn() for _ in range(repeats))


def direct_rtf(n_steps: int, repeats: int) -> dict[str, float]:
    from rig_loop.composition import loop_parameters
    from rig_loop.direct import DirectLoop
    from rig_loop.ensemble import run_direct

    def station_path(clock=time.perf_counter) -> float:
        loop = DirectLoop(loop_parameters(overrides=DEFAULT_RUN))
        t0 = clock()
        loop.run(n_steps)
        return n_steps * loop.period_s / (clock() - t0)

    def fused(clock=time.perf_counter) -> float:
        loop = DirectLoop(loop_parameters(overrides=DEFAULT_RUN))
        t0 = clock()
        run_direct(loop, 5 * n_steps)
        return 5 * n_steps * loop.period_s / (clock() - t0)

    return {
        "direct_rtf": _median(station_path, repeats),
        "direct_rtf_cpu": _median(lambda: station_path(time.process_time), repeats),
        "fused_rtf": _median(fused, repeats),
        # CPU time of this process: what the run costs, without the time other jobs on a
        # shared machine took from it
        "fused_rtf_cpu": _median(lambda: fused(time.process_time), repeats),
    }


def step_rtf(n_steps: int, repeats: int) -> dict[str, float]:
    """Compiled simulator step vs the old numpy step, same model, same forces (step only)."""
    from bench.reference_numpy import NumpyRK4
    from rig_sim.core.simulator import RigSimulator
    from rig_sim.core.vehicle import load_vehicle

    forces = np.random.default_rng(0).normal(0.0, 2000.0, (n_steps, 4))

    def make():
        sim = RigSimulator(load_vehicle("high_speed_train"), speed_mps=300 / 3.6)
        sim.perturb(0.003)
        return sim

    def compiled() -> float:
        sim = make()
        t0 = time.perf_counter()
        for f in forces:
            sim.step(f)
        return n_steps * 1e-3 / (time.perf_counter() - t0)

    def reference() -> float:
        ref = NumpyRK4(make())
        t0 = time.perf_counter()
        for f in forces:
            ref.step(f)
        return n_steps * 1e-3 / (time.perf_counter() - t0)

    return {"step_rtf": _median(compiled, repeats), "numpy_step_rtf": _median(reference, repeats)}


def ensemble_throughput(n_runs: int, seconds: float, repeats: int) -> dict[str, float]:
    """Simulated seconds per wall second of a Monte Carlo batch (``run_ensemble``): in one
    process and on all cores, end to end (building the runs and, on all cores, starting the
    pool included); baseline the same runs one at a time (``fused_run``) in one process."""
    from rig_loop.composition import loop_parameters
    from rig_loop.direct import DirectLoop
    from rig_loop.ensemble import fused_run, monte_carlo_sets, parsed_once, run_ensemble

    sets = monte_carlo_sets(n_runs, seed=1)
    n_steps = round(seconds / 1e-3)
    cores = os.cpu_count() or 1
    run_ensemble(sets[:4], 2, workers=1)  # load the compiled loops in this process

    cpu_rates: list[float] = []

    def rate(workers: int) -> float:
        t0, c0 = time.perf_counter(), time.process_time()
        run_ensemble(sets, n_steps, workers=workers, record_every=10)
        if workers > 1:  # the workers are threads: the process's CPU time covers them
            cpu_rates.append(n_runs * seconds / (time.process_time() - c0))
        return n_runs * seconds / (time.perf_counter() - t0)

    def one_at_a_time() -> float:
        t0 = time.perf_counter()
        with parsed_once():
            loops = [DirectLoop(loop_parameters(None, s)) for s in sets]
        for loop in loops:
            fused_run(loop, n_steps, record_every=10)
        return n_runs * seconds / (time.perf_counter() - t0)

    return {
        "ensemble_1proc": _median(lambda: rate(1), repeats),
        "ensemble_all": _median(lambda: rate(cores), repeats),
        "ensemble_cpu": float(np.median(cpu_rates)) * cores,
        "ensemble_unbatched": _median(one_at_a_time, 1),
        "cores": cores,
        "ensemble_runs": n_runs,
        "ensemble_seconds": seconds,
    }


def monte_carlo_study_rate(n_runs: int, seconds: float) -> dict[str, float]:
    """Simulated seconds per wall second of ``rigctl uncertainty --response time``'s code
    path (reliability.monte_carlo with the time-domain response: build, run, indices and
    linear critical speed of each sample): batched on every core, against one run at a
    time in this process, the same samples (issue 18, item 1)."""
    from rig_studies import reliability as rl

    cores = len(os.sched_getaffinity(0))
    scenario = rl.Scenario(duration_s=seconds, discard_s=min(0.5, seconds / 4))
    nominal = rl.default_parameters(scenario.vehicle)

    def rate(**how) -> float:
        t0 = time.perf_counter()
        rl.monte_carlo(rl._time_domain_response, nominal, n_runs, context=scenario, **how)
        return n_runs * seconds / (time.perf_counter() - t0)

    rate(max_workers=1, fn_many=rl._time_domain_response_many)  # compiled loops loaded
    return {
        "mc_study_batched": rate(max_workers=cores, fn_many=rl._time_domain_response_many),
        "mc_study_one_at_a_time": rate(max_workers=1),
        "mc_study_runs": n_runs,
        "mc_study_seconds": seconds,
    }


def eigen_rate(n_speeds: int, repeats: int) -> dict[str, float]:
    from rig_sim.core.stability import least_damping_ratio
    from rig_sim.core.vehicle import build_model, load_vehicle

    speeds = np.linspace(5.0, 250.0, n_speeds)

    def ours() -> float:
        model = build_model(load_vehicle("high_speed_train"))
        t0 = time.perf_counter()
        for V in speeds:
            least_damping_ratio(model, float(V))
        return n_speeds / (time.perf_counter() - t0)

    def bare() -> float:
        model = build_model(load_vehicle("high_speed_train"))
        mats = [model.state_matrix(float(V)) for V in speeds]
        t0 = time.perf_counter()
        for A in mats:
            np.linalg.eigvals(A)
        return n_speeds / (time.perf_counter() - t0)

    return {"eig_per_s": _median(ours, repeats), "bare_eig_per_s": _median(bare, repeats)}


def damper_cost(periods: int, repeats: int) -> dict[str, float]:
    from bench.bench_damper import period_cost_us
    from bench.reference_numpy import NumpyLargeScaleBank
    from damper_ctrl.core.mr_damper import MRDamperBank, load_damper

    params = load_damper("railway_secondary_lateral")
    t = np.arange(periods) * 1e-3
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t[:, None] + np.arange(4))
    v = np.gradient(x, 1e-3, axis=0)
    cur = np.full(4, 0.8)

    def bank_cost(bank) -> float:
        t0 = time.perf_counter()
        for k in range(periods):
            bank.step(x[k], v[k], cur)
        return (time.perf_counter() - t0) / periods * 1e6

    return {
        "period_us": period_cost_us(periods=periods, repeats=repeats),
        "bank_us": _median(lambda: bank_cost(MRDamperBank(params, 4)), repeats),
        "numpy_bank_us": _median(lambda: bank_cost(NumpyLargeScaleBank(params, 4)), repeats),
    }


def jit_cost() -> dict[str, float]:
    """Wall time of import + first run in a fresh interpreter: empty cache, then cached."""
    code = (
        "import time; t = time.perf_counter()\n"
        "from rig_loop.ensemble import run_one\n"
        "run_one(None, 2)\n"
        "print(time.perf_counter() - t)\n"
    )
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        for key in ("jit_cold_s", "jit_cached_s"):
            res = subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, text=True, cwd=ROOT
            )
            if res.returncode:
                raise RuntimeError(res.stderr)
            out[key] = float(res.stdout.split()[-1])
    return out


def measure(quick: bool = False) -> dict[str, float]:
    reps = 3
    res: dict[str, float] = {}
    res.update(jit_cost())
    res.update(direct_rtf(1000 if quick else 3000, reps))
    res.update(step_rtf(1000 if quick else 3000, reps))
    res.update(ensemble_throughput(16 if quick else 64, 0.5 if quick else 10.0, 1 if quick else 3))
    res.update(monte_carlo_study_rate(16 if quick else 256, 0.5 if quick else 10.0))
    res.update(eigen_rate(200, reps))
    res.update(damper_cost(2000 if quick else 5000, reps))
    res["load_average"] = os.getloadavg()[0]
    return res


def rows(r: dict[str, float]) -> list[tuple[str, str, str]]:
    """(figure, value, baseline) rows of the report and the README table."""
    c = int(r["cores"])
    return [
        ("direct run, real-time factor (run_direct: fused compiled loop, every step recorded)",
         f"{r['fused_rtf']:.1f}x", "target 50x"),
        ("same, CPU time of the process (load-independent)", f"{r['fused_rtf_cpu']:.1f}x",
         "-"),
        ("same run through DirectLoop.run (per-step stations, as the ROS nodes compose them)",
         f"{r['direct_rtf']:.1f}x", f"CPU {r['direct_rtf_cpu']:.1f}x"),
        ("simulator step only, real-time factor (compiled RK4)", f"{r['step_rtf']:.1f}x",
         f"{r['numpy_step_rtf']:.1f}x old numpy RK4 step"),
        (f"ensemble {int(r['ensemble_runs'])} runs x {r['ensemble_seconds']:g} s, "
         f"all {c} cores [sim-s/wall-s]", f"{r['ensemble_all']:.0f}", "target 1000"),
        ("same, per CPU-second of the process x cores (load-independent)",
         f"{r['ensemble_cpu']:.0f}", "estimate for an idle machine"),
        ("same, in one process (batches of 16 runs)", f"{r['ensemble_1proc']:.0f}",
         f"{r['ensemble_unbatched']:.0f} one run at a time"),
        (f"Monte Carlo {int(r['mc_study_runs'])} runs x {r['mc_study_seconds']:g} s through "
         f"rigctl uncertainty's code path, all {c} cores [sim-s/wall-s]",
         f"{r['mc_study_batched']:.0f}",
         f"{r['mc_study_one_at_a_time']:.0f} one run at a time; target 5x it and 1000"),
        ("critical-speed sweep, eigen-solves per second", f"{r['eig_per_s']:.0f}",
         f"{r['bare_eig_per_s']:.0f} bare numpy eigvals"),
        ("damper control period, 4 dampers + driver + controller [us]",
         f"{r['period_us']:.1f}", "-"),
        ("damper bank period alone [us]", f"{r['bank_us']:.1f}",
         f"{r['numpy_bank_us']:.1f} old numpy bank"),
        ("first call: import + JIT [s]", f"{r['jit_cold_s']:.1f} (empty cache)",
         f"{r['jit_cached_s']:.2f} cached"),
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="shorter runs (a smoke test)")
    p.add_argument("--json", help="also write the figures to this JSON file")
    args = p.parse_args(argv)
    r = measure(args.quick)
    width = max(len(f) for f, _, _ in rows(r))
    for figure, value, base in rows(r):
        print(f"  {figure:<{width}}  {value:>18}   (baseline: {base})")
    print(f"  (1-minute load average during the run: {r['load_average']:.1f} on "
          f"{int(r['cores'])} cores)")  # fmt: skip
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
