"""The study report's analysis and tables: the Fig. 25 effect, the critical speeds by
method, and the Markdown table helpers."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from rig_studies.bifurcation import (
    MODES,
    SEED000_KMH,
    BifurcationResult,
    LinearModel,
)

if TYPE_CHECKING:  # annotations only: report imports this module
    from rig_studies.report import StudyResult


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


def fmt(v: Any, spec: str = ".3g") -> str:
    if v is None:
        return "—"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += [
        "| " + " | ".join(fmt(c) if not isinstance(c, str) else c for c in row) + " |"
        for row in rows
    ]
    return "\n".join(lines)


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


def ordering_reversed(bif: BifurcationResult) -> bool:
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
