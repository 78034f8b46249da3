"""The study report: ``out/<timestamp>/report.md`` with tables and PNG plots.

Pure (matplotlib with the Agg backend, no rclpy). :func:`write_report` takes the
results of a campaign, an optional bifurcation diagram and the linear models, and
writes the Markdown, the plots, and the tidy result tables next to it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from rig_studies.bifurcation import (
    BifurcationResult,
    LinearModel,
    damping_ratio_curves,
)
from rig_studies.campaign import CampaignResult, write_table
from rig_studies.random_track import RandomTrackResult
from rig_studies.report_plots import (
    PLOTS,
    plot_bifurcation,
    plot_critical_speeds,
    plot_csy_sweep,
    plot_damping_ratio,
    plot_rms_vs_current,
    plot_time_histories,
)
from rig_studies.report_sections import (
    bifurcation_section,
    configuration_section,
    critical_speeds_section,
    evidence_sections,
    fig25_and_histories_section,
    files_section,
    linear_stability_section,
    rig_test_section,
    seed000_checks_section,
    summary_section,
    throughput_section,
    track_section,
)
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
    md += summary_section(study)
    md += seed000_checks_section(study)
    md += configuration_section(study)
    md += rig_test_section(study)
    md += fig25_and_histories_section(study)
    md += linear_stability_section(study)
    md += bifurcation_section(study)
    md += critical_speeds_section(study)
    md += ["", "## Random irregular track (seed 000 §6.5 method)", ""]
    md += track_section(study)
    md += evidence_sections(study)

    md += throughput_section(study)
    md += files_section(study, tables)
    path = out / "report.md"
    path.write_text("\n".join(md) + "\n", encoding="utf-8")
    return path
