"""``rigctl sensitivity`` and ``rigctl uncertainty``: design studies with a written report.

Each command writes ``report.md``, its PNG plots and ``results.json`` under
``out/<UTC timestamp>/`` (or ``--out DIR``) and prints the report path. Speeds on the
command line are in km/h. Parallel runs go through ``rig_studies.executors.execute``:
a local process pool by default (``--workers``), a Dask scheduler with
``--scheduler tcp://HOST:PORT``, or a loopback-only Dask LocalCluster with
``--dask-local N``.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import time
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from rig_cli.common import add_vehicle_arguments, guard, parse_overrides

KMH = 3.6


def register(subparsers: Any) -> None:
    """Add ``sensitivity`` and ``uncertainty`` to an argparse subparsers object."""
    p = subparsers.add_parser(
        "sensitivity",
        help="local (seed 000 Eq. 5.1) and global Sobol (seed 002 Table 2) sensitivity",
        description="Local sensitivity S = (dVc/Vc)/(dx/x) of the linear critical speed to "
        "every suspension parameter over decades (seed 000 Figs 10-14); with --global, "
        "Sobol indices of the critical speed over seed 002 Table 2; with --time-domain, "
        "Sobol indices of EN 14363 A_high / Sperling W_low through a cross-validated "
        "surrogate. Writes a markdown report with plots.",
    )
    _common(p)
    p.add_argument(
        "--params",
        default="",
        metavar="K1,K2",
        help="comma-separated parameter keys for the local study (default: every "
        "non-zero suspension stiffness and damping)",
    )
    p.add_argument("--decades-below", type=float, default=2.0, help="sweep from nominal·10^-D")
    p.add_argument("--decades-above", type=float, default=2.0, help="sweep to nominal·10^+D")
    p.add_argument("--points", type=int, default=21, help="sweep points per parameter")
    p.add_argument(
        "--rel-step",
        type=float,
        default=0.05,
        help="relative step of S at nominal (central difference, default 0.05)",
    )
    p.add_argument(
        "--speed-max",
        type=float,
        default=2160.0,
        metavar="KMH",
        help="critical-speed search up to (km/h, default 2160 = 600 m/s)",
    )
    p.add_argument("--no-local", action="store_true", help="skip the local study")
    p.add_argument(
        "--global",
        dest="do_global",
        action="store_true",
        help="Sobol indices of the linear critical speed over seed 002 Table 2",
    )
    p.add_argument(
        "--sobol-n",
        type=int,
        default=256,
        help="Sobol base sample size (power of 2; n·(d+2) evaluations)",
    )
    p.add_argument(
        "--time-domain",
        default="",
        metavar="A_high,W_low",
        help="also time-domain indices through a surrogate (seed 002 Table 1)",
    )
    p.add_argument(
        "--train", type=int, default=300, help="LHS runs per time-domain index (seed 002: 300)"
    )
    p.add_argument(
        "--duration",
        type=float,
        default=5.0,
        help="simulated seconds per time-domain run (5 s: 556 m at 400 km/h, 347 m at 250)",
    )
    p.add_argument("--surrogate", choices=("auto", "gp", "svr", "quadratic"), default="auto")
    p.add_argument(
        "--log-output",
        action="store_true",
        help="surrogate and Sobol indices of ln(index) for every output (default: ln A_high, "
        "W_low as it is; global_sensitivity.LOG_OUTPUT)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=_sensitivity)

    p = subparsers.add_parser(
        "uncertainty",
        help="Monte Carlo reliability: 15 %% parameter scatter, exceedance probabilities",
        description="Monte Carlo (seed 003): suspension parameters ~ normal, std REL_STD of "
        "nominal, truncated at 0; N hardware-loop runs on the rig (or the linear critical "
        "speed only, --response linear); distributions of Y/Q, lateral Sperling, peak "
        "accelerations, EN 14363 hunting alarms, exceedance probabilities with Wilson 95 %% "
        "intervals, convergence in N. Writes a markdown report with plots.",
    )
    _common(p)
    p.add_argument("-n", "--runs", type=int, default=100, help="number of Monte Carlo runs")
    p.add_argument("--rel-std", type=float, default=0.15, help="relative std (default 0.15)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--params",
        default="",
        metavar="K1,K2",
        help="sampled keys (default: every non-zero suspension stiffness/damping)",
    )
    p.add_argument(
        "--response",
        choices=("time", "linear"),
        default="time",
        help="time: hardware-loop runs; linear: linear critical speed only",
    )
    p.add_argument("--speed", type=float, default=300.0, metavar="KMH", help="roller speed")
    p.add_argument("--duration", type=float, default=3.0, help="simulated seconds per run")
    p.add_argument("--discard", type=float, default=0.5, help="start-up seconds dropped")
    p.add_argument(
        "--excitation",
        default="random_german_low",
        help="roller excitation (config/excitation name, YAML file or mapping)",
    )
    p.add_argument(
        "--strategy",
        default="passive_on",
        help="damper_ctrl strategy (hybrid, skyhook, passive_off, passive_on, ...)",
    )
    p.add_argument(
        "--initial-lateral",
        type=float,
        default=0.0,
        metavar="M",
        help="initial wheelset lateral displacement (m)",
    )
    p.add_argument("--confidence", type=float, default=0.95)
    p.set_defaults(func=_uncertainty)


def _common(p: argparse.ArgumentParser) -> None:
    add_vehicle_arguments(p, "fixed parameter override (repeatable)")
    p.add_argument(
        "--out", default=None, metavar="DIR", help="report directory (default out/<UTC timestamp>/)"
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        help="process-pool size (default: usable CPUs; 1 = this process)",
    )
    p.add_argument(
        "--scheduler", default=None, metavar="tcp://HOST:PORT", help="run on this Dask scheduler"
    )
    p.add_argument(
        "--dask-local",
        type=int,
        default=0,
        metavar="N",
        help="start a loopback-only Dask LocalCluster with N worker processes",
    )
    p.add_argument("--progress", action="store_true", help="progress bar on stderr")


def _out_dir(args) -> Path:
    if args.out:
        d = Path(args.out)
    else:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")  # noqa: UP017 (py3.10)
        d = Path("out") / stamp
    d.mkdir(parents=True, exist_ok=True)
    return d


@contextlib.contextmanager
def _scheduler(args):
    if args.scheduler:
        yield args.scheduler
        return
    if args.dask_local:
        from dask.distributed import Client, LocalCluster

        cluster = LocalCluster(
            host="127.0.0.1",
            n_workers=args.dask_local,
            processes=True,
            threads_per_worker=1,
            dashboard_address=None,
        )
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
            cluster.close()
        return
    yield None


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    return str(o)


def _vehicle_arg(args) -> tuple[Any, str]:
    """The vehicle with --set applied, and a YAML path for time-domain runs."""
    from rig_sim.core.vehicle import load_vehicle

    overrides = parse_overrides(args.overrides)
    return load_vehicle(args.vehicle, overrides), args.vehicle


@guard
def _sensitivity(args: argparse.Namespace) -> int:
    """Local study, optional global Sobol (direct and surrogate), report."""
    from rig_studies import global_sensitivity as gs

    vehicle, vehicle_name = _vehicle_arg(args)
    out = _out_dir(args)
    parts: list[str] = []
    data: dict[str, Any] = {"vehicle": vehicle.name, "overrides": parse_overrides(args.overrides)}
    with _scheduler(args) as sched:
        if not args.no_local:
            parts.append(_local_sensitivity(args, vehicle, out, sched, data))
        sobols, gparts = [], []
        if args.do_global:
            sobols.append(_critical_speed_sobol(args, vehicle, sched, gparts, data))
        for output in [o.strip() for o in args.time_domain.split(",") if o.strip()]:
            if output not in ("A_high", "W_low"):
                raise ValueError(f"--time-domain takes A_high and/or W_low, got {output!r}")
            sobol = _time_domain_sobol(args, output, vehicle_name, out, sched, gparts, data)
            if sobol is not None:  # withheld below Q2_MIN: no bars in the plot either
                sobols.append(sobol)
        if sobols:
            gs.plot_indices(sobols, out / "sobol_indices.png")
        if gparts:
            parts.append(_global_markdown(sobols, gparts))
    (out / "report.md").write_text("\n\n".join(parts) + "\n", encoding="utf-8")
    (out / "results.json").write_text(json.dumps(data, indent=1, default=_json_default))
    print(f"report: {out / 'report.md'}")
    return 0


def _local_sensitivity(args, vehicle, out: Path, sched, data: dict[str, Any]) -> str:
    """The local study (seed 000 Figs 10-14): its plots, its section, its results."""
    from rig_studies import sensitivity as ls

    keys = [k.strip() for k in args.params.split(",") if k.strip()] or None
    study = ls.run_local_study(
        vehicle,
        keys,
        decades_below=args.decades_below,
        decades_above=args.decades_above,
        points=args.points,
        rel_step=args.rel_step,
        v_max=args.speed_max / KMH,
        scheduler=sched,
        max_workers=args.workers,
        progress=args.progress,
    )
    ls.plot_sweeps(study, out / "critical_speed_vs_parameter.png")
    ls.plot_sweeps(study, out / "sensitivity_vs_parameter.png", what="sensitivity")
    ls.plot_average_bar(study, out / "average_sensitivity.png")
    plots = {
        "critical speed vs parameter (Figs 10-11)": "critical_speed_vs_parameter.png",
        "sensitivity vs parameter (Figs 12-13)": "sensitivity_vs_parameter.png",
        "average sensitivity (seed 000 Fig. 14)": "average_sensitivity.png",
    }
    data["local"] = {
        "nominal_critical_speed_kmh": study.nominal_critical_speed_mps * KMH,
        "wall_time_s": study.wall_time_s,
        "dominant_average": study.dominant(2, "average"),
        "dominant_local": study.dominant(2, "local"),
        "parameters": {
            s.key: {
                "nominal": s.nominal,
                "S_nominal": s.local_sensitivity,
                "mean_abs_S": s.mean_abs_sensitivity,
                "values": s.values,
                "critical_speed_kmh": s.critical_speed_mps * KMH,
                "S": s.sensitivity,
            }
            for s in study.sweeps
        },
    }
    print(
        f"local study: {study.wall_time_s:.1f} s; dominant (mean |S|): "
        f"{', '.join(ls.short_name(k) for k in study.dominant(2))}"
    )
    return ls.report_markdown(study, plots)


def _critical_speed_sobol(args, vehicle, sched, gparts: list[str], data: dict[str, Any]):
    """Sobol indices of the linear critical speed, computed directly (no surrogate)."""
    from rig_studies import global_sensitivity as gs
    from rig_studies import sensitivity as ls

    t0 = time.perf_counter()
    r = gs.critical_speed_indices(
        vehicle,
        n=args.sobol_n,
        seed=args.seed,
        v_max=args.speed_max / KMH,
        scheduler=sched,
        max_workers=args.workers,
        progress=args.progress,
    )
    gparts += gs.sobol_table(r)
    data["sobol_critical_speed"] = r.as_dict()
    print(
        f"Sobol, critical speed: {time.perf_counter() - t0:.1f} s; ranking (S_T): "
        f"{', '.join(ls.short_name(k) for k in r.ranking())}"
    )
    return r


def _time_domain_sobol(args, output: str, vehicle_name: str, out: Path, sched,
                       gparts: list[str], data: dict[str, Any]):  # fmt: skip
    """Sobol indices of a time-domain response (A_high or W_low) through a surrogate
    trained on batched runs, with its cross-validation."""
    from rig_studies import global_sensitivity as gs
    from rig_studies.surrogates import Q2_MIN

    scenario, metric = gs.default_time_scenarios(
        args.duration, vehicle_name, parse_overrides(args.overrides)
    )[output]
    st = gs.time_domain_indices(
        output,
        scenario=scenario,
        metric=metric,
        n_train=args.train,
        duration_s=args.duration,
        surrogate=args.surrogate,
        log_output=True if args.log_output else None,
        seed=args.seed,
        scheduler=sched,
        max_workers=args.workers,
        progress=args.progress,
    )
    png = f"surrogate_cv_{output}.png"
    gs.plot_cv(st, out / png)
    gparts += gs.surrogate_section(st) + [f"![surrogate CV and learning curve {output}]({png})", ""]
    q2 = st.cv[st.chosen].q2
    data[f"sobol_{output}"] = {
        "sobol": st.sobol.as_dict() if st.trusted else None,
        "withheld": None if st.trusted else f"CV Q² {q2:.3f} < {Q2_MIN}",
        "design": st.design,
        "values": st.values,
        "chosen": st.chosen,
        "cv": {k: {"q2": v.q2, "rmse": v.rmse} for k, v in st.cv.items()},
        "learning_curve": st.learning_curve,
        "inert": st.inert,
    }
    verdict = "indices" if st.trusted else f"indices withheld (below {Q2_MIN})"
    print(f"Sobol, {output} via {st.chosen}: Q2 = {q2:.3f}; {verdict}")
    return st.sobol if st.trusted else None


def _global_markdown(sobols: list, gparts: list[str]) -> str:
    """The global section: method, each output's table, the dominant parameters."""
    from rig_studies import global_sensitivity as gs
    from rig_studies import sensitivity as ls

    return "\n".join(
        [
            "# Global (Sobol) sensitivity over seed 002 Table 2",
            "",
            "Uniform sampling over the Table 2 ranges; scipy.stats.sobol_indices "
            "(Saltelli 2010), 95 % bootstrap intervals.",
            "",
            *gparts,
            "## Dominant parameters",
            "",
            *[
                f"- {r.output}: total-index ranking "
                f"{', '.join(ls.short_name(k) for k in r.ranking())}"
                for r in sobols
            ],
            f"- {gs.SEED002_FINDING}.",
            "",
            "![Sobol indices](sobol_indices.png)",
            "",
        ]
    )


@guard
def _uncertainty(args: argparse.Namespace) -> int:
    """Monte Carlo reliability study and report."""
    from rig_studies import reliability as rl

    if args.runs < 1:
        raise ValueError(f"--runs must be >= 1, got {args.runs}")
    vehicle, vehicle_name = _vehicle_arg(args)
    overrides = tuple(sorted(parse_overrides(args.overrides).items()))
    scenario = rl.Scenario(
        vehicle=vehicle_name,
        speed_kmh=args.speed,
        duration_s=args.duration,
        discard_s=args.discard,
        excitation=args.excitation,
        strategy=args.strategy,
        initial_wheelset_lateral_m=args.initial_lateral,
        overrides=overrides,
    )
    keys = [k.strip() for k in args.params.split(",") if k.strip()] or None
    out = _out_dir(args)
    with _scheduler(args) as sched:
        res = rl.run_reliability(
            scenario,
            args.runs,
            keys=keys,
            rel_std=args.rel_std,
            seed=args.seed,
            response=args.response,
            scheduler=sched,
            max_workers=args.workers,
            progress=args.progress,
        )
    if args.dask_local:
        res.executor = f"Dask LocalCluster ({args.dask_local} workers)"
    rl.plot_distributions(res, out / "distributions.png")
    plots = {"distributions": "distributions.png"}
    if res.n >= 10:
        rl.plot_convergence(res, out / "convergence.png")
        plots["convergence in N"] = "convergence.png"
    (out / "report.md").write_text(
        rl.report_markdown(res, plots=plots, confidence=args.confidence) + "\n", encoding="utf-8"
    )
    exc = res.exceedances(confidence=args.confidence)
    data = {
        "settings": res.settings,
        "keys": res.keys,
        "nominal": res.nominal,
        "rel_std": res.rel_std,
        "seed": res.seed,
        "n": res.n,
        "executor": res.executor,
        "wall_time_s": res.wall_time_s,
        "samples": res.samples,
        "outputs": res.outputs,
        "summary": {m: res.summary(m) for m in res.metrics()},
        "exceedances": [e.__dict__ for e in exc],
    }
    (out / "results.json").write_text(json.dumps(data, indent=1, default=_json_default))
    print(f"{res.n} runs in {res.wall_time_s:.1f} s ({res.executor})")
    for e in exc:
        if e.n:
            print(
                f"P({e.metric} > {e.limit:g}) = {e.probability:.4f} "
                f"[{e.ci_low:.4f}, {e.ci_high:.4f}] ({e.count}/{e.n})"
            )
    print(f"report: {out / 'report.md'}")
    return 0 if all(math.isfinite(e.probability) or e.n == 0 for e in exc) else 1
