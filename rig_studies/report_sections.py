"""The study report's longer sections, one function per section (lines of Markdown)."""

from __future__ import annotations

import os
from datetime import datetime, timezone
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from rig_common.metrics import G0_MPS2
from rig_studies.bifurcation import (
    MODES,
    SEED000_KMH,
)
from rig_studies.report_plots import PLOTS
from rig_studies.report_tables import (
    critical_speed_lines,
    critical_speed_rows,
    fig25_effect,
    fmt,
    markdown_table,
    ordering_reversed,
)

if TYPE_CHECKING:  # annotations only: report imports this module
    from rig_studies.report import StudyResult


def mode_analysis_lines(study: StudyResult, effects) -> list[str]:
    """Explain the Fig. 25 check with the linear models (what the data say, not a verdict
    fixed in advance): the effect by speed, then the linearised damper."""
    return _fig25_effect_lines(study, effects) + _linear_damper_lines(study)


def _fig25_effect_lines(study: StudyResult, effects) -> list[str]:
    """Our passive-off critical speed, RMS against current by speed, and whether the
    effect holds above that speed."""
    lines = []
    bif = study.bifurcation
    above = []
    if bif is not None and "passive_off" in bif.settings.modes:
        lines.append(
            f"Our nonlinear passive-off critical speed is **{bif.describe('passive_off')} "
            f"km/h**; seed 000 tests at 350 km/h because its passive-off vehicle hunts there."
        )
        c = bif.critical_speed_kmh("passive_off")
        if c is not None:
            above = [e for e in effects if e["speed_kmh"] > c]
    if effects:
        rows = [
            (
                f"{e['speed_kmh']:g}",
                ", ".join(f"{c:g}" for c in e["currents_a"]),
                ", ".join(f"{v / G0_MPS2:.3f}" for v in e["rms_mps2"]),
                f"{e['change'] * 100:+.1f} %",
                e["falls"],
            )
            for e in effects
        ]
        header = (
            "speed km/h",
            "currents A",
            "RMS bogie accel g",
            "change 0 A → max",
            "falls monotonically",
        )
        lines.append(markdown_table(header, rows))
    holds = [e for e in effects if e["falls"]]
    if above:
        verdict = all(e["falls"] for e in above)
        lines.append(
            f"Above our passive-off critical speed the effect "
            f"{'holds' if verdict else 'does not hold'}."
        )
    elif effects:
        lines.append(
            "None of the rig-test speeds is above our passive-off critical speed, so the "
            "Fig. 25 situation (a passive-off vehicle already hunting, calmed by current) does "
            f"not arise here. RMS falls monotonically with current at {len(holds)} of "
            f"{len(effects)} speeds."
        )
    return lines


def _linear_damper_lines(study: StudyResult) -> list[str]:
    """The MR damper linearised at constant current: equivalent damping and stiffness,
    passive-on linear critical speeds, the viscous-damping sweep, the time-domain limit
    cycle of the energised runs."""
    lin = [m for m in study.linear if m.mode == "passive_on"]
    if not lin:
        return []
    off_c = ", ".join(
        f"{m.c_eq_ns_per_m / 1e3:.0f}"
        for m in study.linear
        if m.mode == "passive_off" and m.kind == "viscous"
    )
    on_c = ", ".join(f"{m.c_eq_ns_per_m / 1e3:.0f}" for m in lin if m.kind == "viscous")
    on_k = ", ".join(f"{m.k_eq_n_per_m / 1e6:.2f}" for m in lin if m.kind != "viscous")
    amps = ", ".join(f"{m.amplitude_m * 1e3:g}" for m in lin if m.kind == "viscous")
    crit = "; ".join(
        f"{m.kind} at {m.amplitude_m * 1e3:g} mm: "
        + (
            "stable to 900 km/h"
            if m.critical_kmh is None
            else f"{m.critical_kmh:.0f} km/h, {m.limiting_mode}, {m.limiting_frequency_hz:.2f} Hz"
        )
        for m in lin
    )
    lines = [
        f"**Mode analysis.** Linearising the MR damper at constant current (strokes {amps} "
        f"mm; table in *Linear stability*): at 0 A it is a light damper (c_eq ≈ {off_c} "
        f"kN·s/m); at 1 A a stronger one (c_eq ≈ {on_c} kN·s/m) with a spring share "
        f"(k_eq ≈ {on_k} MN/m, against the 0.133 MN/m air spring per side). Passive-on "
        f"linear critical speeds: {crit}."
    ]
    if study.damping_sweep:
        lines.append(
            "Linear critical speed against a purely viscous secondary lateral "
            "damper (per damper) — the optimum the energised MR damper overshoots:"
        )
        rows = [
            (f"{c / 1e3:g}", "stable ≤ 900" if v is None else f"{v:.0f}", mode or "—")
            for c, v, mode in study.damping_sweep
        ]
        lines.append(markdown_table(("c kN·s/m", "Vc km/h", "limiting mode"), rows))
    lines += _energised_limit_cycle_lines(study)
    lines.append(
        "Found, not tuned. The damper's force levels come from seed 002 Table 2's Csy "
        "range; its yield share and pre-yield slip are assumptions, bracketed in "
        "*Sensitivity brackets of the assumed values* (seed 000 gives no damper values)."
    )
    return lines


def _energised_limit_cycle_lines(study: StudyResult) -> list[str]:
    """At the top campaign speed: the limit cycle of the energised (>= 0.9 A) runs that
    hunt, beside the 0 A run's."""
    rows = study.campaign.rows
    top = max((r["speed_kmh"] for r in rows), default=None)
    hunting = [
        r
        for r in rows
        if r["speed_kmh"] == top and r["mean_coil_current_a"] >= 0.9 and r["hunting"]
    ]
    if not hunting:
        return []
    f = np.median([r["limit_cycle_frequency_hz"] for r in hunting])
    off = [r for r in rows if r["speed_kmh"] == top and r["current_a"] == 0]
    off_text = (
        f"; 0 A: {off[0]['limit_cycle_amplitude_m'] * 1e3:.1f} mm at "
        f"{off[0]['limit_cycle_frequency_hz']:.1f} Hz"
        if off
        else ""
    )
    amplitudes_mm = [r["limit_cycle_amplitude_m"] * 1e3 for r in hunting]
    return [
        f"In the time domain at {top:g} km/h the energised runs "
        f"({', '.join(r['controller'] for r in hunting)}) settle into a limit cycle of "
        f"{min(amplitudes_mm):.1f}–{max(amplitudes_mm):.1f} mm at ≈{f:.1f} "
        f"Hz{off_text} (wheelset lateral displacement, forced response included)."
    ]


def checks_section(study: StudyResult) -> list[str]:
    ev = study.evidence
    if ev is None:
        return ["No seed 000 evidence in this scenario (add a `random_track:` block)."]
    md = [
        markdown_table(
            ("check", "verdict", "evidence"),
            [(c.name, f"**{c.verdict}**", c.evidence) for c in ev.checks],
        ),
        "",
        "FAIL-EXPLAINED only when a control run that removes the named mechanism reverses the "
        "result; otherwise FAIL. Control runs change one thing, are not the headline, and no "
        "coefficient was iterated on these results.",
    ]
    if ev.control:
        md += ["", "Control runs (random track, same grid and seeds), median (range) km/h:", ""]
        md += [f"- {mechanism}: {text}" for mechanism, text in ev.control.items()]
    return md


def track_section(study: StudyResult) -> list[str]:
    track = study.random_track
    if track is None:
        return ["No random-track sweep in this scenario."]
    st = track.settings
    md = [
        f"Vehicle `{st.vehicle}`, excitation `{st.excitation}` (one realisation per seed), "
        f"speeds {st.speeds_kmh[0]:g}–{st.speeds_kmh[-1]:g} km/h every "
        f"{st.speeds_kmh[1] - st.speeds_kmh[0]:g} km/h, seeds {', '.join(map(str, st.seeds))}, "
        f"{st.duration_s:g} s per run, statistic over the last {st.tail_s:g} s. Criterion "
        "(docs/critical_speed_methods.md §3, with the record of its revision): RMS wheelset "
        "displacement relative to the track, unstable from half-way between its values at the "
        "two ends of the grid.",
        "",
    ]
    rows = []
    for mode in st.modes:
        per = track.per_seed(mode)
        rows.append(
            (
                MODES[mode].label,
                f"{SEED000_KMH[mode]:g}",
                track.summary(mode)[3],
                ", ".join(
                    f"{sc.bound}{sc.kmh:g}" if sc.kmh else f"> {st.speeds_kmh[-1]:g}" for sc in per
                ),
                ", ".join(str(s) for s in track.flagged(mode)) or "none",
            )
        )
    md.append(
        markdown_table(
            ("mode", "seed 000 km/h", "ours median (range)", "per seed", "non-monotone seeds"), rows
        )
    )
    return md


def evidence_sections(study: StudyResult) -> list[str]:
    ev = study.evidence
    md = ["", "## Evidence: critical speed against viscous Csy", ""]
    md.append(f"![critical speed against Csy]({PLOTS['csy_sweep']})")
    if ev is None:
        return md
    peak = max((r for r in ev.csy if r[1] is not None), key=lambda r: r[1], default=None)
    md += [
        "",
        markdown_table(
            ("Csy kN·s/m", f"Vc {ev.vehicle} km/h", "limiting mode", "f Hz"),
            [
                (f"{c / 1e3:.3g}", "stable" if v is None else f"{v:.0f}", m or "—", f)
                for c, v, m, f in ev.csy
            ],
        ),
    ]
    if peak is not None:
        md += [
            "",
            f"The curve peaks at **{peak[1]:.0f} km/h near {peak[0] / 1e3:.3g} kN·s/m** and "
            "falls beyond it as the carbody modes take over. Seed 000 Fig. 7 climbs and levels "
            "off, Fig. 10 'jumps to 136 m/s and then declines gently to 112 m/s', and Fig. 12's "
            "sensitivity to Csy peaks near 8×10⁵ N·s/m: the same rise–peak–fall shape, with "
            "our peak about a decade lower (compare shapes: the seed's linear 470–490 km/h "
            "disagree with its own ADAMS 275 km/h). Whether passive-on beats passive-off "
            "depends on where c_eq(0 A) and c_eq(1 A) (dotted) fall on this curve.",
        ]
    md += ["", "## Damper card and lock-up", ""]
    md.append(
        f"Damper `{ev.damper}`; describing function at the limiting mode's "
        f"{ev.frequency_hz:.2f} Hz."
    )
    md.append("")
    strokes = [d[0] for d in ev.card[0].describing]
    md.append(
        markdown_table(
            (
                "I A",
                "yield force N",
                "pre-yield stiffness MN/m",
                *[f"k_eq / c_eq at {x * 1e3:g} mm (MN/m / kN·s/m)" for x in strokes],
            ),
            [
                (
                    r.current_a,
                    f"{r.yield_force_n:.0f}",
                    f"{r.pre_yield_stiffness_n_per_m / 1e6:.3f}",
                    *[f"{k / 1e6:.3f} / {c / 1e3:.1f}" for _, _, k, c in r.describing],
                )
                for r in ev.card
            ],
        )
    )
    md += [
        "",
        "Parallel-spring sweep (linear, the 0 A c_eq at 2 mm, a spring per damper at the damper):",
        "",
    ]
    md.append(
        markdown_table(
            ("k per damper MN/m", "Vc km/h", "limiting mode", "f Hz"),
            [
                (f"{k / 1e6:g}", "stable" if v is None else f"{v:.0f}", m or "—", f)
                for k, v, m, f in ev.lockup
            ],
        )
    )
    between = ev.lockup_between
    md += [
        "",
        "Lock-up threshold: "
        + (
            f"between **{between[0] / 1e6:g} and {between[1] / 1e6:g} MN/m** per damper (Vc "
            "collapses to a carbody mode); compare the pre-yield stiffness and k_eq above."
            if between
            else "no collapse in the swept range."
        ),
    ]
    md += ["", "## Sensitivity brackets of the assumed values", ""]
    md.append(
        "Linear critical speed (describing function, 2 mm stroke) of passive-off / passive-on, "
        f"`{ev.vehicle}`, as each assumed value moves over its plausible range:"
    )
    md += ["", markdown_table(("assumption", "value", "Vc off / on km/h"), ev.brackets)]
    md += ["", "## Provenance", ""]
    md.append(
        markdown_table(
            ("file", "key", "value", "tag", "source or reason"),
            [
                (p.file, p.key, f"`{p.value}`", p.tag, p.comment or "**none**")
                for p in ev.provenance
            ],
        )
    )
    return md


def summary_section(study: StudyResult) -> list[str]:
    """Summary: where and how it ran, critical speeds, the Fig. 25 effect."""
    sc = study.campaign.scenario
    rows = study.campaign.rows
    bif = study.bifurcation
    md: list[str] = ["## Summary", ""]
    md.append(
        f"- Generated {datetime.now(timezone.utc).isoformat(timespec='seconds')} on "
        f"{os.uname().nodename} ({os.cpu_count()} CPUs), wall time "
        f"{study.wall_s:.1f} s."
    )
    md.append(f"- Vehicle `{sc.vehicle}`; {len(rows)} rig-test runs; loop: {study.path_note}")
    crit = critical_speed_rows(bif, study.linear)
    md.append(
        "- Critical speeds (km/h), ours vs seed 000: "
        + "; ".join(f"{MODES[m].label}: nonlinear {n}, seed 000 {s:g}" for m, s, n, _, _ in crit)
        + "."
    )
    effects = fig25_effect(rows)
    md.append(
        "- Fig. 25 effect (RMS falls as current rises): "
        + ", ".join(
            f"{e['speed_kmh']:g} km/h {'yes' if e['falls'] else 'no'} ({e['change'] * 100:+.0f} %)"
            for e in effects
        )
        + "."
    )
    md += [f"- {n}" for n in study.notes]
    md += ["", "Critical speeds (km/h), every method:", "", "```"]
    md += critical_speed_lines(study)
    md += ["```"]
    return md


def seed000_checks_section(study: StudyResult) -> list[str]:
    """The seed 000 checks (checks_section) under their heading."""
    md: list[str] = ["", "## Seed 000 checks", ""]
    md += checks_section(study)
    return md


def configuration_section(study: StudyResult) -> list[str]:
    """The scenario's settings and what the durations allow."""
    sc = study.campaign.scenario
    bif = study.bifurcation
    md: list[str] = ["", "## Configuration", ""]
    md.append(f"Scenario `{sc.source}`. {sc.description}".strip())
    md.append("")
    md.append(
        markdown_table(
            ("setting", "value"),
            [
                ("speeds km/h", ", ".join(f"{s:g}" for s in sc.speeds_kmh)),
                ("controllers", ", ".join(c.label for c in sc.controllers)),
                ("excitation", f"`{sc.excitation}`"),
                ("seeds", ", ".join(str(s) for s in sc.seeds)),
                (
                    "duration per run",
                    f"{sc.duration_s:g} s (metrics after {sc.discard_s:g} s; "
                    f"limit cycle over the last {sc.tail_s:g} s)",
                ),
                ("initial wheelset disturbance", f"{sc.initial_wheelset_lateral_m * 1e3:g} mm"),
                ("nonlinear contact", str(sc.nonlinear_contact)),
                (
                    "bifurcation",
                    "none"
                    if bif is None
                    else f"speeds {', '.join(f'{v:g}' for v in bif.settings.speeds_kmh)} km/h, "
                    f"{bif.settings.duration_s:g} s each, tail {bif.settings.tail_s:g} s, fixed "
                    f"{bif.settings.disturbance_m * 1e3:g} mm disturbance at every speed",
                ),
            ],
        )
    )
    md.append("")
    md.append(
        "Durations are chosen so the whole study finishes in a few minutes on a 2-core "
        "machine; they are short for ride indices (Sperling and UIC 518 on a few "
        "seconds of record are indicative, EN 14363 needs ≥ 100 m after the discarded "
        "start and is NaN otherwise)."
    )

    return md


def rig_test_section(study: StudyResult) -> list[str]:
    """The rig test (seed 000 §7): one row per run, with what each index means."""
    rows = study.campaign.rows
    md: list[str] = ["", "## Rig test (seed 000 §7)", ""]
    md.append(f"![RMS bogie acceleration vs current]({PLOTS['rms_vs_current']})")
    md.append("")
    md.append(
        markdown_table(
            (
                "speed km/h",
                "controller",
                "seed",
                "RMS bogie g",
                "EN14363 max/limit m/s²",
                "Sperling lat.",
                "UIC518 m/s²",
                "Y/Q",
                "LC amp. mm",
                "LC f Hz",
                "mean I A",
            ),
            [
                (
                    f"{r['speed_kmh']:g}",
                    r["controller"],
                    str(r["seed"]),
                    r["rms_bogie_accel_g"],
                    f"{fmt(r['en14363_max_rms_mps2'])}/{fmt(r['en14363_limit_mps2'])}",
                    r["sperling_lateral"],
                    r["uic518_carbody_mps2"],
                    r["nadal_max_y_over_q"],
                    r["limit_cycle_amplitude_m"] * 1e3,
                    r["limit_cycle_frequency_hz"],
                    r["mean_coil_current_a"],
                )
                for r in rows
            ],
        )
    )
    md.append("")
    md.append(
        "RMS bogie acceleration: the raw lateral bogie-frame accelerometer with the "
        "largest RMS (seed 000 quotes 10–13 g, which no real bogie frame sustains; the "
        "comparison is the trend with current). Y/Q: lateral wheelset contact force "
        "over the static wheel load (whole-vehicle weight / number of wheels), i.e. the "
        "whole wheelset force attributed to one wheel. LC: limit cycle of the wheelset "
        "lateral displacement (largest wheelset); under excitation it includes the forced "
        "response."
    )

    return md


def fig25_and_histories_section(study: StudyResult) -> list[str]:
    """The Fig. 25 check and the time histories."""
    effects = fig25_effect(study.campaign.rows)
    md: list[str] = ["", "## Seed 000 Fig. 25 check", ""]
    md += [x + "\n" for x in mode_analysis_lines(study, effects)]

    md += ["## Time histories", ""]
    md.append(f"![time histories]({PLOTS['time_histories']})")

    return md


def linear_stability_section(study: StudyResult) -> list[str]:
    """Linear stability: the damping-ratio plot and each linear model."""
    md: list[str] = ["", "## Linear stability", ""]
    md.append(f"![damping ratio vs speed]({PLOTS['damping_ratio']})")
    md.append("")
    if study.linear:
        md.append(
            markdown_table(
                (
                    "mode",
                    "model",
                    "I A",
                    "stroke mm",
                    "f Hz",
                    "c_eq kN·s/m",
                    "k_eq MN/m",
                    "Vc km/h",
                    "limiting mode",
                    "f at Vc Hz",
                ),
                [
                    (
                        m.mode,
                        m.kind,
                        m.current_a,
                        m.amplitude_m * 1e3,
                        m.frequency_hz,
                        m.c_eq_ns_per_m / 1e3,
                        m.k_eq_n_per_m / 1e6,
                        "stable ≤ 900" if m.critical_kmh is None else f"{m.critical_kmh:.0f}",
                        m.limiting_mode or "—",
                        m.limiting_frequency_hz,
                    )
                    for m in study.linear
                ],
            )
        )
        md.append("")
        md.append(
            "viscous: the MR damper as `equivalent_viscous_damping` (loop-area energy "
            "equivalence) at the stated stroke and frequency; describing-function: the "
            "same c_eq plus the in-phase first-harmonic stiffness k_eq, both added to the "
            "stiffness matrix at the damper's own attachment points. Semi-active has no constant "
            "linear equivalent (n/a)."
        )
    else:
        md.append("No linear models in this scenario.")

    return md


def bifurcation_section(study: StudyResult) -> list[str]:
    """The brute-force nonlinear critical speed (seed 002 §4.2 method)."""
    bif = study.bifurcation
    md: list[str] = ["", "## Nonlinear critical speed (brute force)", ""]
    md.append(f"![bifurcation diagram]({PLOTS['bifurcation']})")
    md.append("")
    if bif is not None:
        md.append(
            "Method (seed 002 §4.2): every speed is started from the **same fixed "
            f"disturbance** ({bif.settings.disturbance_m * 1e3:g} mm on every wheelset, at "
            "rest otherwise) on an ideal track, run "
            f"{bif.settings.duration_s:g} s, and the limit-cycle amplitude read over the "
            f"last {bif.settings.tail_s:g} s; the diagram is read downwards and the "
            f"critical speed is where the amplitude falls below "
            f"{bif.settings.threshold_m * 1e3:g} mm. '>' / '<' = not bracketed by the "
            "sweep (600 km/h is the rig's speed limit)."
        )
        md.append("")
        md.append(
            markdown_table(
                ("mode", "speed km/h", "amplitude mm", "f Hz", "growth (2nd/1st half)", "wheelset"),
                [
                    (
                        p.mode,
                        f"{p.speed_kmh:g}",
                        p.amplitude_m * 1e3,
                        p.frequency_hz,
                        p.growth_ratio,
                        p.wheelset,
                    )
                    for p in bif.points
                ],
            )
        )
    else:
        md.append("No bifurcation sweep in this scenario (add a `bifurcation:` block).")

    return md


def critical_speeds_section(study: StudyResult) -> list[str]:
    """Critical speeds by mode against seed 000, and the ordering."""
    bif = study.bifurcation
    crit = critical_speed_rows(bif, study.linear)
    md: list[str] = ["", "## Critical speeds by mode", ""]
    md.append(f"![critical speeds]({PLOTS['critical_speeds']})")
    md.append("")
    md.append(
        markdown_table(
            (
                "mode",
                "seed 000 km/h",
                "ours nonlinear km/h",
                "ours linear viscous",
                "ours linear describing-function",
            ),
            [(MODES[m].label, f"{s:g}", n, lv, ld) for m, s, n, lv, ld in crit],
        )
    )
    md.append("")
    if bif is not None:
        ours = " / ".join(
            f"{MODES[m].label} {bif.describe(m)}" for m in MODES if m in bif.settings.modes
        )
        tail = (
            " — the ordering is reversed on our default vehicle (see the Fig. 25 check)."
            if ordering_reversed(bif)
            else "."
        )
        md.append(
            "Seed 000's claim is the ordering passive-off < passive-on < semi-active. "
            f"Ours (nonlinear): {ours} km/h{tail}"
        )
    else:
        md.append(
            "Seed 000's claim is the ordering passive-off < passive-on < semi-active. "
            "No nonlinear sweep in this scenario."
        )

    return md


def throughput_section(study: StudyResult) -> list[str]:
    """How long the runs took."""
    rows = study.campaign.rows
    campaign = study.campaign
    md: list[str] = ["", "## Throughput", ""]
    md.append(
        markdown_table(
            ("what", "value"),
            [
                ("rig-test runs", f"{len(rows)} in {campaign.wall_s:.1f} s on {campaign.executor}"),
                ("simulated time", f"{campaign.sim_s:.1f} s"),
                ("throughput", f"{campaign.throughput:.2f} simulated s per wall s"),
                *[(k, f"{v:.1f} s") for k, v in study.timings.items()],
            ],
        )
    )

    return md


def files_section(study: StudyResult, tables: list[Path]) -> list[str]:
    """The files written beside report.md."""
    rows = study.campaign.rows
    bif = study.bifurcation
    md: list[str] = ["", "## Files", ""]
    files = [p.name for p in tables]
    if bif is not None:
        files.append("bifurcation.csv")
    if study.linear:
        files.append("linear.csv")
    if study.random_track is not None:
        files.append("random_track.csv (the statistic of every run)")
    files += list(PLOTS.values())
    mcaps = [r["mcap_path"] for r in rows if r.get("mcap_path")]
    md += [f"- `{f}`" for f in files]
    if mcaps:
        md.append(f"- {len(mcaps)} MCAP recordings (column `mcap_path`), e.g. `{mcaps[0]}`")
    return md
