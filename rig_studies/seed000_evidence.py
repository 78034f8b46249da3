"""Evidence behind the seed 000 comparison: the damper card, the lock-up sweep, critical
speed against viscous Csy, sensitivity brackets of the assumed values, the provenance of
every number, and the qualitative checks (PASS / FAIL-EXPLAINED / FAIL).

All linear (eigenvalue) work here is cheap; the time-domain control runs of the checks
live in :mod:`rig_cli.demo`, which decides when a check needs one.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from damper_ctrl.core.mr_damper import MRDamperParams, large_scale_yield, load_damper
from rig_common.resources import resolve_config
from rig_sim.core.stability import critical_speeds
from rig_sim.core.vehicle import build_model, load_vehicle
from rig_studies.bifurcation import damper_describing_function
from rig_studies.random_track import random_track_sweep

KMH = 3.6
CSY_SWEEP_NS_PER_M = tuple(float(c) for c in np.logspace(4, np.log10(5e5), 13))
# seed 002 Table 2 sampling range of K_px, "adopted in different types of high-speed trains"
KPX_RANGE_N_PER_M = (10e6, 120e6)
LOCKUP_SWEEP_N_PER_M = (0.0, 0.1e6, 0.2e6, 0.3e6, 0.5e6, 0.7e6, 0.85e6, 1.0e6, 2.0e6)


def _vc_kmh(model, v_max_kmh: float = 900.0) -> tuple[float | None, str | None, float | None]:
    r = critical_speeds(model, 5.0, v_max_kmh / KMH)
    vc = None if r.overall_mps is None else r.overall_mps * KMH
    return vc, r.limiting_mode, r.limiting_frequency_hz


def linear_critical(vehicle: str, c_eq: float, k_eq: float = 0.0, **overrides: float):
    """(Vc km/h or None, limiting mode, its frequency Hz) with the MR dampers as c_eq, k_eq
    at the damper; ``overrides`` are dotted vehicle keys (e.g. contact.conicity=0.2)."""
    v = load_vehicle(vehicle, {k.replace("__", "."): x for k, x in overrides.items()})
    model = build_model(
        v, mr_equivalent_damping_ns_per_m=c_eq, mr_equivalent_stiffness_n_per_m=k_eq
    )
    return _vc_kmh(model)


def csy_sweep(
    vehicle: str, c_values: Sequence[float] = CSY_SWEEP_NS_PER_M, **overrides: float
) -> list[tuple]:
    """(c N·s/m per damper, Vc km/h, limiting mode, f Hz) for a viscous secondary damper."""
    return [(c, *linear_critical(vehicle, c, **overrides)) for c in c_values]


def lockup_sweep(
    vehicle: str, damping_ns_per_m: float, k_values: Sequence[float] = LOCKUP_SWEEP_N_PER_M
) -> list[tuple]:
    """(k N/m per damper in parallel, Vc, mode, f): where a pre-yield spring locks the
    secondary suspension (issue 14: 831 -> 123 km/h on high_speed_train at ~1 MN/m)."""
    return [(k, *linear_critical(vehicle, damping_ns_per_m, k)) for k in k_values]


def lockup_threshold(sweep: Sequence[tuple]) -> tuple[float, float] | None:
    """(k below, k above) the first collapse of Vc to under half of its k = 0 value."""
    v0 = sweep[0][1]
    for (k_lo, *_), (k_hi, vc, *_) in zip(sweep, sweep[1:], strict=False):
        if v0 is not None and vc is not None and vc < 0.5 * v0:
            return k_lo, k_hi
    return None


@dataclass(frozen=True)
class DamperCardRow:
    current_a: float
    yield_force_n: float  # alpha(I) z_max
    pre_yield_stiffness_n_per_m: float  # alpha(I) A: slope of alpha z at z = 0
    describing: tuple[tuple[float, float, float, float], ...]  # (stroke m, f Hz, k_eq, c_eq)


def damper_card(
    damper: str | MRDamperParams,
    currents_a: Sequence[float],
    strokes_m: Sequence[float],
    frequencies_hz: Sequence[float],
) -> list[DamperCardRow]:
    """Per current: yield force, pre-yield stiffness and the describing function."""
    params = load_damper(damper) if isinstance(damper, str) else damper
    rows = []
    for current in currents_a:
        df = tuple(
            (x, f, *damper_describing_function(current, x, f, params))
            for x in strokes_m
            for f in frequencies_hz
        )
        rows.append(DamperCardRow(current, *large_scale_yield(params, current), df))
    return rows


def scaled_damper(params: MRDamperParams, yield_scale: float = 1.0, slip_scale: float = 1.0):
    """The set with its yield force times ``yield_scale`` and its pre-yield slip 1/A times
    ``slip_scale`` (z_max kept): the brackets of the two assumed damper values."""
    c = params.coefficients
    coeffs = dataclasses.replace(
        c,
        alpha_n=tuple(a * yield_scale for a in c.alpha_n),
        A=c.A / slip_scale,
        gamma=c.gamma / slip_scale,
        beta=c.beta / slip_scale,
    )
    return dataclasses.replace(params, coefficients=coeffs, name=f"{params.name}-bracket")


def mr_linear_speeds(
    vehicle: str, params: MRDamperParams, current_a: float, stroke_m: float, frequency_hz: float
) -> tuple[float | None, float | None]:
    """(viscous, describing-function) linear Vc km/h of the damper at one current."""
    k_eq, c_eq = damper_describing_function(current_a, stroke_m, frequency_hz, params)
    return linear_critical(vehicle, c_eq)[0], linear_critical(vehicle, c_eq, k_eq)[0]


# ------------------------------------------------------------------ provenance

_NUMERIC = re.compile(r"^\[?\s*[-+]?(\d|\.\d|\.inf)[\d.eE+\-, \]]*$")
_NUMBER = re.compile(r"^\s*([A-Za-z_][\w]*)\s*:\s*([-+.\w\[\], ]+?)\s*(?:#\s*(.*))?$")


@dataclass(frozen=True)
class Provenance:
    file: str
    key: str
    value: str
    tag: str  # "source" | "assumed" | "computed" | "derived" | "MISSING"
    comment: str


def _tag(comment: str) -> str:
    low = comment.lower()
    for tag in ("assumed", "computed", "derived"):
        if tag in low:
            return tag
    if re.search(r"seed \d{3}|table|§|eq\.|et al|\d{4}\)|reference", low) or low.startswith("a1"):
        return "source"
    return "MISSING" if not comment.strip() else "source"


def provenance(kind: str, name: str) -> list[Provenance]:
    """Every numeric value of config/<kind>/<name>.yaml with its comment's tag; a value
    without a comment is MISSING (the report lists them: none should be)."""
    path = Path(resolve_config(kind, name))
    rows = []
    for line in path.read_text(encoding="utf-8").splitlines():
        m = _NUMBER.match(line)
        if not m or not _NUMERIC.match(m.group(2)):
            continue
        comment = (m.group(3) or "").strip()
        rows.append(Provenance(path.name, m.group(1), m.group(2), _tag(comment), comment))
    return rows


# ------------------------------------------------------------------ qualitative checks


@dataclass(frozen=True)
class Check:
    name: str
    verdict: str  # PASS | FAIL | FAIL-EXPLAINED | NOT SHOWN
    evidence: str
    pair: tuple[str, str] = ("", "")  # (lower, higher) damper modes of an ordering check


def ordering_check(
    name: str,
    low: float | None,
    high: float | None,
    what: str,
    or_equal: bool = False,
    pair: tuple[str, str] = ("", ""),
) -> Check:
    """PASS when ``high`` > ``low`` (or >= with ``or_equal``; km/h medians, None = above
    the grid)."""
    if low is None and high is None:
        return Check(name, "NOT SHOWN", f"{what}: neither is bracketed by the grid")
    hi = np.inf if high is None else high
    lo = np.inf if low is None else low
    verdict = "PASS" if hi > lo or (or_equal and hi >= lo) else "FAIL"
    return Check(name, verdict, f"{what}: {_kmh(low)} vs {_kmh(high)} km/h", pair)


def _kmh(v: float | None) -> str:
    return "above the grid" if v is None else f"{v:g}"


def unstable_by_en14363(row: dict) -> bool:
    """EN 14363's simplified bogie stability (seed 002 §2.2; the bogie-frame accelerometer
    seed 000 reads): sliding RMS above the limit. Where the run is too short for the 100 m
    window (NaN), the limit-cycle amplitude's ``hunting`` flag stands in."""
    value, limit = float(row["en14363_max_rms_mps2"]), float(row["en14363_limit_mps2"])
    return bool(row["hunting"]) if math.isnan(value) else value > limit


def fig25_check(rows: Sequence[dict]) -> Check:
    """At the lowest rig speed where 0 A is unstable (EN 14363), RMS bogie acceleration
    must fall from 0 A to the highest constant current (seed 000 Fig. 25, compared as a
    ratio in m/s²); the evidence names the lowest current that is stable there (seed 000:
    0.8 A at 350 km/h)."""
    name = "RMS bogie acceleration falls with current where 0 A is unstable (Fig. 25)"
    const = [
        {**r, "current_a": 0.0 if r["strategy"] == "passive_off" else float(r["current_a"])}
        for r in rows
        if r["strategy"] in ("constant", "passive_off")
    ]
    off = sorted(
        (r for r in const if r["current_a"] == 0.0 and unstable_by_en14363(r)),
        key=lambda r: r["speed_kmh"],
    )
    if not off:
        return Check(name, "NOT SHOWN", "0 A is stable (EN 14363) at every rig-test speed")
    speed = off[0]["speed_kmh"]
    at = sorted((r for r in const if r["speed_kmh"] == speed), key=lambda r: r["current_a"])
    top = at[-1]
    ratio = top["rms_bogie_accel_mps2"] / off[0]["rms_bogie_accel_mps2"]
    stable = [r["current_a"] for r in at if not unstable_by_en14363(r)]
    return Check(
        name,
        "PASS" if ratio < 1.0 else "FAIL",
        f"{speed:g} km/h: {off[0]['rms_bogie_accel_mps2']:.2f} m/s² at 0 A → "
        f"{top['rms_bogie_accel_mps2']:.2f} m/s² at {top['current_a']:g} A (ratio "
        f"{ratio:.3f}); stable (EN 14363) from "
        + (f"{min(stable):g} A" if stable else "no current")
        + " there; seed 000 at 350 km/h: 13.25 g at 0 A → 10.1 g at 0.8 A (0.762), "
        "stable from 0.8 A",
    )


# ------------------------------------------------------------------ the demo's evidence


@dataclass
class Evidence:
    """Everything the report shows beside the three critical speeds."""

    vehicle: str
    damper: str
    frequency_hz: float
    card: list[DamperCardRow]
    lockup: list[tuple]
    lockup_between: tuple[float, float] | None
    csy: list[tuple]
    csy_track: list[tuple]
    csy_kpx_low: list[tuple]  # the track vehicle at seed 002 Table 2's lowest Kpx
    marks: dict[str, float]  # label -> c_eq N·s/m marked on the Csy plot
    brackets: list[tuple[str, str, str]]  # (assumption, range, how the headline moves)
    provenance: list[Provenance]
    checks: list[Check]
    control: dict[str, str]  # control-run label -> its critical speeds text


def _brackets(vehicle: str, params: MRDamperParams, f_hz: float) -> list[tuple[str, str, str]]:
    """How the linear headline (passive-off / passive-on at 2 mm, describing function)
    moves over each assumed value's plausible range."""

    def pair(p: MRDamperParams, **veh: float) -> str:
        out = []
        for current in (0.0, 1.0):
            k, c = damper_describing_function(current, 0.002, f_hz, p)
            vc = linear_critical(vehicle, c, k, **veh)[0]
            out.append("stable" if vc is None else f"{vc:.0f}")
        return " / ".join(out)

    rows = [("nominal", "—", pair(params))]
    for scale in (0.0, 3.0):
        rows.append(
            (
                "damper yield force (assumed split)",
                f"× {scale:g}",
                pair(scaled_damper(params, yield_scale=scale)),
            )
        )
    for scale in (0.5, 5.0):
        rows.append(
            (
                "damper pre-yield slip 1/A (assumed 1 mm)",
                f"× {scale:g}",
                pair(scaled_damper(params, slip_scale=scale)),
            )
        )
    for radius in (0.5, 1.0):
        rows.append(
            (
                "roller radius (assumed 0.685 m)",
                f"{radius:g} m",
                pair(params, contact__roller_radius_m=radius),
            )
        )
    for conicity in (0.10, 0.20):
        rows.append(
            ("conicity (assumed 0.15)", f"{conicity:g}", pair(params, contact__conicity=conicity))
        )
    for angle in (0.0, 0.05):
        rows.append(
            (
                "nominal contact angle on the rollers (assumed 0.025 rad)",
                f"{angle:g} rad",
                pair(params, contact__nominal_contact_angle_rad=angle),
            )
        )
    for kpx in KPX_RANGE_N_PER_M:
        rows.append(
            (
                "primary longitudinal stiffness (seed 002 A1 40 MN/m, assumed for seed 000)",
                f"{kpx / 1e6:g} MN/m (seed 002 Table 2 range)",
                pair(params, primary__longitudinal_stiffness_n_per_m=kpx),
            )
        )
    return rows


def control_settings(track, modes: Sequence[str], overrides: dict):
    """The random-track settings of a control run: ``track``'s, for ``modes``, with extra
    node ``overrides`` (a ``rig_sim.core.vehicle`` override replaces the sweep's vehicle)."""
    merged = {node: dict(v) for node, v in track.settings.overrides.items()}
    for node, values in overrides.items():
        merged.setdefault(node, {}).update(values)
    vehicle = merged.get("rig_sim", {}).pop("vehicle", track.settings.vehicle)
    return dataclasses.replace(
        track.settings, vehicle=vehicle, overrides=merged, modes=tuple(modes)
    )


def _control_run(track, modes, overrides: dict, run: dict):
    """The random-track sweep again for ``modes`` with extra node ``overrides``."""

    return random_track_sweep(control_settings(track, modes, overrides), **run)


def _kpx_vehicle_file(vehicle: str, kpx: float, out_dir: Path) -> Path:
    """A vehicle file: ``vehicle`` with another primary longitudinal stiffness."""
    path = out_dir / f"control_{vehicle}_kpx{kpx / 1e6:g}MN.yaml"
    path.write_text(
        f"# control run of the seed 000 check (demo report)\nextends: {vehicle}\n"
        f"name: {vehicle}_kpx{kpx / 1e6:g}\n"
        f"primary:\n  longitudinal_stiffness_n_per_m: {kpx!r}  # seed 002 Table 2 low end\n",
        encoding="utf-8",
    )
    return path


def _viscous_damper_file(damper: str, out_dir: Path) -> Path:
    import yaml

    data = yaml.safe_load(Path(resolve_config("dampers", damper)).read_text(encoding="utf-8"))
    data["parameters"]["alpha_n"] = [0.0]
    data["name"] = f"{data.get('name', damper)}_viscous_control"
    path = out_dir / "damper_viscous_control.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


# the mechanisms a failed ordering check is tested against, each by one control run
def _mechanisms(track, damper: str, out_dir: Path) -> list[tuple[str, dict]]:
    vehicle = track.settings.vehicle
    viscous = str(_viscous_damper_file(damper, out_dir))
    soft = str(_kpx_vehicle_file(vehicle, KPX_RANGE_N_PER_M[0], out_dir))
    return [
        (
            "the damper's yield force and pre-yield spring (control: the same damper, "
            "purely viscous)",
            {node: {"damper": viscous} for node in ("rig_sim", "damper_ctrl", "current_driver")},
        ),
        (
            "a critical speed insensitive to Csy at Kpx = 40 MN/m (control: Kpx = 10 MN/m, "
            "seed 002 Table 2's low end)",
            {"rig_sim": {"vehicle": soft}},
        ),
    ]


def _explain(checks: list[Check], track, damper: str, out_dir: Path, run: dict):
    """Failed ordering checks against each mechanism's control run: FAIL-EXPLAINED when
    removing the mechanism reverses the result, else FAIL (with what was tried)."""
    control: dict[str, str] = {}
    failed = [c for c in checks if c.verdict == "FAIL"]
    if not failed:
        return checks, control
    pairs = {c.name: c.pair for c in failed}
    modes = sorted({m for c in failed for m in c.pair})
    verdicts = {c.name: [] for c in failed}
    for mechanism, overrides in _mechanisms(track, damper, out_dir):
        result = _control_run(track, modes, overrides, run)
        med = {m: result.summary(m)[0] for m in modes}
        control[mechanism] = "; ".join(f"{m} {result.summary(m)[3]}" for m in modes)
        for name, (low, high) in pairs.items():
            redo = ordering_check(
                name, med[low], med[high], "control", or_equal="at or above" in name
            )
            verdicts[name].append((mechanism, redo))
    out = []
    for c in checks:
        if c.verdict != "FAIL":
            out.append(c)
            continue
        reversing = [(m, r) for m, r in verdicts[c.name] if r.verdict == "PASS"]
        if reversing:
            m, r = reversing[0]
            out.append(
                Check(
                    c.name,
                    "FAIL-EXPLAINED",
                    f"{c.evidence}; mechanism: {m}, which reverses it ({r.evidence})",
                )
            )
        else:
            tried = "; ".join(f"{m}: {r.evidence}" for m, r in verdicts[c.name])
            out.append(Check(c.name, "FAIL", f"{c.evidence}; no control run reverses it ({tried})"))
    return out, control


def collect_evidence(scenario, linear: dict, rows, track, out_dir: Path, run: dict) -> Evidence:
    """The damper card, sweeps, brackets, provenance and checks of a demo study."""
    vehicle, damper, f_hz = linear["vehicle"], linear["damper"], linear["frequency_hz"]
    params = load_damper(damper)
    card = damper_card(damper, (0.0, 0.5, 1.0, 1.5), (0.001, 0.002, 0.005), (f_hz,))
    lock = lockup_sweep(vehicle, damper_describing_function(0.0, 0.002, f_hz, params)[1])
    marks = {}
    for current, label in ((0.0, "0 A"), (1.0, "1 A")):
        for x in linear["amplitudes_m"]:
            marks[f"{label}, {x * 1e3:g} mm"] = damper_describing_function(
                current, x, f_hz, params
            )[1]
    track_vehicle = track.settings.vehicle if track is not None else vehicle
    prov = []
    for kind, name in (("vehicles", vehicle), ("vehicles", track_vehicle), ("dampers", damper)):
        if not any(p.file == Path(resolve_config(kind, name)).name for p in prov):
            prov += provenance(kind, name)
    checks, control = [], {}
    if track is not None:
        med = {m: track.summary(m)[0] for m in track.settings.modes}
        checks.append(
            ordering_check(
                "passive-on above passive-off",
                med.get("passive_off"),
                med.get("passive_on"),
                "random-track medians",
                pair=("passive_off", "passive_on"),
            )
        )
        checks.append(
            ordering_check(
                "semi-active at or above passive-on",
                med.get("passive_on"),
                med.get("semi_active"),
                "random-track medians",
                or_equal=True,
                pair=("passive_on", "semi_active"),
            )
        )
        checks, control = _explain(checks, track, damper, out_dir, run)
    checks.append(fig25_check(rows))
    return Evidence(
        vehicle=vehicle,
        damper=damper,
        frequency_hz=f_hz,
        card=card,
        lockup=lock,
        lockup_between=lockup_threshold(lock),
        csy=csy_sweep(vehicle),
        csy_track=csy_sweep(track_vehicle) if track_vehicle != vehicle else [],
        csy_kpx_low=csy_sweep(
            track_vehicle, primary__longitudinal_stiffness_n_per_m=KPX_RANGE_N_PER_M[0]
        ),
        marks=marks,
        brackets=_brackets(vehicle, params, f_hz),
        provenance=prov,
        checks=checks,
        control=control,
    )
