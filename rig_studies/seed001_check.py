"""Seed 001 side by side: the commuter 17-DOF vehicle under seed 001's sinusoidal input.

Seed 001 (Harun et al., "Analysis of primary and secondary lateral suspension system of
railway vehicle") drives its 17-DOF model (Table 1 DOF set, Table 2 values) with a 0.05 m
lateral sinusoidal track disturbance at 1 rad/s for 20 s and prints the RMS of the car
body's lateral displacement (m), lateral acceleration (m/s²), yaw angle and roll angle
(rad) while one suspension parameter is varied (Tables 3–6), and for its benchmark and
"proposed" sets (Table 7). This module runs the same cases on ``commuter_17dof`` with the
project's time-domain simulator (linear contact: seed 001's model is linear) and prints
ours next to the seed's values.

Which seed values are trusted (decided from the seed's own internal consistency, before
any comparison with our numbers; docs/vehicles.md §2):

* At 1 rad/s a steady sinusoid has |ÿ| = ω²·|y| = |y| numerically, so in every column the
  Acceleration row must be close to the Displacement row. 21 of the 26 printed pairs agree
  within 3.5 %; in five the one value is ten times smaller than its partner: a dropped
  digit (0.002854 for 0.02854, ...). Those cells are compared with the digit restored and
  marked ``slip``.
* The benchmark column is the same run in Tables 3–7 (0.028 / 0.0274 / 0.001436 /
  0.001291 in Tables 3–6). Table 7's benchmark yaw 0.002076 contradicts it, and its
  "63.8 %" reduction matches neither 0.002076 → 0.001436 (30.8 %) nor any other pair, so
  Table 7's yaw row is not trusted (row ``UNTRUSTED``, not scored).
* The Table 5 and Table 6 headers say "Primary" for the secondary parameters k2y, c2y (the
  text says secondary): label slips, values kept.

Tolerance (fixed before the first run): a row PASSes when our RMS is within ±20 % of the
trusted seed value. Seed 001 does not give its running speed, conicity (its "λ = 56 000,
tyre slip ratio" is not a conicity) or how its RMS window treats the start-up transient,
and its Eq. 3–8 carry sign slips, so closer agreement cannot be expected; the trend
across each table (sign of the change from the benchmark column) is printed as well.
A failing row is FAIL-EXPLAINED only when a named control run (:data:`CONTROL_RUNS`)
that removes the mechanism brings it within tolerance; otherwise it stays FAIL.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from rig_sim.core.excitation import SinusoidalExcitation
from rig_sim.core.simulator import RigSimulator
from rig_sim.core.vehicle import load_vehicle

VEHICLE = "commuter_17dof"
AMPLITUDE_M = 0.05  # seed 001 "0.05 m lateral sinusoidal track amplitude"
OMEGA_RAD_S = 1.0  # seed 001 "1 rad/sec (0.159 Hz)"
DURATION_S = 20.0  # seed 001 "for a period of 20 seconds"
SPEED_MPS = 25.0  # assumed (seed 001 gives none): config/excitation/sinusoidal_seed001.yaml
TOLERANCE = 0.20  # relative, per row (module docstring)
QUANTITIES = ("displacement", "acceleration", "yaw", "roll")
UNITS = {"displacement": "m", "acceleration": "m/s2", "yaw": "rad", "roll": "rad"}

K1Y = "primary.lateral_stiffness_n_per_m"
C1Y = "primary.lateral_damping_ns_per_m"
K2Y = "secondary.lateral_stiffness_n_per_m"
C2Y = "secondary.lateral_damping_ns_per_m"


@dataclass(frozen=True)
class SeedValue:
    """One printed cell of seed 001: value as printed, the value trusted, and why."""

    printed: float
    trusted: float | None = None  # None: as printed; NaN: not trusted
    note: str = ""

    @property
    def value(self) -> float:
        return self.printed if self.trusted is None else self.trusted


def _slip(printed: float, note: str) -> SeedValue:
    return SeedValue(printed, printed * 10.0, f"slip: {note}")


_UNTRUSTED = "untrusted: Table 7 yaw contradicts Tables 3-6 benchmark (0.001436) and its 63.8 %"


@dataclass(frozen=True)
class SeedCase:
    table: str
    label: str
    overrides: Mapping[str, float]
    seed: Mapping[str, SeedValue]


def _case(table: str, label: str, overrides: Mapping[str, float], d, a, y, r) -> SeedCase:
    vals = {}
    for q, v in zip(QUANTITIES, (d, a, y, r), strict=True):
        vals[q] = v if isinstance(v, SeedValue) else SeedValue(float(v))
    return SeedCase(table, label, dict(overrides), vals)


def seed_cases() -> list[SeedCase]:
    """Seed 001 Tables 3–7, columns in print order (benchmark = Table 2 values)."""
    cases: list[SeedCase] = []
    t3 = {  # Table 3: primary lateral spring stiffness k1y (N/m)
        1.9e5: (0.03051, 0.03014, 0.001171, 0.001391),
        2.9e5: (0.02903, 0.02888, 0.001337, 0.00133),
        3.9e5: (0.028, 0.0274, 0.001436, 0.001291),
        4.9e5: (0.02728, 0.02673, 0.001499, 0.001258),
        5.9e5: (0.02662, 0.02672, 0.001541, 0.001228),
    }
    for k, vals in t3.items():
        cases.append(_case("T3", f"k1y={k:.3g}", {K1Y: k}, *vals))
    t4 = {  # Table 4: primary lateral damping c1y (N s/m)
        0.0: (_slip(0.002854, "acceleration 0.02729"), 0.02729, 0.001593, 0.001328),
        1.8e3: (0.028, 0.0274, 0.001436, 0.001291),
        2.8e3: (0.02823, 0.02807, 0.001432, 0.001278),
        3.8e3: (0.02934, 0.02898, 0.001379, 0.001316),
        4.8e3: (0.02922, _slip(0.002896, "displacement 0.02922"), 0.00137, 0.001296),
    }
    for c, vals in t4.items():
        cases.append(_case("T4", f"c1y={c:.3g}", {C1Y: c}, *vals))
    t5 = {  # Table 5: secondary lateral spring stiffness k2y (N/m); header says "Primary"
        1e3: (0.01605, 0.01642, 0.001284, 0.0006686),
        2.5e3: (0.02203, 0.02182, 0.001371, 0.0009331),
        4.5e3: (0.028, 0.0274, 0.001436, 0.001291),
        6.5e3: (0.0275, 0.0277, 0.001515, 0.001412),
        8.5e3: (0.02354, _slip(0.002421, "displacement 0.02354"), 0.001601, 0.00131),
    }
    for k, vals in t5.items():
        cases.append(_case("T5", f"k2y={k:.3g}", {K2Y: k}, *vals))
    t6 = {  # Table 6: secondary lateral damping c2y (N s/m); header says "Primary"
        2.5e3: (0.04461, 0.04321, 0.001644, 0.001994),
        3.5e3: (0.03478, _slip(0.003344, "displacement 0.03478"), 0.001569, 0.001574),
        4.5e3: (0.028, 0.0274, 0.001436, 0.001291),
        5.5e3: (_slip(0.00235, "acceleration 0.0231"), 0.0231, 0.001209, 0.001098),
        6.5e3: (0.02023, 0.02038, 0.001187, 0.0009636),
    }
    for c, vals in t6.items():
        cases.append(_case("T6", f"c2y={c:.3g}", {C2Y: c}, *vals))
    untrusted = SeedValue(0.002076, math.nan, _UNTRUSTED)
    cases.append(_case("T7", "benchmark", {}, 0.028, 0.0274, untrusted, 0.001291))
    proposed = {K1Y: 5.9e5, C1Y: 4.8e3, K2Y: 1e3, C2Y: 6.5e3}  # seed 001 "proposed parameters"
    untrusted_p = SeedValue(0.001436, math.nan, _UNTRUSTED)
    cases.append(_case("T7", "proposed", proposed, 0.01541, 0.01563, untrusted_p, 0.0005998))
    return cases


def run_case(
    overrides: Mapping[str, float] | None = None,
    *,
    speed_mps: float = SPEED_MPS,
    vehicle: str = VEHICLE,
    duration_s: float = DURATION_S,
    control_period_s: float = 2e-3,
) -> dict[str, float]:
    """RMS of carbody lateral displacement, acceleration (centre), yaw, roll over the run.

    The leading wheelset meets the sinusoid at t = 0 (the vehicle at rest before), each
    following wheelset its position over the speed later, as on a track; contact linear.
    """

    v = load_vehicle(vehicle, dict(overrides or {}))
    wavelength = speed_mps * 2.0 * math.pi / OMEGA_RAD_S
    probe = RigSimulator(v, speed_mps=speed_mps, mr_dampers=False, nonlinear_contact=False)
    x_lead = max(probe.model.body(w).x_m for w in probe.wheelset_names)
    exc = SinusoidalExcitation(AMPLITUDE_M, wavelength, start_distance_m=x_lead)
    sim = RigSimulator(
        v,
        speed_mps=speed_mps,
        excitation=exc,
        mr_dampers=False,
        nonlinear_contact=False,
        control_period_s=control_period_s,
    )
    idx = sim.model.dof_index
    iy, ipsi, iphi = idx["carbody.lateral"], idx["carbody.yaw"], idx["carbody.roll"]
    i_acc = sim.sensors().carbody_accel_locations.index("centre")
    n = round(duration_s / control_period_s)
    rec = np.empty((n, 4))
    empty = np.zeros(0)
    for k in range(n):
        sim.step(empty)
        x = sim.state_vector
        rec[k, 0], rec[k, 2], rec[k, 3] = x[iy], x[ipsi], x[iphi]
        rec[k, 1] = sim.sensors().carbody_lateral_accel[i_acc]
    rms = np.sqrt(np.mean(rec**2, axis=0))
    return dict(zip(QUANTITIES, (float(r) for r in rms), strict=True))


# Control runs: name -> the mechanism it removes and the overrides that remove it. Our
# carbody stands 2.36 m (T2 h1) above 4.5 kN/m secondary springs with a roll restraint of
# only 4·k2z·b3² = 35 kN·m/rad (T2; seed 001 neglects the anti-roll bar), so its lowest
# mode is a lower-sway roll-lateral mode at 0.07 Hz, below the 0.159 Hz input: the body
# rolls (RMS ~0.013 rad) instead of following. Seed 001's 0.0013 rad says its body hardly
# rolls. Restraining roll removes that mechanism; nothing is fitted.
CONTROL_RUNS: dict[str, dict] = {
    "roll-restrained": {
        "mechanism": "carbody lower-sway roll (anti-roll stiffness 1e8 N·m/rad)",
        "overrides": {"secondary.anti_roll_stiffness_nm_per_rad": 1e8},
    },
}


@dataclass
class Row:
    table: str
    label: str
    quantity: str
    ours: float
    seed: SeedValue
    verdict: str = ""
    ratio: float = math.nan
    explained_by: str = ""

    def as_dict(self) -> dict:
        return {
            "table": self.table,
            "case": self.label,
            "quantity": self.quantity,
            "ours": self.ours,
            "seed_printed": self.seed.printed,
            "seed_trusted": self.seed.value,
            "note": self.seed.note,
            "ratio": self.ratio,
            "verdict": self.verdict,
            "explained_by": self.explained_by,
        }


@dataclass
class Comparison:
    rows: list[Row] = field(default_factory=list)
    speed_mps: float = SPEED_MPS
    tolerance: float = TOLERANCE
    controls: dict[str, list[Row]] = field(default_factory=dict)

    def counts(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.rows:
            out[r.verdict] = out.get(r.verdict, 0) + 1
        return out


def _verdict(ours: float, seed: SeedValue, tol: float) -> tuple[str, float]:
    ref = seed.value
    if not math.isfinite(ref):
        return "UNTRUSTED", math.nan
    ratio = ours / ref
    return ("PASS" if abs(ratio - 1.0) <= tol else "FAIL"), ratio


def compare(
    *,
    speed_mps: float = SPEED_MPS,
    tolerance: float = TOLERANCE,
    cases: Sequence[SeedCase] | None = None,
    extra_overrides: Mapping[str, float] | None = None,
) -> Comparison:
    """Run every seed case and score each (case, quantity) row against the seed."""
    cmp = Comparison(speed_mps=speed_mps, tolerance=tolerance)
    for case in cases if cases is not None else seed_cases():
        ov = dict(extra_overrides or {})
        ov.update(case.overrides)
        ours = run_case(ov, speed_mps=speed_mps)
        for q in QUANTITIES:
            verdict, ratio = _verdict(ours[q], case.seed[q], tolerance)
            cmp.rows.append(Row(case.table, case.label, q, ours[q], case.seed[q], verdict, ratio))
    return cmp


def format_table(cmp: Comparison) -> str:
    """Plain-text side-by-side table (one line per row)."""
    lines = [
        f"seed 001 Tables 3-7 vs commuter_17dof, 0.05 m at 1 rad/s, {DURATION_S:.0f} s, "
        f"V = {cmp.speed_mps * 3.6:.0f} km/h (assumed), tolerance +/-{cmp.tolerance:.0%}",
        f"{'table':5} {'case':12} {'quantity':12} {'ours':>10} {'seed':>10} {'ratio':>6}  "
        f"verdict         note",
    ]
    for r in cmp.rows:
        seed = r.seed.value
        seed_s = f"{seed:10.4g}" if math.isfinite(seed) else f"({r.seed.printed:.4g})"
        ratio_s = f"{r.ratio:6.2f}" if math.isfinite(r.ratio) else "     -"
        verdict = r.verdict + (f" [{r.explained_by}]" if r.explained_by else "")
        lines.append(
            f"{r.table:5} {r.label:12} {r.quantity:12} {r.ours:10.4g} {seed_s:>10} {ratio_s}  "
            f"{verdict:15} {r.seed.note}"
        )
    for name, rows in cmp.controls.items():
        mech = CONTROL_RUNS.get(name, {}).get("mechanism", "")
        lines.append(f"control run {name!r} ({mech}), failing cases only:")
        for r in rows:
            ratio_s = f"{r.ratio:6.2f}" if math.isfinite(r.ratio) else "     -"
            lines.append(
                f"  {r.table:5} {r.label:12} {r.quantity:12} {r.ours:10.4g} "
                f"{r.seed.value:10.4g} {ratio_s}  {r.verdict}"
            )
    counts = cmp.counts()
    lines.append("summary: " + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    return "\n".join(lines)


def apply_controls(cmp: Comparison, controls: Mapping[str, dict] | None = None) -> None:
    """Rerun every case that has a FAIL row under each control run; a FAIL row becomes
    FAIL-EXPLAINED [control] when that control brings it within tolerance."""
    controls = CONTROL_RUNS if controls is None else controls
    cases = {(c.table, c.label): c for c in seed_cases()}
    failing = sorted({(r.table, r.label) for r in cmp.rows if r.verdict == "FAIL"})
    for name, spec in controls.items():
        rows: list[Row] = []
        for key in failing:
            case = cases[key]
            ov = dict(spec["overrides"])
            ov.update(case.overrides)
            ours = run_case(ov, speed_mps=cmp.speed_mps)
            for q in QUANTITIES:
                verdict, ratio = _verdict(ours[q], case.seed[q], cmp.tolerance)
                rows.append(Row(case.table, case.label, q, ours[q], case.seed[q], verdict, ratio))
        cmp.controls[name] = rows
        by_key = {(r.table, r.label, r.quantity): r for r in rows}
        for r in cmp.rows:
            c = by_key.get((r.table, r.label, r.quantity))
            if r.verdict == "FAIL" and c is not None and c.verdict == "PASS":
                r.verdict, r.explained_by = "FAIL-EXPLAINED", name


def as_json(cmp: Comparison) -> dict:
    return {
        "vehicle": VEHICLE,
        "amplitude_m": AMPLITUDE_M,
        "omega_rad_s": OMEGA_RAD_S,
        "duration_s": DURATION_S,
        "speed_mps": cmp.speed_mps,
        "tolerance": cmp.tolerance,
        "rows": [r.as_dict() for r in cmp.rows],
        "controls": {
            name: {
                "mechanism": CONTROL_RUNS.get(name, {}).get("mechanism", ""),
                "rows": [r.as_dict() for r in rows],
            }
            for name, rows in cmp.controls.items()
        },
        "counts": cmp.counts(),
    }


def seed_equations_carbody_rms(
    k2y: float = 4.5e3, c2y: float = 4.5e3, duration_s: float = DURATION_S
) -> dict[str, float]:
    """Seed 001's own car-body equations (Eq. 6 lateral, Eq. 8 roll, Table 2 values as
    printed: roll spring 4·k2z, roll damper 4·c2z, lever h1 for the springs and h2 for the
    dampers), driven by bogies that follow the 0.05 m / 1 rad/s input exactly (bogie roll
    zero). An independent check of which printed numbers can belong together: it gives a
    roll RMS ~12x Table 3's, as our full model does."""
    from scipy.integrate import solve_ivp

    m, inertia = 16803.0, 41254.0  # T2 m_c, I_cz
    k2z, c2z, h1, h2 = 4.5e3, 1.8e3, 2.36, 1.36  # T2

    def rhs(t, x):
        y, th, yd, thd = x
        yb, ybd = (
            AMPLITUDE_M * math.sin(OMEGA_RAD_S * t),
            AMPLITUDE_M * OMEGA_RAD_S * math.cos(OMEGA_RAD_S * t),
        )
        fk = 4 * k2y * (yb - y - h1 * th)
        ydd = (fk + 4 * c2y * (ybd - yd - h1 * thd)) / m
        thdd = -4 * k2z * th - 4 * c2z * thd + h1 * fk + h2 * 4 * c2y * (ybd - yd - h2 * thd)
        return [yd, thd, ydd, thdd / inertia]

    t = np.linspace(0.0, duration_s, 20001)
    sol = solve_ivp(rhs, (0.0, duration_s), [0.0] * 4, t_eval=t, rtol=1e-9, atol=1e-12)
    acc = np.gradient(sol.y[2], t)

    def rms(v):
        return float(np.sqrt(np.mean(v**2)))

    return {"displacement": rms(sol.y[0]), "acceleration": rms(acc), "roll": rms(sol.y[1])}


def quick_cases() -> list[SeedCase]:
    """Table 7 only (benchmark and proposed sets): two runs, for a time-limited report."""
    return [c for c in seed_cases() if c.table == "T7"]


def format_markdown(cmp: Comparison) -> str:
    """The side-by-side table as Markdown, for a report."""
    lines = [
        f"Seed 001 Tables 3-7 vs `{VEHICLE}`: 0.05 m lateral sinusoid at 1 rad/s, "
        f"{DURATION_S:.0f} s, V = {cmp.speed_mps * 3.6:.0f} km/h (assumed), tolerance "
        f"±{cmp.tolerance:.0%} (docs/vehicles.md §2).",
        "",
        "| table | case | quantity | ours | seed | ratio | verdict |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in cmp.rows:
        seed = r.seed.value
        seed_s = f"{seed:.4g}" if math.isfinite(seed) else f"({r.seed.printed:.4g}) untrusted"
        if r.seed.note.startswith("slip"):
            seed_s += f" (printed {r.seed.printed:.4g})"
        ratio_s = f"{r.ratio:.2f}" if math.isfinite(r.ratio) else "-"
        verdict = r.verdict + (f" ({r.explained_by})" if r.explained_by else "")
        lines.append(
            f"| {r.table} | {r.label} | {r.quantity} | {r.ours:.4g} | {seed_s} | {ratio_s} | "
            f"{verdict} |"
        )
    lines.append("")
    lines.append("Counts: " + ", ".join(f"{k} {v}" for k, v in sorted(cmp.counts().items())))
    return "\n".join(lines)
