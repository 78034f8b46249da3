"""Nonlinear critical speed by brute force (seed 002 §4.2) and its linear counterpart.

Brute force: at each speed of a descending grid the vehicle starts at rest on the
rollers with every wheelset displaced laterally by a **fixed disturbance** (default
6 mm, inside the 8 mm flange clearance, large enough to reach the large-amplitude
branch of a subcritical bifurcation), runs on an ideal (unexcited) track with the
full nonlinear contact (creep saturation + flange), and the limit-cycle amplitude of
the wheelset lateral displacement is read over the last ``tail_s`` seconds (the
largest of the wheelsets). Because each speed starts from the same disturbance, the
runs are independent and run in parallel (:func:`rig_studies.executors.execute`); the
diagram is then read from the highest speed down and the nonlinear critical speed is
where the amplitude falls below 0.5 mm (:func:`rig_common.metrics.nonlinear_critical_speed`).

Linear counterpart: the MR damper at a constant current replaced by its energy-
equivalent viscous coefficient (``equivalent_viscous_damping``, the "viscous" model),
and, to show what that model misses, by its first-harmonic describing function
(in-phase stiffness k_eq added to the secondary lateral stiffness of each bogie side,
plus c_eq: the "describing-function" model). Both depend on the stroke amplitude and
frequency chosen; the report lists them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from damper_ctrl.core.mr_damper import (
    MRDamperParams,
    equivalent_viscous_damping,
    harmonic_loops,
    load_damper,
)
from rig_common.metrics import limit_cycle_amplitude, nonlinear_critical_speed, unstable_windows
from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop, Recording
from rig_loop.ensemble import run_direct_many
from rig_sim.core.stability import critical_speeds, least_damping_ratio
from rig_sim.core.vehicle import build_model, load_vehicle
from rig_studies.executors import execute_batched
from rig_studies.scenario import Controller

THRESHOLD_M = 0.5e-3  # seed 002 §4.2
DAMPER = "railway_secondary_lateral"

# The three damper modes of seed 000 §6.5 (passive-on = constant 1 A there).
MODES: dict[str, Controller] = {
    "passive_off": Controller("passive-off (0 A)", "passive_off"),
    "passive_on": Controller("passive-on (1 A)", "constant", 1.0),
    "semi_active": Controller("semi-active (hybrid)", "hybrid"),
}
SEED000_KMH = {"passive_off": 275.0, "passive_on": 319.0, "semi_active": 328.0}
# constant current of each mode for the linear models (semi-active has none)
MODE_CURRENT_A = {"passive_off": 0.0, "passive_on": 1.0}


@dataclass(frozen=True)
class BifurcationSettings:
    speeds_kmh: tuple[float, ...] = (600, 500, 400, 350, 300, 250, 200, 150, 120, 90, 60)
    duration_s: float = 5.0
    tail_s: float = 1.0
    disturbance_m: float = 0.006
    vehicle: str = "high_speed_train"
    modes: tuple[str, ...] = ("passive_off", "passive_on", "semi_active")
    threshold_m: float = THRESHOLD_M
    parameter_file: str | None = None
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)

    @classmethod
    def from_mapping(
        cls,
        data: Mapping[str, Any] | None,
        vehicle: str | None = None,
        *,
        parameter_file: str | None = None,
        overrides: Mapping[str, Mapping[str, Any]] | None = None,
    ) -> BifurcationSettings:
        """Settings from a scenario's ``bifurcation:`` block, with the scenario's vehicle,
        parameter file and node overrides (a damper override reaches the sweep too)."""
        data = dict(data or {})
        known = {"speeds_kmh", "duration_s", "tail_s", "disturbance_m", "modes", "threshold_m"}
        bad = sorted(set(data) - known)
        if bad:
            raise ValueError(
                f"bifurcation: unknown key(s) {', '.join(bad)}; known: {', '.join(sorted(known))}"
            )
        kw: dict[str, Any] = {}
        if "speeds_kmh" in data:
            kw["speeds_kmh"] = tuple(sorted((float(v) for v in data["speeds_kmh"]), reverse=True))
        for key in ("duration_s", "tail_s", "disturbance_m", "threshold_m"):
            if key in data:
                kw[key] = float(data[key])
        if "modes" in data:
            modes = tuple(data["modes"])
            unknown = [m for m in modes if m not in MODES]
            if unknown:
                raise ValueError(f"bifurcation.modes: unknown {unknown}; known {list(MODES)}")
            kw["modes"] = modes
        if vehicle:
            kw["vehicle"] = vehicle
        kw["parameter_file"] = parameter_file
        kw["overrides"] = {node: dict(v) for node, v in (overrides or {}).items()}
        return cls(**kw)


@dataclass(frozen=True)
class BifurcationPoint:
    mode: str
    speed_kmh: float
    amplitude_m: float
    frequency_hz: float
    growth_ratio: float
    wheelset: str
    sim_s: float


@dataclass
class BifurcationResult:
    settings: BifurcationSettings
    points: list[BifurcationPoint]

    def curve(self, mode: str) -> tuple[np.ndarray, np.ndarray]:
        """(speeds km/h descending, amplitudes m) of one mode."""
        pts = sorted((p for p in self.points if p.mode == mode), key=lambda p: -p.speed_kmh)
        return (np.array([p.speed_kmh for p in pts]), np.array([p.amplitude_m for p in pts]))

    def critical_speed_kmh(self, mode: str) -> float | None:
        """Nonlinear critical speed at the threshold; None if not bracketed (see bounds)."""
        v, a = self.curve(mode)
        return nonlinear_critical_speed(v, a, self.settings.threshold_m)

    def windows(self, mode: str) -> list[tuple[float, float]]:
        """Unstable speed intervals of one mode (km/h, ascending; inf = above the sweep)."""
        v, a = self.curve(mode)
        return unstable_windows(v, a, self.settings.threshold_m)

    def describe(self, mode: str) -> str:
        """The critical speed as text: '>' / '<' when the sweep does not bracket it, and
        the unstable window when the diagram is stable again above it."""
        v, _ = self.curve(mode)
        windows = self.windows(mode)
        if not windows:
            return f"> {v[0]:.0f}"
        low, high = windows[0]
        text = f"< {v[-1]:.0f}" if math.isinf(low) else f"{low:.0f}"
        if not math.isinf(high):
            text += f" (unstable window to {high:.0f}, stable above)"
        return text


def _points(items: list[tuple]) -> list[BifurcationPoint]:
    """The diagram points of several runs (worker function), advanced together in batches."""
    loops = [DirectLoop(parameters) for _, _, parameters, _, _ in items]
    runs = run_direct_many(loops, [n_steps for _, _, _, n_steps, _ in items])
    return [_point(item, rec) for item, (rec, _) in zip(items, runs, strict=True)]


def _point(item: tuple, rec: Recording) -> BifurcationPoint:
    mode, speed, parameters, n_steps, tail_s = item
    pos = rec.arrays()["positions"]
    fs = 1.0 / rec.period_s
    best = None
    for i, name in enumerate(rec.dof_names):
        if name.startswith("wheelset") and name.endswith(".lateral"):
            lc = limit_cycle_amplitude(pos[:, i], fs, tail_s)
            if best is None or lc.amplitude > best[0].amplitude:
                best = (lc, name.split(".")[0])
    lc, wheelset = best
    return BifurcationPoint(
        mode,
        float(speed),
        lc.amplitude,
        lc.frequency_hz,
        lc.growth_ratio,
        wheelset,
        n_steps * rec.period_s,
    )


def mode_run(
    parameter_file: str | None,
    overrides: Mapping[str, Mapping[str, Any]],
    mode: str,
    duration_s: float,
    **rig_sim: Any,
) -> tuple[dict[str, dict[str, Any]], int]:
    """(node parameters, steps) of one run of a sweep: the scenario's file and overrides,
    the damper ``mode``'s controller, and the sweep's own ``rig_sim`` values on top."""
    merged = {node: dict(v) for node, v in overrides.items()}
    merged.setdefault("rig_sim", {}).update(rig_sim)
    merged.setdefault("damper_ctrl", {}).update(MODES[mode].overrides())
    params = loop_parameters(parameter_file, merged)
    return params, int(round(duration_s / float(params["rig_sim"]["control_period_s"])))


def bifurcation_items(settings: BifurcationSettings) -> list[tuple]:
    """The independent runs of a diagram: (mode, speed, parameters, n_steps, tail_s)."""
    items = []
    for mode in settings.modes:
        for speed in settings.speeds_kmh:
            params, n = mode_run(
                settings.parameter_file,
                settings.overrides,
                mode,
                settings.duration_s,
                vehicle=settings.vehicle,
                speed_kmh=float(speed),
                excitation="none",
                nonlinear_contact=True,
                initial_wheelset_lateral_m=settings.disturbance_m,
            )
            items.append((mode, float(speed), params, n, settings.tail_s))
    return items


def bifurcation_diagram(
    settings: BifurcationSettings,
    *,
    scheduler: str | None = None,
    max_workers: int | None = None,
    progress: bool = True,
) -> BifurcationResult:
    """Brute-force bifurcation diagram of every mode in ``settings`` (module docstring)."""
    items = bifurcation_items(settings)
    points = execute_batched(
        _points,
        items,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        description=f"bifurcation ({len(items)} runs)",
    )
    return BifurcationResult(settings, points)


# ------------------------------------------------------------------ linear counterpart


def damper_describing_function(
    current_a: float,
    amplitude_m: float,
    frequency_hz: float,
    damper: str | MRDamperParams = DAMPER,
) -> tuple[float, float]:
    """First-harmonic (k_eq N/m, c_eq N·s/m) of the MR damper at a constant current.

    ``x = X sin ωt``: k_eq = (2/(T X))∫F sin ωt dt, c_eq = (2/(T X ω))∫F cos ωt dt over
    the last cycle of ``harmonic_loops``. c_eq equals ``equivalent_viscous_damping``
    (the loop area) up to the quadrature.
    """
    params = load_damper(damper) if isinstance(damper, str) else damper
    loops = harmonic_loops(params, amplitude_m, frequency_hz, [current_a])
    w = 2.0 * math.pi * frequency_hz
    t = loops.time_s
    f = loops.force_n[0]
    period = 1.0 / frequency_hz
    k = 2.0 / period * float(np.trapezoid(f * np.sin(w * t), t)) / amplitude_m
    c = 2.0 / period * float(np.trapezoid(f * np.cos(w * t), t)) / (amplitude_m * w)
    return k, c


@dataclass(frozen=True)
class LinearModel:
    """A linear MR-damper equivalent for one mode at one stroke amplitude/frequency."""

    mode: str
    kind: str  # "viscous" | "describing-function"
    current_a: float
    amplitude_m: float
    frequency_hz: float
    c_eq_ns_per_m: float
    k_eq_n_per_m: float  # 0 for the viscous model
    critical_kmh: float | None
    limiting_mode: str | None
    limiting_frequency_hz: float | None


def _model(vehicle_name: str, c_eq: float, k_eq: float):
    """The vehicle with its MR dampers replaced by c_eq and k_eq at their own attachment
    points (not at the air spring's: the damper's height differs, so does its roll arm)."""
    return build_model(
        load_vehicle(vehicle_name),
        mr_equivalent_damping_ns_per_m=c_eq,
        mr_equivalent_stiffness_n_per_m=k_eq,
    )


def linear_models(
    vehicle: str = "high_speed_train",
    *,
    amplitudes_m: Sequence[float] = (0.002, 0.005),
    frequency_hz: float = 2.5,
    v_max_kmh: float = 900.0,
    damper: str = DAMPER,
) -> list[LinearModel]:
    """Linear critical speeds of passive-off and passive-on for each stroke amplitude:
    the damper as its viscous c_eq, and as its describing function (k_eq and c_eq at the
    damper, :func:`_model`)."""
    params = load_damper(damper)
    out = []
    for amplitude in amplitudes_m:
        for mode, current in MODE_CURRENT_A.items():
            c_visc = equivalent_viscous_damping(params, current, amplitude, frequency_hz)
            k_df, c_df = damper_describing_function(current, amplitude, frequency_hz, damper)
            for kind, c, k in (("viscous", c_visc, 0.0), ("describing-function", c_df, k_df)):
                r = critical_speeds(_model(vehicle, c, k), 5.0, v_max_kmh / 3.6)
                out.append(
                    LinearModel(
                        mode,
                        kind,
                        current,
                        float(amplitude),
                        float(frequency_hz),
                        c,
                        k,
                        None if r.overall_mps is None else r.overall_mps * 3.6,
                        r.limiting_mode,
                        r.limiting_frequency_hz,
                    )
                )
    return out


def damping_ratio_curves(
    models: Sequence[LinearModel],
    vehicle: str = "high_speed_train",
    speeds_kmh: np.ndarray | None = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Least damping ratio vs speed of each linear model (label -> values)."""
    v = np.linspace(20.0, 600.0, 59) if speeds_kmh is None else np.asarray(speeds_kmh, float)
    curves = {}
    for m in models:
        model = _model(vehicle, m.c_eq_ns_per_m, m.k_eq_n_per_m)
        label = f"{m.mode} {m.kind} ({m.amplitude_m * 1e3:g} mm, {m.frequency_hz:g} Hz)"
        curves[label] = np.array([least_damping_ratio(model, s / 3.6) for s in v])
    return v, curves


def damping_sweep(
    vehicle: str = "high_speed_train",
    c_values_ns_per_m: Sequence[float] = (5e3, 15e3, 30e3, 60e3, 120e3, 160e3, 240e3, 330e3),
    v_max_kmh: float = 900.0,
) -> list[tuple[float, float | None, str | None]]:
    """Linear critical speed (km/h) vs a purely viscous secondary lateral damper per
    damper: (c N·s/m, Vc or None = stable to v_max, limiting mode). Shows the optimum."""
    out = []
    for c in c_values_ns_per_m:
        r = critical_speeds(_model(vehicle, float(c), 0.0), 5.0, v_max_kmh / 3.6)
        out.append(
            (float(c), None if r.overall_mps is None else r.overall_mps * 3.6, r.limiting_mode)
        )
    return out
