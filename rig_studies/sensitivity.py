"""Local sensitivity of the linear critical speed to the suspension parameters (seed 000 §5).

Seed 000 Eq. 5.1: ``S = (ΔVc/Vc)/(Δx/x)``, the relative change of the overall linear
critical speed per relative change of one suspension parameter. Three views, as in
seed 000:

- :func:`local_sensitivities` — S at the nominal vehicle (central difference
  ``x·(1 ± rel_step)``, :func:`rig_sim.core.stability.sensitivity`);
- :func:`sweep_sensitivity` — Vc(x) and S(x) over a range spanning decades (seed 000
  Figs 10–13); S(x) = d ln Vc / d ln x by central differences on the log grid, which is
  Eq. 5.1 with Δx/x = Δ ln x between grid neighbours;
- :func:`run_local_study` — every suspension parameter swept, the average |S| over each
  sweep (seed 000 Fig. 14) and a ranking.

Pure computation (numpy/scipy/matplotlib), no rclpy. Speeds in m/s unless named _kmh.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rig_sim.core.stability import critical_speed
from rig_sim.core.vehicle import Vehicle, load_vehicle
from rig_studies.executors import execute

KMH = 3.6
DEFAULT_V_MIN_MPS = 5.0
DEFAULT_V_MAX_MPS = 600.0  # wide: sweeps over decades move Vc far from nominal
_SUSPENSION_SUFFIXES = ("_n_per_m", "_ns_per_m", "_nm_per_rad")
# Seed 000 Figs 10–13 sweep absolute values 1e3–1e7; a parameter whose nominal is 0
# (element absent) is swept over that range.
SEED000_RANGE = (1.0e3, 1.0e7)

# Short names as in seed 000 / seed 002 for plots and tables.
SHORT_NAMES = {
    "primary.longitudinal_stiffness_n_per_m": "Kpx",
    "primary.lateral_stiffness_n_per_m": "Kpy",
    "primary.vertical_stiffness_n_per_m": "Kpz",
    "primary.longitudinal_damping_ns_per_m": "Cpx",
    "primary.lateral_damping_ns_per_m": "Cpy",
    "primary.vertical_damping_ns_per_m": "Cpz",
    "primary.yaw_stiffness_nm_per_rad": "Kp_yaw",
    "secondary.longitudinal_stiffness_n_per_m": "Ksx",
    "secondary.lateral_stiffness_n_per_m": "Ksy",
    "secondary.vertical_stiffness_n_per_m": "Ksz",
    "secondary.longitudinal_damping_ns_per_m": "Csx",
    "secondary.lateral_damping_ns_per_m": "Csy",
    "secondary.vertical_damping_ns_per_m": "Csz",
    "secondary.anti_roll_stiffness_nm_per_rad": "K_arb",
    "secondary.yaw_damper_series_stiffness_n_per_m": "Kyd",
    "secondary.yaw_damper_damping_ns_per_m": "Cyd",
}


def short_name(key: str) -> str:
    """Seed-style short name of a parameter key (the key itself when unknown)."""
    return SHORT_NAMES.get(key, key)


def unit_of(key: str) -> str:
    """Unit of a suspension parameter from its key suffix."""
    if key.endswith("_ns_per_m"):
        return "N·s/m"
    if key.endswith("_nm_per_rad"):
        return "N·m/rad"
    if key.endswith("_n_per_m"):
        return "N/m"
    return ""


def suspension_keys(vehicle: Vehicle, include_zero: bool = False) -> list[str]:
    """Stiffness and damping keys of the primary and secondary suspension.

    ``include_zero=False`` drops parameters whose nominal value is 0 (element absent):
    Eq. 5.1 is a relative derivative and is 0 there by definition. The yaw-damper series
    stiffness is dropped when infinite (rigid series spring).
    """
    out = []
    for key in sorted(vehicle.params):
        if not key.startswith(("primary.", "secondary.")):
            continue
        if not key.endswith(_SUSPENSION_SUFFIXES):
            continue
        x = vehicle.get(key)
        if not math.isfinite(x):
            continue
        if x == 0 and not include_zero:
            continue
        out.append(key)
    return out


def sweep_values(
    nominal: float, decades_below: float = 2.0, decades_above: float = 2.0, points: int = 21
) -> np.ndarray:
    """Log-spaced values nominal·10^[-below, +above] (seed 000 range 1e3–1e7 if nominal 0)."""
    if points < 3:
        raise ValueError(f"points must be >= 3, got {points}")
    if nominal > 0 and math.isfinite(nominal):
        return nominal * np.logspace(-decades_below, decades_above, points)
    return np.logspace(math.log10(SEED000_RANGE[0]), math.log10(SEED000_RANGE[1]), points)


def log_sensitivity(values: Sequence[float], vc: Sequence[float]) -> np.ndarray:
    """S(x) = d ln Vc / d ln x on a (log-spaced) grid by central differences (one-sided at
    the ends); NaN where Vc is NaN (stable in the search range) at the point or a neighbour."""
    x = np.log(np.asarray(values, dtype=float))
    y = np.log(np.asarray(vc, dtype=float))
    if x.size < 2:
        raise ValueError("need at least two values")
    return np.gradient(y, x)


def local_sensitivities(
    vehicle: Vehicle,
    keys: Sequence[str] | None = None,
    rel_step: float = 0.05,
    v_min: float = DEFAULT_V_MIN_MPS,
    v_max: float = DEFAULT_V_MAX_MPS,
) -> dict[str, float]:
    """Eq. 5.1 at the nominal vehicle for each key (central difference x·(1 ± rel_step)).

    Uses the nominal Vc for the relative change, as :func:`rig_sim.core.stability.sensitivity`.
    NaN when Vc leaves [v_min, v_max] at either step.
    """
    keys = list(keys) if keys is not None else suspension_keys(vehicle)
    if not 0 < rel_step < 1:
        raise ValueError(f"rel_step must be in (0, 1), got {rel_step}")
    vc0 = critical_speed(vehicle, v_min, v_max)
    out = {}
    for key in keys:
        x0 = vehicle.get(key)
        if x0 == 0 or not math.isfinite(x0):
            raise ValueError(f"local sensitivity needs a finite non-zero {key}, got {x0}")
        vp = critical_speed(vehicle.with_overrides({key: x0 * (1 + rel_step)}), v_min, v_max)
        vm = critical_speed(vehicle.with_overrides({key: x0 * (1 - rel_step)}), v_min, v_max)
        out[key] = float(((vp - vm) / vc0) / (2 * rel_step))
    return out


def sweep_sensitivity(
    vehicle: Vehicle,
    key: str,
    values: Sequence[float],
    v_min: float = DEFAULT_V_MIN_MPS,
    v_max: float = DEFAULT_V_MAX_MPS,
) -> tuple[np.ndarray, np.ndarray]:
    """Vc(x) (m/s, NaN = stable up to v_max) and S(x) over ``values`` (seed 000 Figs 10–13)."""
    vals = np.asarray(values, dtype=float)
    vc = np.array(
        [critical_speed(vehicle.with_overrides({key: float(x)}), v_min, v_max) for x in vals]
    )
    return vc, log_sensitivity(vals, vc)


@dataclass
class ParameterSweep:
    """One parameter's sweep: values, critical speeds, S(x), mean |S| (Fig. 14 bar)."""

    key: str
    nominal: float
    values: np.ndarray
    critical_speed_mps: np.ndarray
    sensitivity: np.ndarray
    local_sensitivity: float  # S at the nominal value (NaN if the nominal is 0)

    @property
    def mean_abs_sensitivity(self) -> float:
        s = np.abs(self.sensitivity[np.isfinite(self.sensitivity)])
        return float(s.mean()) if s.size else math.nan

    @property
    def short(self) -> str:
        return short_name(self.key)


@dataclass
class LocalStudy:
    """Result of :func:`run_local_study`."""

    vehicle: str
    nominal_critical_speed_mps: float
    sweeps: list[ParameterSweep]
    rel_step: float
    v_range_mps: tuple[float, float]
    wall_time_s: float = 0.0
    settings: dict = field(default_factory=dict)

    def ranking(self, by: str = "average") -> list[ParameterSweep]:
        """Sweeps ordered by mean |S| over the sweep (``average``) or |S| at nominal."""

        def score(s: ParameterSweep) -> float:
            v = s.mean_abs_sensitivity if by == "average" else abs(s.local_sensitivity)
            return -1.0 if math.isnan(v) else v

        return sorted(self.sweeps, key=score, reverse=True)

    def dominant(self, n: int = 2, by: str = "average") -> list[str]:
        return [s.key for s in self.ranking(by)[:n]]


def _sweep_job(item: tuple) -> tuple:
    vehicle, key, values, rel_step, v_min, v_max = item
    vc, s = sweep_sensitivity(vehicle, key, values, v_min, v_max)
    x0 = vehicle.get(key)
    loc = (
        local_sensitivities(vehicle, [key], rel_step, v_min, v_max)[key]
        if x0 > 0 and math.isfinite(x0)
        else math.nan
    )
    return key, vc, s, loc


def run_local_study(
    vehicle: str | Vehicle = "high_speed_train",
    keys: Sequence[str] | None = None,
    *,
    decades_below: float = 2.0,
    decades_above: float = 2.0,
    points: int = 21,
    rel_step: float = 0.05,
    v_min: float = DEFAULT_V_MIN_MPS,
    v_max: float = DEFAULT_V_MAX_MPS,
    include_zero: bool = False,
    scheduler=None,
    max_workers: int | None = None,
    progress: bool = False,
) -> LocalStudy:
    """Sweep every suspension parameter over decades around nominal, S at nominal and
    the mean |S| per sweep (seed 000 §5). One campaign item per parameter."""

    t0 = time.perf_counter()
    veh = load_vehicle(vehicle) if isinstance(vehicle, str) else vehicle
    keys = list(keys) if keys is not None else suspension_keys(veh, include_zero)
    items = [
        (
            veh,
            k,
            sweep_values(veh.get(k), decades_below, decades_above, points),
            rel_step,
            v_min,
            v_max,
        )
        for k in keys
    ]
    results = execute(
        _sweep_job,
        items,
        scheduler=scheduler,
        max_workers=max_workers,
        progress=progress,
        description="local sensitivity",
    )
    sweeps = [
        ParameterSweep(k, veh.get(k), it[2], vc, s, loc)
        for it, (k, vc, s, loc) in zip(items, results, strict=True)
    ]
    vc0 = critical_speed(veh, v_min, v_max)
    return LocalStudy(
        veh.name,
        vc0,
        sweeps,
        rel_step,
        (v_min, v_max),
        time.perf_counter() - t0,
        {"decades_below": decades_below, "decades_above": decades_above, "points": points},
    )


# ------------------------------------------------------------------ plots


def plot_sweeps(study: LocalStudy, path, what: str = "critical_speed", keys=None) -> None:
    """Vc(x) (seed 000 Figs 10–11) or S(x) (Figs 12–13) versus each parameter, one panel
    for damping, one for stiffness; markers at the nominal values."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    groups = {"damping (N·s/m)": [], "stiffness (N/m, N·m/rad)": []}
    for s in study.sweeps:
        if keys is not None and s.key not in keys:
            continue
        groups[
            "damping (N·s/m)" if s.key.endswith("_ns_per_m") else "stiffness (N/m, N·m/rad)"
        ].append(s)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5))
    for ax, (label, sweeps) in zip(axes, groups.items(), strict=True):
        for s in sweeps:
            y = s.critical_speed_mps * KMH if what == "critical_speed" else np.abs(s.sensitivity)
            (line,) = ax.semilogx(s.values, y, "-", marker=".", label=s.short)
            if s.nominal > 0:
                yn = (
                    study.nominal_critical_speed_mps * KMH
                    if what == "critical_speed"
                    else abs(s.local_sensitivity)
                )
                ax.plot([s.nominal], [yn], "o", mfc="none", color=line.get_color())
        ax.set_xlabel(f"parameter value, {label}")
        ax.set_ylabel(
            "linear critical speed (km/h)"
            if what == "critical_speed"
            else "|S| = |(ΔVc/Vc)/(Δx/x)| (-)"
        )
        ax.grid(True, which="both", alpha=0.3)
        if sweeps:
            ax.legend(fontsize=8, loc="best")
    title = (
        "Linear critical speed versus suspension parameter"
        if what == "critical_speed"
        else "Sensitivity of the critical speed (seed 000 Eq. 5.1)"
    )
    fig.suptitle(
        f"{title} — {study.vehicle} (open circles: nominal; gaps: stable up to "
        f"{study.v_range_mps[1] * KMH:.0f} km/h)"
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_average_bar(study: LocalStudy, path) -> None:
    """Mean |S| over each sweep and |S| at nominal, per parameter (seed 000 Fig. 14)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ranked = study.ranking("average")
    names = [s.short for s in ranked]
    avg = [s.mean_abs_sensitivity for s in ranked]
    loc = [abs(s.local_sensitivity) for s in ranked]
    x = np.arange(len(ranked))
    fig, ax = plt.subplots(figsize=(max(6, 0.7 * len(ranked) + 2), 4.5))
    ax.bar(x - 0.2, avg, 0.4, label="mean |S| over the sweep (seed 000 Fig. 14)")
    ax.bar(x + 0.2, loc, 0.4, label=f"|S| at nominal (±{study.rel_step:.0%})")
    ax.set_xticks(x, names, rotation=45, ha="right")
    ax.set_xlabel("suspension parameter")
    ax.set_ylabel("sensitivity |S| (-)")
    ax.set_title(f"Average sensitivity of the linear critical speed — {study.vehicle}")
    ax.legend()
    ax.grid(True, axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


SEED000_FINDING = (
    "seed 000 §5 (Fig. 14): primary longitudinal stiffness Kpx and secondary "
    "lateral damping Csy are the two parameters that move the critical speed "
    "most; Ksy, Kpy, Cpy follow; Cpz and Csz have almost no effect"
)


def report_markdown(study: LocalStudy, plots: dict[str, str] | None = None) -> str:
    """Markdown report: table of S at nominal and mean |S|, dominant parameters beside
    seed 000's finding, plot links."""
    lines = [f"# Local sensitivity of the linear critical speed — {study.vehicle}", ""]
    lines.append(
        f"Nominal overall linear critical speed: "
        f"{study.nominal_critical_speed_mps:.2f} m/s "
        f"({study.nominal_critical_speed_mps * KMH:.1f} km/h); search range "
        f"{study.v_range_mps[0]:.0f}–{study.v_range_mps[1]:.0f} m/s."
    )
    lines.append(
        f"S = (ΔVc/Vc)/(Δx/x) (seed 000 Eq. 5.1): at nominal by central difference "
        f"±{study.rel_step:.0%}; over each sweep (nominal·10^−"
        f"{study.settings.get('decades_below')}…10^+"
        f"{study.settings.get('decades_above')}, {study.settings.get('points')} "
        "log-spaced points) as d ln Vc/d ln x. Wall time "
        f"{study.wall_time_s:.1f} s."
    )
    lines += [
        "",
        "| rank | parameter | key | nominal | S at nominal | mean abs S over sweep "
        "| Vc range over sweep (km/h) |",
        "|---|---|---|---|---|---|---|",
    ]
    for i, s in enumerate(study.ranking("average"), 1):
        vc = s.critical_speed_mps[np.isfinite(s.critical_speed_mps)] * KMH
        rng = f"{vc.min():.0f}–{vc.max():.0f}" if vc.size else "stable"
        if np.isnan(s.critical_speed_mps).any():
            rng += f" (stable at {int(np.isnan(s.critical_speed_mps).sum())} pts)"
        lines.append(
            f"| {i} | {s.short} | `{s.key}` | {s.nominal:.4g} {unit_of(s.key)} | "
            f"{s.local_sensitivity:+.3f} | {s.mean_abs_sensitivity:.3f} | {rng} |"
        )
    dom_avg = [short_name(k) for k in study.dominant(2, "average")]
    dom_loc = [short_name(k) for k in study.dominant(2, "local")]
    lines += [
        "",
        "## Dominant parameters",
        "",
        f"- this model, mean |S| over the sweeps: **{', '.join(dom_avg)}**",
        f"- this model, |S| at the nominal point: **{', '.join(dom_loc)}**",
        f"- {SEED000_FINDING}.",
        "",
    ]
    if plots:
        lines += ["## Plots", ""]
        for title, p in plots.items():
            lines.append(f"![{title}]({p})")
            lines.append("")
    return "\n".join(lines)
