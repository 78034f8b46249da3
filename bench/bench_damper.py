"""Benchmark of the damper_ctrl core: cost of one control period, railway-set peak forces.

Run: ``python bench/bench_damper.py [--periods N]`` from the repository root.

One control period = SemiActiveController.update (sensor mapping, velocity estimator,
hybrid law, dissipativity clip, force-to-current inverse) + CurrentDriver.command/step +
MRDamperBank.step for four dampers, exactly what the direct (no-ROS) loop calls per 1 ms.
"""

from __future__ import annotations

import argparse
import math
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from damper_ctrl.core.control_laws import SemiActiveController  # noqa: E402
from damper_ctrl.core.driver import CurrentDriver  # noqa: E402
from damper_ctrl.core.mr_damper import MRDamperBank, harmonic_loops, load_damper  # noqa: E402


def period_cost_us(
    damper: str = "railway_secondary_lateral",
    strategy: str = "hybrid",
    variant: str = "continuous",
    periods: int = 5000,
    repeats: int = 5,
) -> float:
    """Median wall time (us) of one 1 ms control period of 4 dampers + driver + controller."""
    params = load_damper(damper)
    T = 1e-3
    imax = params.max_current_a
    ctrl = SemiActiveController(
        strategy=strategy,
        variant=variant,
        skyhook_damping_ns_per_m=150e3,
        groundhook_damping_ns_per_m=150e3,
        max_current_a=imax,
        damper=params,
        period_s=T,
    )
    drv = CurrentDriver(
        4,
        time_constant_s=0.01,
        max_current_a=imax,
        slew_rate_a_per_s=150.0,
        watchdog_timeout_s=0.02,
        period_s=T,
    )
    bank = MRDamperBank(params, 4, control_period_s=T)
    # synthetic but representative signals: carbody sway 1 Hz, bogie hunting 6 Hz
    t = np.arange(periods) * T
    ph = np.array([0.0, 0.3, 1.1, 1.4])
    y_c = 0.01 * np.sin(2 * np.pi * 1.0 * t[:, None] + ph)
    y_b = 0.004 * np.sin(2 * np.pi * 6.0 * t[:, None] + ph)
    stroke = y_c - y_b
    rate = np.gradient(stroke, T, axis=0)
    acc_b = -((2 * np.pi * 6.0) ** 2) * y_b
    acc_c = -((2 * np.pi * 1.0) ** 2) * y_c
    bogie_sensors = np.repeat(acc_b[:, [0, 2]], 2, axis=1)  # [front_end, rear_end] per bogie
    carbody_sensors = np.column_stack([acc_c[:, 0], 0.5 * (acc_c[:, 0] + acc_c[:, 2]), acc_c[:, 2]])
    samples = []
    for _ in range(repeats):
        ctrl.reset()
        drv.reset()
        bank.reset()
        t0 = time.perf_counter()
        for k in range(periods):
            cmd = ctrl.update(bogie_sensors[k], carbody_sensors[k], rate[k])
            drv.command(cmd, k * T)
            cur = drv.step(k * T)
            bank.step(stroke[k], rate[k], cur)
        samples.append((time.perf_counter() - t0) / periods * 1e6)
    return statistics.median(samples)


def railway_peak_forces(amplitude_m: float = 0.015, peak_rate_m_s: float = 0.1) -> dict:
    """Peak |F| (N) of the railway set at 0, 0.5, 1.0, 1.5 A, harmonic at this peak rate."""
    params = load_damper("railway_secondary_lateral")
    f = peak_rate_m_s / (2 * math.pi * amplitude_m)
    currents = [0.0, 0.5, 1.0, 1.5]
    loops = harmonic_loops(params, amplitude_m, f, currents)
    w = 2 * math.pi * f
    c_eq = loops.energy_per_cycle_j / (math.pi * w * amplitude_m**2)
    return {
        "frequency_hz": f,
        "rows": list(
            zip(currents, loops.peak_force_n, loops.energy_per_cycle_j, c_eq, strict=True)
        ),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--periods", type=int, default=5000)
    args = parser.parse_args(argv)
    print("cost of one 1 ms control period, 4 dampers + current driver + controller:")
    for damper, strategy, variant in (
        ("railway_secondary_lateral", "hybrid", "continuous"),
        ("railway_secondary_lateral", "hybrid", "on_off"),
        ("railway_secondary_lateral", "passive_on", "on_off"),
        ("spencer1997", "hybrid", "continuous"),
    ):
        us = period_cost_us(damper, strategy, variant, periods=args.periods)
        print(f"  {damper:28s} {strategy:>10s}/{variant:<10s} {us:8.1f} us")
    for X, v in ((0.015, 0.1), (0.015, 2 * math.pi * 2.0 * 0.015)):
        res = railway_peak_forces(X, v)
        print(
            f"railway_secondary_lateral, ±{X * 1e3:g} mm at {res['frequency_hz']:.3f} Hz "
            f"(peak stroke rate {v:.3f} m/s):"
        )
        print(f"  {'I (A)':>6} {'peak |F| (kN)':>14} {'E/cycle (J)':>12} {'c_eq (kN s/m)':>14}")
        for i, fp, e, c in res["rows"]:
            print(f"  {i:6.2f} {fp / 1e3:14.2f} {e:12.1f} {c / 1e3:14.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
