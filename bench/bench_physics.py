"""Benchmark of the rig_sim physics core (no ROS).

Prints
1. the time-domain real-time factor: default vehicle (high_speed_train), nonlinear contact
   (creep saturation + flange), 1 kHz control exchange with its physics sub-steps, four MR
   damper forces held as inputs each step, hunting-free run at 300 km/h after a 3 mm
   disturbance; also for 1 and 2 sub-steps and the exponential integrator;
2. the wall time of a full linear critical-speed sweep over 200 speeds (eigenvalues,
   mode tracking, brentq refinement) and the critical speeds it finds.

Usage: python bench/bench_physics.py [--seconds 5] [--vehicle NAME]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from rig_sim.core.simulator import RigSimulator
from rig_sim.core.stability import critical_speeds, track_modes
from rig_sim.core.vehicle import build_model, load_vehicle


def real_time_factor(
    vehicle_name: str,
    seconds: float,
    substeps: int,
    integrator: str = "rk4",
    with_sensors: bool = True,
) -> float:
    """Simulated seconds per wall second for one configuration."""
    vehicle = load_vehicle(vehicle_name)
    sim = RigSimulator(
        vehicle,
        speed_mps=300 / 3.6,
        control_period_s=1e-3,
        physics_substeps=substeps,
        nonlinear_contact=True,
        integrator=integrator,
    )
    sim.perturb(0.003)
    rng = np.random.default_rng(0)
    forces = rng.normal(0.0, 2000.0, (round(seconds / sim.control_period_s), len(sim.damper_names)))
    t0 = time.perf_counter()
    for f in forces:
        sim.step(f)
        if with_sensors:
            sim.sensors()
    wall = time.perf_counter() - t0
    return seconds / wall


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--seconds", type=float, default=5.0, help="simulated seconds per run (default 5)"
    )
    p.add_argument("--vehicle", default="high_speed_train")
    args = p.parse_args()
    print(
        f"vehicle {args.vehicle}, 1 kHz control exchange, nonlinear contact, 4 damper forces held"
    )
    for substeps, integ in ((4, "rk4"), (2, "rk4"), (1, "rk4"), (4, "etd2"), (1, "etd2")):
        rtf = real_time_factor(args.vehicle, args.seconds, substeps, integ)
        tag = " (default)" if (substeps, integ) == (4, "rk4") else ""
        print(
            f"  real-time factor {rtf:6.1f}x  integrator={integ}, physics_substeps={substeps}{tag}"
            " (step + sensors per control period)"
        )
    rtf = real_time_factor(args.vehicle, args.seconds, 4, "rk4", with_sensors=False)
    print(
        f"  real-time factor {rtf:6.1f}x  integrator=rk4, physics_substeps=4, step only, no sensors"
    )
    speeds = np.linspace(5.0, 250.0, 200)
    t0 = time.perf_counter()
    track_modes(build_model(load_vehicle(args.vehicle)), speeds)  # fresh model: no cached A(V)
    t_track = time.perf_counter() - t0
    model = build_model(load_vehicle(args.vehicle))
    t0 = time.perf_counter()
    res = critical_speeds(model, 5.0, 250.0, n_grid=200)
    t_crit = time.perf_counter() - t0
    print(
        f"critical-speed sweep over 200 speeds (5-250 m/s): {t_crit:.2f} s "
        f"(eigen + tracking + brentq); mode tracking alone {t_track:.2f} s"
    )
    vc = (
        "stable"
        if res.overall_mps is None
        else f"{res.overall_mps * 3.6:.1f} km/h ({res.limiting_mode})"
    )
    print(f"  overall linear critical speed: {vc}")
    for name, v in list(res.per_mode.items())[:8]:
        print(f"    {v * 3.6:8.1f} km/h  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
