"""Checks of the seed vehicles other than the demo's: why the Addis Ababa LRV (seed 003)
hunts below its service speed, with control runs (docs/vehicles.md §1).

``lrv_control_runs()`` returns the linear critical speed of ``addis_ababa_lrv`` as
configured (seed 003 Table 3.6 values as printed) and of named control runs that each
remove or bracket one candidate mechanism: the primary dampers (which seed 003 §3.4.1's
description of the bogie does not have), conicity (assumed), wheel radius (seed 003 A.2
says 660 mm, Appendix B 840 mm), creep coefficients (computed), primary stiffness, the
roller radius. ``wheelset_on_frame_kmh()`` is the Routh–Hurwitz critical speed of one
wheelset on a fixed frame with the same primary springs (REFERENCE §2), the bound the
wheelset modes reach when the primary dampers are removed.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

from rig_sim.core.simulator import RigSimulator
from rig_sim.core.stability import critical_speeds
from rig_sim.core.vehicle import build_model, load_vehicle

LRV = "addis_ababa_lrv"
KMH = 3.6
_NO_PRIMARY_DAMPERS = {
    "primary.longitudinal_damping_ns_per_m": 0.0,
    "primary.lateral_damping_ns_per_m": 0.0,
}

# (name, mechanism it removes or brackets, overrides). Values are the seed's own
# alternatives, the bracket of an assumed value, or zero (element removed); none is fitted.
LRV_CONTROLS: tuple[tuple[str, str, Mapping[str, float]], ...] = (
    ("as configured", "seed 003 Table 3.6 as printed", {}),
    (
        "no primary dampers",
        "c_px = c_py = 0 (seed 003 §3.4.1: chevron primary)",
        _NO_PRIMARY_DAMPERS,
    ),
    ("no primary lateral damper", "c_py = 0", {"primary.lateral_damping_ns_per_m": 0.0}),
    ("no primary long. damper", "c_px = 0", {"primary.longitudinal_damping_ns_per_m": 0.0}),
    (
        "c_px = c_py = 20 kN·s/m",
        "about a tenth of T3.6 c_py",
        {"primary.longitudinal_damping_ns_per_m": 20e3, "primary.lateral_damping_ns_per_m": 20e3},
    ),
    ("conicity 0.1", "assumed conicity, low bracket", {"contact.conicity": 0.1}),
    ("conicity 0.3", "assumed conicity, high bracket", {"contact.conicity": 0.3}),
    ("r0 0.42 m", "seed 003 Appendix B wheel 840 mm", {"wheelset.rolling_radius_m": 0.42}),
    (
        "creep x0.5",
        "computed creep coefficients halved",
        {"contact.longitudinal_creep_n": 4.10e6, "contact.lateral_creep_n": 3.685e6},
    ),
    (
        "creep x2",
        "computed creep coefficients doubled",
        {"contact.longitudinal_creep_n": 16.4e6, "contact.lateral_creep_n": 14.74e6},
    ),
    (
        "no gravitational stiffness",
        "W·λ/b term off",
        {"contact.gravitational_stiffness_factor": 0.0},
    ),
    ("k_px x10", "primary yaw stiffness", {"primary.longitudinal_stiffness_n_per_m": 6.0e6}),
    ("rollers R 0.5 m", "roller correction λ(1 + r0/R)", {"contact.roller_radius_m": 0.5}),
    (
        "T3.6 primary per wheelset (/2)",
        "element convention: T3.6 primary values per wheelset",
        {
            "primary.longitudinal_stiffness_n_per_m": 300e3,
            "primary.lateral_stiffness_n_per_m": 375e3,
            "primary.vertical_stiffness_n_per_m": 300e3,
            "primary.longitudinal_damping_ns_per_m": 60e3,
            "primary.lateral_damping_ns_per_m": 100e3,
            "primary.vertical_damping_ns_per_m": 85e3,
        },
    ),
    (
        "T3.6 primary per bogie (/4)",
        "element convention: T3.6 primary values per bogie",
        {
            "primary.longitudinal_stiffness_n_per_m": 150e3,
            "primary.lateral_stiffness_n_per_m": 187.5e3,
            "primary.vertical_stiffness_n_per_m": 150e3,
            "primary.longitudinal_damping_ns_per_m": 30e3,
            "primary.lateral_damping_ns_per_m": 50e3,
            "primary.vertical_damping_ns_per_m": 42.5e3,
        },
    ),
    (
        "no primary dampers, c_pz = 0",
        "all three primary dampers removed",
        {**_NO_PRIMARY_DAMPERS, "primary.vertical_damping_ns_per_m": 0.0},
    ),
    (
        "no primary dampers, c_pz = 0, c_sz / 10",
        "as above, secondary vertical damper a tenth",
        {
            **_NO_PRIMARY_DAMPERS,
            "primary.vertical_damping_ns_per_m": 0.0,
            "secondary.vertical_damping_ns_per_m": 40e3,
        },
    ),
    (
        "no primary dampers, conicity 0.3",
        "dampers removed, high conicity",
        {**_NO_PRIMARY_DAMPERS, "contact.conicity": 0.3},
    ),
    (
        "no primary dampers, rollers R 0.5 m",
        "dampers removed, on rollers",
        {**_NO_PRIMARY_DAMPERS, "contact.roller_radius_m": 0.5},
    ),
    (
        "no primary dampers, c_sx = 0",
        "dampers removed, no secondary long. damping",
        {**_NO_PRIMARY_DAMPERS, "secondary.longitudinal_damping_ns_per_m": 0.0},
    ),
)


@dataclass(frozen=True)
class ControlRun:
    name: str
    mechanism: str
    overrides: Mapping[str, float]
    critical_speed_kmh: float | None  # None: stable up to the search range
    limiting_mode: str | None
    frequency_hz: float | None

    def as_dict(self) -> dict:
        return {
            "name": self.name,
            "mechanism": self.mechanism,
            "overrides": dict(self.overrides),
            "critical_speed_kmh": self.critical_speed_kmh,
            "limiting_mode": self.limiting_mode,
            "frequency_hz": self.frequency_hz,
        }


def lrv_critical_speed(
    overrides: Mapping[str, float] | None = None, vehicle: str = LRV, v_max_mps: float = 150.0
) -> ControlRun:

    v = load_vehicle(vehicle, dict(overrides or {}))
    r = critical_speeds(build_model(v, mr_dampers=False), 2.0, v_max_mps, n_grid=120)
    vc = r.overall_mps
    return ControlRun(
        "",
        "",
        dict(overrides or {}),
        None if vc is None else vc * KMH,
        r.limiting_mode if vc is not None else None,
        r.limiting_frequency_hz if vc is not None else None,
    )


def lrv_control_runs(vehicle: str = LRV) -> list[ControlRun]:
    out = []
    for name, mechanism, ov in LRV_CONTROLS:
        r = lrv_critical_speed(ov, vehicle)
        out.append(ControlRun(name, mechanism, dict(ov), r.critical_speed_kmh, r.limiting_mode,
                              r.frequency_hz))  # fmt: skip
    return out


def wheelset_on_frame_kmh(vehicle: str = LRV) -> float:
    """REFERENCE §2 closed form: one wheelset of ``vehicle`` on a fixed frame held by its
    two axle boxes' primary springs (k_y = 2 k_py, k_ψ = 2 k_px d²), no damping."""

    v = load_vehicle(vehicle)
    m, inertia = v.get("wheelset.mass_kg"), v.get("wheelset.yaw_inertia_kgm2")
    f11, f22 = v.get("contact.longitudinal_creep_n"), v.get("contact.lateral_creep_n")
    b, r0, lam = (v.get("wheelset.semi_contact_distance_m"), v.get("wheelset.rolling_radius_m"),
                  v.get("contact.conicity"))  # fmt: skip
    d = v.get("primary.semi_lateral_spacing_m")
    ky = 2 * v.get("primary.lateral_stiffness_n_per_m")
    kpsi = 2 * v.get("primary.longitudinal_stiffness_n_per_m") * d * d
    a1 = 2 * (f22 * kpsi + f11 * b * b * ky)
    a3 = 2 * (m * f11 * b * b + inertia * f22)
    bb = m * kpsi + inertia * ky
    dd = 4 * f11 * f22 * b * b
    a0 = ky * kpsi + 4 * f11 * f22 * b * lam / r0
    den = m * inertia * a1**2 + a3**2 * a0 - a1 * a3 * bb
    return math.inf if den <= 0 else math.sqrt(a1 * a3 * dd / den) * KMH


def lrv_damping_ratios(vehicle: str = LRV) -> dict[str, float]:
    """Single-mode damping ratios the T3.6 dampers give (ζ = c/(2√(k·m)), totals)."""

    v = load_vehicle(vehicle)
    mc, mb = v.get("carbody.mass_kg"), v.get("bogie.mass_kg")
    lat_c, lat_k = (
        4 * v.get("secondary.lateral_damping_ns_per_m"),
        4 * v.get("secondary.lateral_stiffness_n_per_m"),
    )
    ver_c, ver_k = (
        4 * v.get("secondary.vertical_damping_ns_per_m"),
        4 * v.get("secondary.vertical_stiffness_n_per_m"),
    )
    pz_c, pz_k = (
        4 * v.get("primary.vertical_damping_ns_per_m"),
        4 * v.get("primary.vertical_stiffness_n_per_m"),
    )
    return {
        "carbody lateral on secondary": lat_c / (2 * math.sqrt(lat_k * mc)),
        "carbody bounce on secondary": ver_c / (2 * math.sqrt(ver_k * mc)),
        "bogie frame bounce on primary": pz_c / (2 * math.sqrt(pz_k * mb)),
    }


def lrv_hunting_amplitude_mm(
    overrides: Mapping[str, float] | None = None,
    speed_kmh: float = 60.0,
    duration_s: float = 12.0,
    vehicle: str = LRV,
) -> float:
    """Time-domain control: largest wheelset lateral displacement (mm) over the last 2 s
    after a 2 mm kick on an ideal track, nonlinear contact (creep saturation, flange).
    60 km/h is the speed seed 003 simulates (§3.5)."""
    import numpy as np

    v = load_vehicle(vehicle, dict(overrides or {}))
    sim = RigSimulator(v, speed_mps=speed_kmh / KMH, mr_dampers=False, nonlinear_contact=True)
    sim.perturb(0.002)
    iy = [sim.model.dof_index[f"{w}.lateral"] for w in sim.wheelset_names]
    n = round(duration_s / sim.control_period_s)
    tail = round(2.0 / sim.control_period_s)
    peak = 0.0
    empty = np.zeros(0)
    for k in range(n):
        sim.step(empty)
        if k >= n - tail:
            peak = max(peak, float(np.max(np.abs(sim.state_vector[iy]))))
    return peak * 1e3


def format_lrv(
    runs: list[ControlRun],
    closed_form_kmh: float,
    ratios: Mapping[str, float],
    hunting_mm: Mapping[str, float] | None = None,
) -> str:
    lines = [
        "addis_ababa_lrv (seed 003): linear critical speed, service speed 70 km/h",
        f"{'control run':38} {'Vc km/h':>8} {'f Hz':>6}  limiting mode   [mechanism]",
    ]
    for r in runs:
        vc = f"{r.critical_speed_kmh:8.1f}" if r.critical_speed_kmh is not None else "  stable"
        f = f"{r.frequency_hz:6.2f}" if r.frequency_hz is not None else "     -"
        lines.append(f"{r.name:38} {vc} {f}  {r.limiting_mode or '-'}   [{r.mechanism}]")
    lines.append(
        f"one wheelset on a fixed frame, same primary springs (Routh-Hurwitz): "
        f"{closed_form_kmh:.1f} km/h"
    )
    lines.append("T3.6 damping ratios: " + ", ".join(f"{k} {z:.2f}" for k, z in ratios.items()))
    for name, mm in (hunting_mm or {}).items():
        lines.append(
            f"time domain, 60 km/h, 2 mm kick, {name}: wheelset peak {mm:.2f} mm (last 2 s)"
        )
    return "\n".join(lines)


HUNTING_RUNS: dict[str, Mapping[str, float]] = {
    "as configured": {},
    "no primary dampers": _NO_PRIMARY_DAMPERS,
}
