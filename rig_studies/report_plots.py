"""The study report's plots (matplotlib, Agg backend): one PNG per figure of PLOTS."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from rig_common.metrics import G0_MPS2
from rig_studies.bifurcation import (
    MODES,
    SEED000_KMH,
    BifurcationResult,
)
from rig_studies.campaign import CampaignResult
from rig_studies.report_tables import fig25_effect
from rig_studies.seed000_evidence import Evidence

PLOTS = {
    "rms_vs_current": "rms_vs_current.png",
    "time_histories": "time_histories.png",
    "damping_ratio": "damping_ratio.png",
    "bifurcation": "bifurcation.png",
    "critical_speeds": "critical_speeds.png",
    "csy_sweep": "csy_sweep.png",
}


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
