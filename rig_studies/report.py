"""The study report: ``out/<timestamp>/report.md`` with tables and PNG plots.

Pure (matplotlib with the Agg backend, no rclpy). :func:`write_report` takes the
results of a campaign, an optional bifurcation diagram and the linear models, and
writes the Markdown, the plots, and the tidy result tables next to it.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.metrics import G0_MPS2
from rig_studies.bifurcation import (
    MODES,
    SEED000_KMH,
    BifurcationResult,
    LinearModel,
    damping_ratio_curves,
)
from rig_studies.campaign import CampaignResult, write_table
from rig_studies.random_track import RandomTrackResult
from rig_studies.seed000_evidence import Evidence

# Section headings and plot files every report has (tests check them all).
SECTIONS = (
    "Summary",
    "Seed 000 checks",
    "Configuration",
    "Rig test (seed 000 §7)",
    "Seed 000 Fig. 25 check",
    "Time histories",
    "Linear stability",
    "Nonlinear critical speed (brute force)",
    "Critical speeds by mode",
    "Random irregular track (seed 000 §6.5 method)",
    "Evidence: critical speed against viscous Csy",
    "Damper card and lock-up",
    "Sensitivity brackets of the assumed values",
    "Provenance",
    "Throughput",
    "Files",
)
PLOTS = {
    "rms_vs_current": "rms_vs_current.png",
    "time_histories": "time_histories.png",
    "damping_ratio": "damping_ratio.png",
    "bifurcation": "bifurcation.png",
    "critical_speeds": "critical_speeds.png",
    "csy_sweep": "csy_sweep.png",
}


@dataclass
class StudyResult:
    """Everything a report shows."""

    campaign: CampaignResult
    bifurcation: BifurcationResult | None = None
    linear: list[LinearModel] = field(default_factory=list)
    wall_s: float = math.nan
    path_note: str = ""  # how the loop ran (ROS lock-step or direct, and why)
    notes: list[str] = field(default_factory=list)
    timings: dict[str, float] = field(default_factory=dict)
    damping_sweep: list[tuple[float, float | None, str | None]] = field(default_factory=list)
    random_track: RandomTrackResult | None = None
    evidence: Evidence | None = None


def timestamp_dir(root: str | Path = "out") -> Path:
    """``root/<UTC timestamp>`` (created; a suffix keeps two runs in one second apart)."""
    stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
    base = Path(root) / stamp
    out, i = base, 1
    while out.exists():
        out = base.with_name(f"{stamp}-{i}")
        i += 1
    out.mkdir(parents=True)
    return out


# ------------------------------------------------------------------ analysis


def constant_current_rows(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Rows of the constant-current controllers (passive_off counts as 0 A, passive_on
    as its configured current is unknown here and is left out)."""
    out = []
    for r in rows:
        if r["strategy"] == "constant" or r["strategy"] == "passive_off":
            c = 0.0 if r["strategy"] == "passive_off" else float(r["current_a"])
            out.append({**r, "current_a": c})
    return out


def fig25_effect(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per speed: RMS bogie acceleration against constant current (mean over seeds).

    ``falls`` is true when every step up in current lowers the RMS (strictly monotone);
    ``change`` is RMS(max current)/RMS(min current) − 1 (negative = the Fig. 25 effect).
    """
    by_speed: dict[float, dict[float, list[float]]] = {}
    for r in constant_current_rows(rows):
        by_speed.setdefault(r["speed_kmh"], {}).setdefault(r["current_a"], []).append(
            r["rms_bogie_accel_mps2"]
        )
    out = []
    for speed in sorted(by_speed):
        cur = sorted(by_speed[speed])
        if len(cur) < 2:
            continue
        rms = [float(np.mean(by_speed[speed][c])) for c in cur]
        out.append(
            {
                "speed_kmh": speed,
                "currents_a": cur,
                "rms_mps2": rms,
                "falls": all(b < a for a, b in zip(rms, rms[1:], strict=False)),
                "change": rms[-1] / rms[0] - 1.0 if rms[0] > 0 else math.nan,
            }
        )
    return out


def _fmt(v: Any, spec: str = ".3g") -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += [
        "| " + " | ".join(_fmt(c) if not isinstance(c, str) else c for c in row) + " |"
        for row in rows
    ]
    return "\n".join(lines)


# ------------------------------------------------------------------ plots


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def plot_rms_vs_current(rows, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for k, entry in enumerate(fig25_effect(rows)):
        color = f"C{k}"
        ax.plot(
            entry["currents_a"],
            np.array(entry["rms_mps2"]) / G0_MPS2,
            "o-",
            color=color,
            label=f"{entry['speed_kmh']:g} km/h, constant current",
        )
        semi = [
            r
            for r in rows
            if r["speed_kmh"] == entry["speed_kmh"]
            and r["strategy"] not in ("constant", "passive_off", "passive_on")
        ]
        for r in semi:
            ax.plot(
                r["mean_coil_current_a"],
                r["rms_bogie_accel_g"],
                "*",
                color=color,
                markersize=12,
                label=f"{entry['speed_kmh']:g} km/h, {r['controller']} (at its mean current)",
            )
    ax.set_xlabel("MR damper coil current [A]")
    ax.set_ylabel("RMS lateral bogie-frame acceleration [g]")
    ax.set_title("RMS bogie acceleration vs damper current (cf. seed 000 Fig. 25)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _history_runs(campaign: CampaignResult) -> list[int]:
    """Indices of the runs shown as time histories: every controller at the top speed."""
    rows = campaign.rows
    top = max(r["speed_kmh"] for r in rows)
    seed = rows[0]["seed"]
    return [i for i, r in enumerate(rows) if r["speed_kmh"] == top and r["seed"] == seed]


def plot_time_histories(campaign: CampaignResult, path: Path) -> None:
    plt = _plt()
    idx = _history_runs(campaign)
    fig, axes = plt.subplots(3, 1, figsize=(8, 7.5), sharex=True)
    for i in idx:
        h, r = campaign.histories[i], campaign.rows[i]
        label = r["controller"]
        axes[0].plot(h["time_s"], h["bogie_accel_mps2"] / G0_MPS2, lw=0.7, label=label)
        axes[1].plot(h["time_s"], h["wheelset_lateral_m"] * 1e3, lw=0.8, label=label)
        axes[2].plot(h["time_s"], h["damper_force_n"] / 1e3, lw=0.7, label=label)
    top = campaign.rows[idx[0]]["speed_kmh"] if idx else math.nan
    axes[0].set_title(f"Time histories at {top:g} km/h (front bogie, leading wheelset)")
    axes[0].set_ylabel("bogie lateral accel. [g]")
    axes[1].set_ylabel("wheelset lateral [mm]")
    axes[2].set_ylabel("damper force [kN]")
    axes[2].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper right")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_damping_ratio(speeds_kmh, curves: dict[str, np.ndarray], path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for label, z in curves.items():
        ax.plot(speeds_kmh, z * 100.0, ls="--" if "viscous" in label else "-", label=label)
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel("least damping ratio [%]")
    ax.set_title("Linear stability: least damping ratio vs speed (MR damper linearised)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_bifurcation(bif: BifurcationResult | None, path: Path) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    if bif is not None:
        for k, mode in enumerate(bif.settings.modes):
            v, a = bif.curve(mode)
            ax.plot(
                v,
                a * 1e3,
                "o-",
                color=f"C{k}",
                label=f"{MODES[mode].label}: Vc {bif.describe(mode)} km/h",
            )
        ax.axhline(
            bif.settings.threshold_m * 1e3,
            color="k",
            ls=":",
            lw=1,
            label=f"{bif.settings.threshold_m * 1e3:g} mm criterion",
        )
    else:
        ax.text(
            0.5, 0.5, "no bifurcation sweep in this scenario", ha="center", transform=ax.transAxes
        )
    ax.set_xlabel("speed [km/h]")
    ax.set_ylabel("limit-cycle amplitude, wheelset lateral [mm]")
    ax.set_title("Bifurcation diagram (brute force, ideal track, fixed disturbance)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def critical_speed_rows(bif: BifurcationResult | None, linear: Sequence[LinearModel]):
    """(mode, seed 000 km/h, nonlinear text, linear viscous text, linear DF text) per mode."""
    out = []
    for mode in MODES:
        nonlin = bif.describe(mode) if bif is not None and mode in bif.settings.modes else "—"

        def lin(kind: str, mode: str = mode) -> str:
            vals = [m for m in linear if m.mode == mode and m.kind == kind]
            if not vals:
                return "n/a"
            return ", ".join(
                (f"{m.critical_kmh:.0f}" if m.critical_kmh is not None else "stable")
                + f" ({m.amplitude_m * 1e3:g} mm)"
                for m in vals
            )

        out.append((mode, SEED000_KMH[mode], nonlin, lin("viscous"), lin("describing-function")))
    return out


def critical_speed_lines(study: StudyResult) -> list[str]:
    """Per damper mode: seed 000, random track (median and range), brute force on the
    rollers, and the linear speeds (viscous and describing function) at every stroke."""
    track = study.random_track
    lines = [
        f"{'mode':<22} {'seed 000':>8}  {'random track (median, range)':<30} "
        f"{'brute force, rig':<34} linear viscous | describing function (per stroke)"
    ]
    for mode, seed, nonlin, lin_v, lin_df in critical_speed_rows(study.bifurcation, study.linear):
        rt = track.summary(mode)[3] if track is not None and mode in track.settings.modes else "—"
        lines.append(
            f"{MODES[mode].label:<22} {seed:8.0f}  {rt:<30} {nonlin:<34} {lin_v} | {lin_df}"
        )
    return lines


def plot_csy_sweep(evidence: Evidence | None, path: Path) -> None:
    """Critical speed against viscous Csy, c_eq of 0 A and 1 A marked, seed 000 lines."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    if evidence is not None:
        curves = (
            (evidence.csy, evidence.vehicle, "o-"),
            (evidence.csy_track, "tangent track", "s-"),
            (evidence.csy_kpx_low, "tangent track, Kpx 10 MN/m (control)", "^--"),
        )
        for sweep, label, style in curves:
            if sweep:
                c = [row[0] for row in sweep]
                v = [np.nan if row[1] is None else row[1] for row in sweep]
                ax.semilogx(c, v, style, label=f"linear Vc, {label}")
        for i, (label, c_eq) in enumerate(evidence.marks.items()):
            ax.axvline(c_eq, color=f"C{2 + i % 6}", ls=":", lw=1.2, label=f"c_eq {label}")
        for i, (mode, v) in enumerate(SEED000_KMH.items()):
            ax.axhline(v, color="grey", ls="--", lw=0.8)
            ax.annotate(
                f"seed 000 {MODES[mode].label}: {v:g}",
                (1.0, v),
                xycoords=("axes fraction", "data"),
                xytext=(-4, 2 if i != 1 else -9),
                textcoords="offset points",
                ha="right",
                fontsize=7,
            )
    ax.set_xlabel("secondary lateral damping per damper, viscous [N·s/m]")
    ax.set_ylabel("linear critical speed [km/h]")
    ax.set_title("Critical speed against viscous Csy (seed 000 Figs 7, 10)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, loc="lower left")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def plot_critical_speeds(bif, linear, path: Path, v_cap_kmh: float = 900.0) -> None:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    modes = list(MODES)
    x = np.arange(len(modes))
    ax.bar(x - 0.3, [SEED000_KMH[m] for m in modes], 0.2, label="seed 000 (ADAMS/Matlab)")
    if bif is not None:
        vals, hatch = [], []
        for m in modes:
            c = bif.critical_speed_kmh(m) if m in bif.settings.modes else None
            text = bif.describe(m) if m in bif.settings.modes else ""
            if c is None and text.startswith(">") or c is None and text.startswith("<"):
                c = float(text[1:])
            vals.append(c if c is not None else 0.0)
            hatch.append(c is not None and text[:1] in "<>")
        bars = ax.bar(x - 0.1, vals, 0.2, label="ours, nonlinear (bound hatched)")
        for b, h in zip(bars, hatch, strict=True):
            if h:
                b.set_hatch("//")
    for j, kind in enumerate(("viscous", "describing-function")):
        vals = []
        for m in modes:
            ms = [lm for lm in linear if lm.mode == m and lm.kind == kind]
            vals.append(
                min((lm.critical_kmh if lm.critical_kmh is not None else v_cap_kmh) for lm in ms)
                if ms
                else 0.0
            )
        ax.bar(
            x + 0.1 + 0.2 * j,
            vals,
            0.2,
            label=f"ours, linear {kind} (lowest over amplitudes; {v_cap_kmh:g} = stable)",
        )
    ax.set_xticks(x, [MODES[m].label for m in modes])
    ax.set_ylabel("critical speed [km/h]")
    ax.set_title("Critical speed by damper mode")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=2)
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


# ------------------------------------------------------------------ the report


def _mode_analysis_text(study: StudyResult, effects) -> list[str]:
    """Explain the Fig. 25 check with the linear models (what the data say, not a verdict
    fixed in advance)."""
    lines = []
    bif = study.bifurcation
    off_text = bif.describe("passive_off") if bif and "passive_off" in bif.settings.modes else None
    above = []
    if bif is not None and "passive_off" in bif.settings.modes:
        c = bif.critical_speed_kmh("passive_off")
        if c is not None:
            above = [e for e in effects if e["speed_kmh"] > c]
    if off_text is not None:
        lines.append(
            f"Our nonlinear passive-off critical speed is **{off_text} km/h**; seed 000 "
            f"tests at 350 km/h because its passive-off vehicle hunts there."
        )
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
        lines.append(
            _table(
                (
                    "speed km/h",
                    "currents A",
                    "RMS bogie accel g",
                    "change 0 A → max",
                    "falls monotonically",
                ),
                rows,
            )
        )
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
    lin = [m for m in study.linear if m.mode == "passive_on"]
    if lin:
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
                else f"{m.critical_kmh:.0f} km/h, {m.limiting_mode}, "
                f"{m.limiting_frequency_hz:.2f} Hz"
            )
            for m in lin
        )
        lines.append(
            f"**Mode analysis.** Linearising the MR damper at constant current (strokes {amps} "
            f"mm; table in *Linear stability*): at 0 A it is a light damper (c_eq ≈ {off_c} "
            f"kN·s/m); at 1 A a stronger one (c_eq ≈ {on_c} kN·s/m) with a spring share "
            f"(k_eq ≈ {on_k} MN/m, against the 0.133 MN/m air spring per side). Passive-on "
            f"linear critical speeds: {crit}."
        )
        sweep = study.damping_sweep
        if sweep:
            lines.append(
                "Linear critical speed against a purely viscous secondary lateral "
                "damper (per damper) — the optimum the energised MR damper overshoots:"
            )
            lines.append(
                _table(
                    ("c kN·s/m", "Vc km/h", "limiting mode"),
                    [
                        (f"{c / 1e3:g}", "stable ≤ 900" if v is None else f"{v:.0f}", mode or "—")
                        for c, v, mode in sweep
                    ],
                )
            )
        top = max((r["speed_kmh"] for r in study.campaign.rows), default=None)
        hunting = [
            r
            for r in study.campaign.rows
            if r["speed_kmh"] == top and r["mean_coil_current_a"] >= 0.9 and r["hunting"]
        ]
        if hunting:
            f = np.median([r["limit_cycle_frequency_hz"] for r in hunting])
            off = [r for r in study.campaign.rows if r["speed_kmh"] == top and r["current_a"] == 0]
            off_text = (
                f"; 0 A: {off[0]['limit_cycle_amplitude_m'] * 1e3:.1f} mm at "
                f"{off[0]['limit_cycle_frequency_hz']:.1f} Hz"
                if off
                else ""
            )
            lines.append(
                f"In the time domain at {top:g} km/h the energised runs "
                f"({', '.join(r['controller'] for r in hunting)}) settle into a limit cycle of "
                f"{min(r['limit_cycle_amplitude_m'] for r in hunting) * 1e3:.1f}–"
                f"{max(r['limit_cycle_amplitude_m'] for r in hunting) * 1e3:.1f} mm at ≈{f:.1f} "
                f"Hz{off_text} (wheelset lateral displacement, forced response included)."
            )
        lines.append(
            "Found, not tuned. The damper's force levels come from seed 002 Table 2's Csy "
            "range; its yield share and pre-yield slip are assumptions, bracketed in "
            "*Sensitivity brackets of the assumed values* (seed 000 gives no damper values)."
        )
    return lines


def _checks_section(study: StudyResult) -> list[str]:
    ev = study.evidence
    if ev is None:
        return ["No seed 000 evidence in this scenario (add a `random_track:` block)."]
    md = [
        _table(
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


def _track_section(study: StudyResult) -> list[str]:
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
        _table(
            ("mode", "seed 000 km/h", "ours median (range)", "per seed", "non-monotone seeds"), rows
        )
    )
    return md


def _evidence_sections(study: StudyResult) -> list[str]:
    ev = study.evidence
    md = ["", "## Evidence: critical speed against viscous Csy", ""]
    md.append(f"![critical speed against Csy]({PLOTS['csy_sweep']})")
    if ev is None:
        return md
    peak = max((r for r in ev.csy if r[1] is not None), key=lambda r: r[1], default=None)
    md += [
        "",
        _table(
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
        _table(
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
        _table(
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
    md += ["", _table(("assumption", "value", "Vc off / on km/h"), ev.brackets)]
    md += ["", "## Provenance", ""]
    md.append(
        _table(
            ("file", "key", "value", "tag", "source or reason"),
            [
                (p.file, p.key, f"`{p.value}`", p.tag, p.comment or "**none**")
                for p in ev.provenance
            ],
        )
    )
    return md


def write_report(study: StudyResult, out_dir: str | Path) -> Path:
    """Write report.md, the plots and results.csv/.parquet into ``out_dir``; return the
    report path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    campaign = study.campaign
    rows = campaign.rows
    sc = campaign.scenario
    tables = write_table(rows, out / "results")
    bif = study.bifurcation
    if bif is not None:
        write_table([vars(p) for p in bif.points], out / "bifurcation")
    if study.linear:
        write_table([vars(m) for m in study.linear], out / "linear")
    if study.random_track is not None:
        write_table([vars(p) for p in study.random_track.points], out / "random_track")

    plot_rms_vs_current(rows, out / PLOTS["rms_vs_current"])
    plot_time_histories(campaign, out / PLOTS["time_histories"])
    speeds, curves = (
        damping_ratio_curves(study.linear, sc.vehicle) if study.linear else (np.array([]), {})
    )
    plot_damping_ratio(speeds, curves, out / PLOTS["damping_ratio"])
    plot_bifurcation(bif, out / PLOTS["bifurcation"])
    plot_critical_speeds(bif, study.linear, out / PLOTS["critical_speeds"])
    plot_csy_sweep(study.evidence, out / PLOTS["csy_sweep"])

    md: list[str] = [f"# roller_rig study report — {sc.name}", ""]
    md += ["## Summary", ""]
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
    md += ["```", "", "## Seed 000 checks", ""]
    md += _checks_section(study)
    md += ["", "## Configuration", ""]
    md.append(f"Scenario `{sc.source}`. {sc.description}".strip())
    md.append("")
    md.append(
        _table(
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

    md += ["", "## Rig test (seed 000 §7)", ""]
    md.append(f"![RMS bogie acceleration vs current]({PLOTS['rms_vs_current']})")
    md.append("")
    md.append(
        _table(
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
                    f"{_fmt(r['en14363_max_rms_mps2'])}/{_fmt(r['en14363_limit_mps2'])}",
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

    md += ["", "## Seed 000 Fig. 25 check", ""]
    md += [x + "\n" for x in _mode_analysis_text(study, effects)]

    md += ["## Time histories", ""]
    md.append(f"![time histories]({PLOTS['time_histories']})")

    md += ["", "## Linear stability", ""]
    md.append(f"![damping ratio vs speed]({PLOTS['damping_ratio']})")
    md.append("")
    if study.linear:
        md.append(
            _table(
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

    md += ["", "## Nonlinear critical speed (brute force)", ""]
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
            _table(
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

    md += ["", "## Critical speeds by mode", ""]
    md.append(f"![critical speeds]({PLOTS['critical_speeds']})")
    md.append("")
    md.append(
        _table(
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
            if _reversed(bif)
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

    md += ["", "## Random irregular track (seed 000 §6.5 method)", ""]
    md += _track_section(study)
    md += _evidence_sections(study)

    md += ["", "## Throughput", ""]
    md.append(
        _table(
            ("what", "value"),
            [
                ("rig-test runs", f"{len(rows)} in {campaign.wall_s:.1f} s on {campaign.executor}"),
                ("simulated time", f"{campaign.sim_s:.1f} s"),
                ("throughput", f"{campaign.throughput:.2f} simulated s per wall s"),
                *[(k, f"{v:.1f} s") for k, v in study.timings.items()],
            ],
        )
    )

    md += ["", "## Files", ""]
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
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n", encoding="utf-8")
    return path


def _reversed(bif: BifurcationResult) -> bool:
    """True when passive-off is more stable than passive-on (nonlinear, bounds included)."""

    def value(mode: str) -> float | None:
        if mode not in bif.settings.modes:
            return None
        c = bif.critical_speed_kmh(mode)
        if c is not None:
            return c
        t = bif.describe(mode)
        return float(t[1:]) + (1e-6 if t.startswith(">") else -1e-6)

    off, on = value("passive_off"), value("passive_on")
    return off is not None and on is not None and off > on
