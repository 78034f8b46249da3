"""Test campaigns: a declarative scenario file expanded into runs, run in parallel.

The generic piece other studies reuse is :func:`execute`, an order-preserving
parallel map over picklable items: a local process pool by default, a Dask
distributed cluster when given a scheduler address. Results come back in the
order of ``items`` whatever the executor and whatever order the runs finish in,
so the same items give the same list on every executor.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rig_common.config_errors import ConfigError, load_yaml, unknown_key
from rig_common.metrics import (
    G0_MPS2,
    en14363_limit_mps2,
    en14363_simplified,
    limit_cycle_amplitude,
    nadal_check,
    sperling_index,
    uic518_carbody_accel,
)
from rig_common.resources import config_dir, resolve_config
from rig_loop.composition import NODES, loop_parameters
from rig_loop.direct import DirectLoop, Recording
from rig_loop.ensemble import BATCH_RUNS, run_direct, run_direct_many
from rig_sim.core.rig_station import bogie_mass_kg
from rig_sim.core.vehicle import load_vehicle

# ---------------------------------------------------------------------------
# Generic parallel map
# ---------------------------------------------------------------------------


def default_workers() -> int:
    """Worker count of the local pool: the CPUs this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - non-Linux
        return max(1, os.cpu_count() or 1)


def _progress_bar(total: int, description: str, enabled: bool):
    if not enabled:
        return None
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(total=total, desc=description or None, unit="run", dynamic_ncols=True)


def execute(
    fn: Callable[[Any], Any],
    items: Iterable[Any],
    *,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    description: str = "",
) -> list:
    """``[fn(item) for item in items]``, computed in parallel, in the order of ``items``.

    - ``scheduler=None``: a local :class:`ProcessPoolExecutor` with ``max_workers``
      processes (default: the usable CPUs). ``max_workers=1`` runs in this process,
      without a pool (handy for profiling and for a baseline).
    - ``scheduler="tcp://host:port"``: ``dask.distributed.Client(scheduler)``;
      ``fn`` and the items are shipped to the cluster's workers. A
      ``distributed.LocalCluster`` object or a ``Client`` is accepted too.

    ``fn`` and the items must be picklable (module-level functions, plain data).
    Each call must be deterministic in its item for the result to be independent of
    the executor: no shared random state, seed from the item. A progress bar with
    ETA (tqdm) goes to stderr when ``progress`` is true. The first exception raised by
    any call is re-raised here, after the remaining work is cancelled.
    """
    items = list(items)
    n = len(items)
    if n == 0:
        return []
    bar = _progress_bar(n, description, progress)
    try:
        if scheduler is not None:
            return _execute_dask(fn, items, scheduler, bar)
        workers = min(max_workers or default_workers(), n)
        if workers <= 1:
            out = []
            for item in items:
                out.append(fn(item))
                if bar is not None:
                    bar.update(1)
            return out
        return _execute_pool(fn, items, workers, bar)
    finally:
        if bar is not None:
            bar.close()


def _execute_pool(fn, items: Sequence[Any], workers: int, bar) -> list:
    results: list[Any] = [None] * len(items)
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(fn, item): i for i, item in enumerate(items)}
        try:
            for future in as_completed(futures):
                results[futures[future]] = future.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return results


def _execute_dask(fn, items: Sequence[Any], scheduler: Any, bar) -> list:
    from dask.distributed import Client
    from dask.distributed import as_completed as dask_as_completed

    own_client = not isinstance(scheduler, Client)
    client = Client(scheduler) if own_client else scheduler
    try:
        # pure=False: every item is a distinct run even if two items compare equal.
        futures = client.map(fn, items, pure=False)
        index = {future.key: i for i, future in enumerate(futures)}
        results: list[Any] = [None] * len(items)
        try:
            for future in dask_as_completed(futures):
                results[index[future.key]] = future.result()
                if bar is not None:
                    bar.update(1)
        except BaseException:
            client.cancel(futures)
            raise
        return results
    finally:
        if own_client:
            client.close()


# ---------------------------------------------------------------------------
# Scenario files
# ---------------------------------------------------------------------------

# Columns whose values depend on the machine, not on the scenario: excluded when two
# result tables are compared for identity (everything else is bit-reproducible).
TIMING_COLUMNS = ("wall_s",)

_SCENARIO_KEYS = {
    "name",
    "description",
    "vehicle",
    "parameter_file",
    "speeds_kmh",
    "currents_a",
    "controllers",
    "excitation",
    "duration_s",
    "discard_s",
    "tail_s",
    "seeds",
    "initial_wheelset_lateral_m",
    "nonlinear_contact",
    "overrides",
    "history_decimation",
    "bifurcation",
    "linear",
    "random_track",
}
_CONTROLLER_KEYS = {"label", "strategy", "current_a", "variant", "alpha"}
_STRATEGIES = ("passive_off", "passive_on", "constant", "skyhook", "groundhook", "hybrid")


@dataclass(frozen=True)
class Controller:
    """One damper-controller setting of a scenario (a damper_ctrl configuration)."""

    label: str
    strategy: str
    current_a: float | None = None  # constant mode only
    variant: str | None = None
    alpha: float | None = None

    def overrides(self) -> dict[str, Any]:
        out: dict[str, Any] = {"strategy": self.strategy}
        if self.current_a is not None:
            out["constant_current_a"] = float(self.current_a)
        if self.variant is not None:
            out["variant"] = self.variant
        if self.alpha is not None:
            out["alpha"] = float(self.alpha)
        return out


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file (see docs/campaigns.md for every key)."""

    name: str
    vehicle: str
    speeds_kmh: tuple[float, ...]
    controllers: tuple[Controller, ...]
    excitation: str = "none"
    duration_s: float = 3.0
    discard_s: float = 1.0
    tail_s: float = 1.0
    seeds: tuple[int, ...] = (1,)
    initial_wheelset_lateral_m: float = 0.0
    nonlinear_contact: bool = True
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    parameter_file: str | None = None
    history_decimation: int = 5
    description: str = ""
    bifurcation: dict[str, Any] | None = None
    linear: dict[str, Any] | None = None
    random_track: dict[str, Any] | None = None
    source: str = "<dict>"

    def loop_parameters(self) -> dict[str, dict[str, Any]]:
        """Each node's parameters for this scenario (file, overrides, the vehicle), as every
        study of it (rig test, bifurcation, linear models) must see them."""
        overrides = {node: dict(v) for node, v in self.overrides.items()}
        overrides.setdefault("rig_sim", {})["vehicle"] = self.vehicle
        return loop_parameters(self.parameter_file, overrides)


def _fail(source: str, what: str) -> ValueError:
    return ValueError(f"{source}: {what}")


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError("must be a finite number", source=source, key=key, value=value)
    return float(value)


def _float_list(source: str, key: str, value: Any) -> tuple[float, ...]:
    values = value if isinstance(value, list | tuple) else [value]
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise _fail(source, f"{key} must be numbers, got {v!r}")
        out.append(float(v))
    if not out:
        raise _fail(source, f"{key} is empty")
    return tuple(out)


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario mapping; errors name the file and the key."""
    if not isinstance(data, Mapping):
        raise _fail(source, "top level must be a mapping")
    for key in sorted(set(data) - _SCENARIO_KEYS):
        raise unknown_key(key, _SCENARIO_KEYS, source=source, what="key", value=data[key])
    speeds = _float_list(source, "speeds_kmh", data.get("speeds_kmh", [200.0]))
    if any(s <= 0 for s in speeds):
        raise _fail(source, f"speeds_kmh must be > 0, got {list(speeds)}")
    controllers: list[Controller] = []
    for current in (
        _float_list(source, "currents_a", data["currents_a"]) if "currents_a" in data else ()
    ):
        if current < 0:
            raise _fail(source, f"currents_a must be >= 0, got {current}")
        controllers.append(Controller(f"{current:g} A", "constant", current))
    for i, entry in enumerate(data.get("controllers") or []):
        where = f"controllers[{i}]"
        if isinstance(entry, str):
            entry = {"strategy": entry}
        if not isinstance(entry, Mapping):
            raise _fail(source, f"{where} must be a mapping or a strategy name, got {entry!r}")
        bad = sorted(set(entry) - _CONTROLLER_KEYS)
        if bad:
            raise _fail(source, f"{where}: unknown key(s) {', '.join(bad)}")
        strategy = entry.get("strategy")
        if strategy not in _STRATEGIES:
            raise _fail(
                source,
                f"{where}.strategy must be one of {', '.join(_STRATEGIES)}, got {strategy!r}",
            )
        current = entry.get("current_a")
        if strategy == "constant" and current is None:
            raise _fail(source, f"{where}: strategy constant needs current_a")
        label = entry.get("label") or (
            f"{float(current):g} A" if strategy == "constant" else strategy
        )
        controllers.append(
            Controller(
                str(label),
                strategy,
                None if current is None else float(current),
                entry.get("variant"),
                entry.get("alpha"),
            )
        )
    if not controllers:
        raise _fail(source, "no controller: give currents_a and/or controllers")
    labels = [c.label for c in controllers]
    if len(set(labels)) != len(labels):
        raise _fail(source, f"controller labels must be distinct, got {labels}")
    seeds = data.get("seeds", [1])
    seeds = seeds if isinstance(seeds, list | tuple) else [seeds]
    if not seeds or any(isinstance(s, bool) or not isinstance(s, int) for s in seeds):
        raise _fail(source, f"seeds must be integers, got {data.get('seeds')!r}")
    duration = _number(source, "duration_s", data.get("duration_s", 3.0))
    discard = _number(source, "discard_s", data.get("discard_s", min(1.0, duration / 3)))
    tail = _number(source, "tail_s", data.get("tail_s", min(1.0, duration - discard)))
    if not (duration > 0 and 0 <= discard < duration and 0 < tail <= duration):
        raise _fail(
            source,
            f"need duration_s > discard_s >= 0 and 0 < tail_s <= duration_s, "
            f"got {duration}, {discard}, {tail}",
        )
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, Mapping) or any(
        node not in NODES or not isinstance(v, Mapping) for node, v in overrides.items()
    ):
        raise _fail(source, f"overrides must map node names ({', '.join(NODES)}) to mappings")
    excitation = data.get("excitation", "none")
    if isinstance(excitation, Mapping):
        excitation = yaml.safe_dump(dict(excitation), default_flow_style=True).strip()
    for key in ("bifurcation", "linear", "random_track"):
        if data.get(key) is not None and not isinstance(data[key], Mapping):
            raise _fail(source, f"{key} must be a mapping")
    vehicle = str(data.get("vehicle", "high_speed_train"))
    try:  # a missing vehicle fails here, not in the first run
        resolve_config("vehicles", vehicle)
    except FileNotFoundError as error:
        raise ConfigError(str(error), source=source, key="vehicle", value=vehicle) from None
    return Scenario(
        name=str(data.get("name") or Path(source).stem),
        vehicle=vehicle,
        speeds_kmh=speeds,
        controllers=tuple(controllers),
        excitation=str(excitation),
        duration_s=duration,
        discard_s=discard,
        tail_s=tail,
        seeds=tuple(int(s) for s in seeds),
        initial_wheelset_lateral_m=_number(
            source, "initial_wheelset_lateral_m", data.get("initial_wheelset_lateral_m", 0.0)
        ),
        nonlinear_contact=bool(data.get("nonlinear_contact", True)),
        overrides={k: dict(v) for k, v in overrides.items()},
        parameter_file=data.get("parameter_file"),
        history_decimation=int(data.get("history_decimation", 5)),
        description=str(data.get("description", "")),
        bifurcation=dict(data["bifurcation"]) if data.get("bifurcation") else None,
        linear=dict(data["linear"]) if data.get("linear") else None,
        random_track=dict(data["random_track"]) if data.get("random_track") else None,
        source=source,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario YAML file (a path, or a name in config/scenarios/)."""
    p = Path(path)
    if not p.exists() and not p.suffix:
        p = config_dir() / "scenarios" / f"{path}.yaml"
    if not p.exists():
        raise FileNotFoundError(f"scenario {path!r} not found (nor {p})")
    data = load_yaml(p, "scenario")
    return scenario_from_dict(data or {}, source=str(p))


def excitation_with_seed(excitation: str, seed: int) -> str:
    """The excitation parameter text with the random ``seed`` set (random types only).

    Named excitations (config/excitation/NAME.yaml) and inline mappings are read and, if
    their ``type`` is ``random``, re-emitted as an inline mapping with ``seed`` replaced;
    anything else is returned unchanged (the seed then only labels the run).
    """
    text = excitation.strip()
    if text in ("", "none"):
        return "none"
    if text.startswith("{"):
        spec = yaml.safe_load(text)
    else:
        path = Path(text)
        if not path.exists():
            path = config_dir() / "excitation" / f"{text}.yaml"
        if not path.exists():
            return excitation
        with open(path, encoding="utf-8") as fh:
            spec = yaml.safe_load(fh)
        if spec.get("type") != "random":
            return excitation
        # relative file references of the named spec stay resolvable
        for key in ("file", "path"):
            if key in spec and not Path(spec[key]).is_absolute():
                spec[key] = str(path.parent / spec[key])
    if not isinstance(spec, dict) or spec.get("type") != "random":
        return excitation
    spec["seed"] = int(seed)
    return yaml.safe_dump(spec, default_flow_style=True, sort_keys=True).strip().replace("\n", " ")


# ---------------------------------------------------------------------------
# Runs
# ---------------------------------------------------------------------------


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


def execute_batched(
    fn: Callable[[list], list],
    items: Iterable[Any],
    *,
    batch_size: int = BATCH_RUNS,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
    description: str = "",
) -> list:
    """:func:`execute` over contiguous chunks of ``items`` (at most ``batch_size``, spread
    evenly over the workers): ``fn`` takes a chunk and returns one result per item; the
    results come back flat, in the order of ``items``."""
    items = list(items)
    workers = 1 if max_workers == 1 else (max_workers or default_workers())
    size = max(1, min(batch_size, math.ceil(len(items) / workers)))
    chunks = [items[i : i + size] for i in range(0, len(items), size)]
    parts = execute(fn, chunks, scheduler=scheduler, max_workers=max_workers,
                    progress=progress, description=description)  # fmt: skip
    return [result for part in parts for result in part]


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
