"""Test campaigns: a scenario (rig_studies.scenario) expanded into runs, run in parallel
(rig_studies.executors), with each run's metrics and the campaign's result table."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.metrics import (
    G0_MPS2,
    en14363_limit_mps2,
    en14363_simplified,
    limit_cycle_amplitude,
    nadal_check,
    sperling_index,
    uic518_carbody_accel,
)
from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop, Recording
from rig_loop.ensemble import run_direct, run_direct_many
from rig_sim.core.rig_station import bogie_mass_kg
from rig_sim.core.vehicle import load_vehicle
from rig_studies.executors import default_workers, execute_batched
from rig_studies.scenario import Controller, Scenario, excitation_with_seed

# Columns whose values depend on the machine, not on the scenario: excluded when two
# result tables are compared for identity (everything else is bit-reproducible).
TIMING_COLUMNS = ("wall_s",)


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: everything a worker needs (plain, picklable data)."""

    run_id: int
    scenario: str
    speed_kmh: float
    controller: Controller
    seed: int
    parameters: dict[str, dict[str, Any]]
    n_steps: int
    discard_s: float
    tail_s: float
    ros: bool = False
    mcap_path: str | None = None
    history_decimation: int = 5


def expand(
    scenario: Scenario, *, ros: bool = False, mcap_dir: str | Path | None = None
) -> list[RunSpec]:
    """The scenario's runs: speeds × controllers × seeds, in that nesting order."""
    runs = []
    for speed in scenario.speeds_kmh:
        for controller in scenario.controllers:
            for seed in scenario.seeds:
                overrides = {node: dict(v) for node, v in scenario.overrides.items()}
                rig = overrides.setdefault("rig_sim", {})
                rig.update(
                    vehicle=scenario.vehicle,
                    speed_kmh=float(speed),
                    excitation=excitation_with_seed(scenario.excitation, seed),
                    initial_wheelset_lateral_m=scenario.initial_wheelset_lateral_m,
                    nonlinear_contact=scenario.nonlinear_contact,
                )
                overrides.setdefault("damper_ctrl", {}).update(controller.overrides())
                params = loop_parameters(scenario.parameter_file, overrides)
                period = float(params["rig_sim"]["control_period_s"])
                run_id = len(runs)
                mcap = None
                if ros and mcap_dir is not None:
                    mcap = str(Path(mcap_dir) / f"run{run_id:04d}.mcap")
                runs.append(
                    RunSpec(
                        run_id,
                        scenario.name,
                        float(speed),
                        controller,
                        int(seed),
                        params,
                        int(round(scenario.duration_s / period)),
                        scenario.discard_s,
                        scenario.tail_s,
                        ros,
                        mcap,
                        scenario.history_decimation,
                    )
                )
    return runs


def run_recording(
    parameters: dict[str, dict[str, Any]],
    n_steps: int,
    *,
    ros: bool = False,
    mcap_path: str | None = None,
) -> Recording:
    """One run, direct mode or (``ros``) through the real three-node loop in lock-step."""
    if ros:
        from rig_ros.ros_runner import run_lockstep  # lazy: rclpy only on this path

        return run_lockstep(parameters, n_steps, mcap_path=mcap_path)
    return run_direct(DirectLoop(parameters), n_steps)


def ros_available() -> str | None:
    """None when the ROS path can run here, else why not (for a printed note)."""
    try:
        import rclpy  # noqa: F401
        from roller_rig_msgs.msg import RigState  # noqa: F401

        import rig_ros.ros_runner  # noqa: F401
    except Exception as error:  # noqa: BLE001 - any import failure means "no ROS here"
        return f"{type(error).__name__}: {error}"
    return None


def static_wheel_load_n(vehicle) -> float:
    """Static wheel load Q (N): the whole vehicle's weight shared by all its wheels."""
    topo = vehicle.topology
    n_ws = (
        max(1, topo.get("bogies", 0) * topo.get("wheelsets_per_bogie", 1))
        if topo.get("bogies")
        else 1
    )
    mass = vehicle.get("wheelset.mass_kg") * n_ws
    if topo.get("bogies"):
        mass += topo["bogies"] * vehicle.get("bogie.mass_kg")
    if topo.get("carbody"):
        mass += vehicle.get("carbody.mass_kg")
    return mass * G0_MPS2 / (2 * n_ws)


def _nan_on_error(fn, *args, **kwargs):
    try:
        return fn(*args, **kwargs)
    except ValueError:
        return None


def run_metrics(
    recording: Recording, *, vehicle, speed_kmh: float, discard_s: float, tail_s: float
) -> dict[str, Any]:
    """The per-run metrics of REFERENCE.md §3 from one Recording (a flat dict of scalars).

    Acceleration metrics use the record after ``discard_s``; the limit cycle uses the
    last ``tail_s``. Metrics that the record is too short for are NaN (e.g. EN 14363 needs
    100 m of travel after ``discard_s``).
    """
    a = recording.arrays()
    fs = 1.0 / recording.period_s
    n0 = int(round(discard_s * fs))
    bogie = a["bogie_frame_lateral_accel"][n0:]
    car = a["carbody_lateral_accel"][n0:]
    nan = math.nan
    rms_each = np.sqrt(np.mean(bogie**2, axis=0))
    worst = int(np.argmax(rms_each))
    speed_mps = speed_kmh / 3.6
    en = _nan_on_error(en14363_simplified, bogie[:, worst], fs, speed_mps, bogie_mass_kg(vehicle))
    car_centre = car[:, car.shape[1] // 2]
    sperling = _nan_on_error(sperling_index, car_centre, fs, "lateral")
    uic = _nan_on_error(
        uic518_carbody_accel, car_centre, fs, edge_s=min(5.0, 0.1 * car_centre.size / fs)
    )
    q = static_wheel_load_n(vehicle)
    nadal = nadal_check(a["lateral_contact_force"][n0:], q)
    ws = [
        i
        for i, name in enumerate(recording.dof_names)
        if name.startswith("wheelset") and name.endswith(".lateral")
    ]
    cycles = [limit_cycle_amplitude(a["positions"][:, i], fs, tail_s) for i in ws]
    k = int(np.argmax([c.amplitude for c in cycles]))
    lc = cycles[k]
    current = a["coil_current"][n0:]
    return {
        "rms_bogie_accel_mps2": float(rms_each[worst]),
        "rms_bogie_accel_g": float(rms_each[worst] / G0_MPS2),
        "rms_bogie_accel_mean_mps2": float(np.sqrt(np.mean(bogie**2))),
        "en14363_max_rms_mps2": en.max_rms_mps2 if en else nan,
        "en14363_limit_mps2": en14363_limit_mps2(bogie_mass_kg(vehicle)),
        "en14363_f0_hz": en.f0_hz if en else nan,
        "en14363_passed": bool(en.passed) if en else None,
        "sperling_lateral": float(sperling) if sperling is not None else nan,
        "uic518_carbody_mps2": uic.statistic_mps2 if uic else nan,
        "uic518_passed": bool(uic.passed) if uic else None,
        "nadal_max_y_over_q": nadal.max_y_over_q,
        "nadal_passed": bool(nadal.passed),
        "static_wheel_load_n": q,
        "limit_cycle_amplitude_m": lc.amplitude,
        "limit_cycle_frequency_hz": lc.frequency_hz,
        "limit_cycle_growth": lc.growth_ratio,
        "limit_cycle_wheelset": recording.dof_names[ws[k]].split(".")[0],
        "hunting": bool(lc.amplitude > HUNTING_THRESHOLD_M),
        "mean_coil_current_a": float(np.mean(current)),
        "max_damper_force_n": float(np.max(np.abs(a["damper_force"][n0:]))),
    }


HUNTING_THRESHOLD_M = 0.5e-3  # seed 002 §4.2: unstable once the wheelset exceeds 0.5 mm


def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one RunSpec and return ``{"row": {...}, "history": {...}}`` (worker function)."""
    start = time.perf_counter()
    recording = run_recording(spec.parameters, spec.n_steps, ros=spec.ros, mcap_path=spec.mcap_path)
    return _result(spec, recording, time.perf_counter() - start)


def run_batch(specs: Sequence[RunSpec]) -> list[dict[str, Any]]:
    """:func:`run_one` of several RunSpecs (worker function): the direct runs advance
    together in batches (``ensemble.run_direct_many``, same numbers), ROS runs one by one."""
    direct = [i for i, spec in enumerate(specs) if not spec.ros]
    out: list[dict[str, Any] | None] = [None] * len(specs)
    loops = [DirectLoop(specs[i].parameters) for i in direct]
    runs = run_direct_many(loops, [specs[i].n_steps for i in direct])
    for i, (recording, wall) in zip(direct, runs, strict=True):
        out[i] = _result(specs[i], recording, wall)
    for i, spec in enumerate(specs):
        if spec.ros:
            out[i] = run_one(spec)
    return out  # type: ignore[return-value]


def _result(spec: RunSpec, recording: Recording, wall: float) -> dict[str, Any]:
    """The row and history of one finished run."""
    vehicle = load_vehicle(spec.parameters["rig_sim"]["vehicle"])
    c = spec.controller
    row: dict[str, Any] = {
        "run_id": spec.run_id,
        "scenario": spec.scenario,
        "vehicle": vehicle.name,
        "speed_kmh": spec.speed_kmh,
        "controller": c.label,
        "strategy": c.strategy,
        "current_a": c.current_a if c.current_a is not None else math.nan,
        "seed": spec.seed,
        "path": "ros" if spec.ros else "direct",
        "sim_s": spec.n_steps * recording.period_s,
        "n_steps": spec.n_steps,
    }
    row.update(
        run_metrics(
            recording,
            vehicle=vehicle,
            speed_kmh=spec.speed_kmh,
            discard_s=spec.discard_s,
            tail_s=spec.tail_s,
        )
    )
    row["mcap_path"] = spec.mcap_path or ""
    row["wall_s"] = wall
    a = recording.arrays()
    d = max(1, spec.history_decimation)
    ws1 = recording.dof_names.index(
        next(n for n in recording.dof_names if n.startswith("wheelset") and n.endswith(".lateral"))
    )
    history = {
        "time_s": np.arange(0, spec.n_steps, d) * recording.period_s,
        "bogie_accel_mps2": a["bogie_frame_lateral_accel"][::d, 0].copy(),
        "carbody_accel_mps2": a["carbody_lateral_accel"][::d, 1].copy(),
        "wheelset_lateral_m": a["positions"][::d, ws1].copy(),
        "damper_force_n": a["damper_force"][::d, 0].copy(),
        "coil_current_a": a["coil_current"][::d, 0].copy(),
    }
    return {"row": row, "history": history}


@dataclass
class CampaignResult:
    scenario: Scenario
    rows: list[dict[str, Any]]
    histories: list[dict[str, np.ndarray]]
    wall_s: float
    executor: str

    def table(self):
        """The results as a pandas DataFrame, one row per run."""
        import pandas as pd

        return pd.DataFrame(self.rows)

    @property
    def sim_s(self) -> float:
        return float(sum(r["sim_s"] for r in self.rows))

    @property
    def throughput(self) -> float:
        """Simulated seconds per wall second over the whole campaign."""
        return self.sim_s / self.wall_s if self.wall_s > 0 else math.nan


def run_campaign(
    scenario: Scenario,
    *,
    ros: bool = False,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    mcap_dir: str | Path | None = None,
) -> CampaignResult:
    """Expand and run a scenario; rows in expansion order whatever the executor."""
    specs = expand(scenario, ros=ros, mcap_dir=mcap_dir)
    if mcap_dir is not None and ros:
        Path(mcap_dir).mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    results = execute_batched(
        run_batch,
        specs,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        description=f"{scenario.name} ({len(specs)} runs)",
    )
    wall = time.perf_counter() - start
    executor = (
        f"dask {scheduler}"
        if scheduler
        else f"process pool x{min(max_workers or default_workers(), len(specs))}"
    )
    return CampaignResult(
        scenario, [r["row"] for r in results], [r["history"] for r in results], wall, executor
    )


def write_table(rows: list[dict[str, Any]], path_stem: str | Path) -> list[Path]:
    """Write ``<stem>.csv`` (always) and ``<stem>.parquet`` (if pyarrow is installed)."""
    import pandas as pd

    df = pd.DataFrame(rows)
    stem = Path(path_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    out = [stem.with_suffix(".csv")]
    df.to_csv(out[0], index=False)
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return out
    out.append(stem.with_suffix(".parquet"))
    df.to_parquet(out[1], index=False)
    return out


def comparable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows without the machine-dependent columns, NaN as None (so == is an identity check:
    floats compare exactly, and NaN == NaN)."""

    def canon(v):
        return None if isinstance(v, float) and math.isnan(v) else v

    return [{k: canon(v) for k, v in r.items() if k not in TIMING_COLUMNS} for r in rows]
