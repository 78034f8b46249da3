"""``rigctl demo`` (the seed 000 study end to end) and ``rigctl campaign SCENARIO.yaml``.

The demo runs config/scenarios/seed000_rig_test.yaml (``--quick``: quick.yaml): the
seed 000 §7 rig test through the three-node ROS loop in lock-step when the ROS
workspace is importable (direct mode otherwise, with a printed note); then, in direct
mode (same cores, bit-identical to the ROS loop), the brute-force bifurcation sweep on
the rollers, seed 000 §6.5's random-track jump method on tangent track, the linear
critical speeds (viscous and describing function), the evidence of
:mod:`rig_studies.seed000_evidence` and the qualitative checks; it writes
out/<timestamp>/report.md.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from damper_ctrl.core.mr_damper import equivalent_viscous_damping, load_damper
from rig_common.resources import config_dir
from rig_studies.bifurcation import BifurcationSettings, bifurcation_diagram, linear_models
from rig_studies.campaign import ros_available, run_campaign
from rig_studies.random_track import RandomTrackSettings, random_track_sweep
from rig_studies.report import StudyResult, timestamp_dir, write_report
from rig_studies.report_tables import critical_speed_lines
from rig_studies.scenario import load_scenario
from rig_studies.seed000_evidence import collect_evidence, linear_critical


def linear_frequency_hz(scenario, damper: str, amplitude_m: float) -> float:
    """The stroke frequency of the linear models: the scenario's ``linear.frequency_hz``,
    or with ``limiting`` the frequency of the limiting mode of the passive-off vehicle
    (viscous c_eq, iterated once from 2.5 Hz)."""
    value = (scenario.linear or {}).get("frequency_hz", "limiting")
    if value != "limiting":
        return float(value)
    f = 2.5
    for _ in range(2):
        c = equivalent_viscous_damping(load_damper(damper), 0.0, amplitude_m, f)
        f = linear_critical(scenario.vehicle, c)[2] or f
    return float(f)


def study_inputs(scenario):
    """What the bifurcation sweep, the linear models and the random-track sweep see of a
    scenario: its vehicle, parameter file and node overrides alike (issue 14 defect 1)."""
    params = scenario.loop_parameters()
    damper = params["current_driver"]["damper"]
    common = {"parameter_file": scenario.parameter_file, "overrides": scenario.overrides}
    bif = track = None
    if scenario.bifurcation is not None:
        bif = BifurcationSettings.from_mapping(scenario.bifurcation, scenario.vehicle, **common)
    if scenario.random_track is not None:
        track = RandomTrackSettings.from_mapping(scenario.random_track, scenario.vehicle, **common)
    amplitudes = tuple((scenario.linear or {}).get("amplitudes_m", (0.002, 0.005)))
    linear = {
        "vehicle": scenario.vehicle,
        "damper": damper,
        "amplitudes_m": amplitudes,
        "frequency_hz": linear_frequency_hz(scenario, damper, amplitudes[0]),
    }
    return bif, track, linear


def run_study(
    scenario,
    *,
    ros: bool,
    scheduler: str | None = None,
    workers: int | None = None,
    progress: bool = True,
    mcap: bool = False,
    out_root: str | Path = "out",
    path_note: str | None = None,
    notes: list[str] | None = None,
):
    """Campaign + bifurcation + random track + linear models + evidence + report."""
    start = time.perf_counter()
    out_dir = timestamp_dir(out_root)
    timings: dict[str, float] = {}
    run = {"scheduler": scheduler, "max_workers": workers, "progress": progress}
    t = time.perf_counter()
    campaign = run_campaign(scenario, ros=ros, mcap_dir=out_dir / "mcap" if mcap else None, **run)
    timings["rig test (campaign) wall time"] = time.perf_counter() - t
    bif_settings, track_settings, lin = study_inputs(scenario)
    bif = track = None
    if bif_settings is not None:
        t = time.perf_counter()
        bif = bifurcation_diagram(bif_settings, **run)
        timings["bifurcation sweep wall time"] = time.perf_counter() - t
    if track_settings is not None:
        t = time.perf_counter()
        track = random_track_sweep(track_settings, **run)
        timings["random-track sweep wall time"] = time.perf_counter() - t
    t = time.perf_counter()
    linear = linear_models(**lin)
    evidence = collect_evidence(scenario, lin, campaign.rows, track, out_dir, run)
    timings["linear models and evidence wall time"] = time.perf_counter() - t
    study = StudyResult(
        campaign,
        bif,
        linear,
        path_note=path_note or ("ROS 2 three-node loop, lock-step" if ros else "direct mode"),
        notes=list(notes or []),
        timings=timings,
        random_track=track,
        evidence=evidence,
    )
    study.wall_s = time.perf_counter() - start  # the report's own plotting comes on top
    report = write_report(study, out_dir)
    study.wall_s = time.perf_counter() - start
    return study, report


def print_summary(study: StudyResult, report: Path, stream=None) -> None:
    stream = sys.stdout if stream is None else stream
    rows = study.campaign.rows
    print("", file=stream)
    print(
        f"{'speed':>7} {'controller':<22} {'RMS bogie':>10} {'LC amp':>8} {'LC f':>6} "
        f"{'Y/Q':>5} {'Sperling':>8}",
        file=stream,
    )
    print(f"{'km/h':>7} {'':<22} {'m/s²':>10} {'mm':>8} {'Hz':>6} {'':>5} {'lat.':>8}", file=stream)
    for r in rows:
        print(
            f"{r['speed_kmh']:7.0f} {r['controller']:<22} {r['rms_bogie_accel_mps2']:10.3f} "
            f"{r['limit_cycle_amplitude_m'] * 1e3:8.2f} {r['limit_cycle_frequency_hz']:6.2f} "
            f"{r['nadal_max_y_over_q']:5.2f} {r['sperling_lateral']:8.2f}",
            file=stream,
        )
    print("", file=stream)
    print(
        "critical speeds, km/h (seed 000 §6.5 ADAMS on random track: 275 / 319 / 328)", file=stream
    )
    for line in critical_speed_lines(study):
        print(line, file=stream)
    ev = study.evidence
    if ev is not None:
        print("", file=stream)
        for c in ev.checks:
            print(f"{c.verdict:<15} {c.name}: {c.evidence}", file=stream)
        print("", file=stream)
        print_provenance(ev.provenance, stream)
    print("", file=stream)
    print(
        f"wall time {study.wall_s:.1f} s; rig test {study.campaign.throughput:.2f} simulated "
        f"s per wall s on {study.campaign.executor}",
        file=stream,
    )
    print(f"report: {report}", file=stream)


def print_provenance(rows, stream) -> None:
    """Every number of the study's vehicle and damper files with its tag, one line each."""
    tags: dict[str, int] = {}
    for p in rows:
        tags[p.tag] = tags.get(p.tag, 0) + 1
    print(
        "provenance of every vehicle and damper value: "
        + ", ".join(f"{n} {t}" for t, n in sorted(tags.items())),
        file=stream,
    )
    for p in rows:
        print(f"  {p.tag:<9} {p.file}: {p.key} = {p.value}  # {p.comment[:70]}", file=stream)


def _demo(args: argparse.Namespace) -> int:
    name = "quick" if args.quick else "seed000_rig_test"
    scenario = load_scenario(config_dir() / "scenarios" / f"{name}.yaml")
    notes = []
    ros = False
    if args.direct:
        note = "direct mode (--direct)"
    else:
        why = ros_available()
        if why is None:
            ros = True
            note = (
                "ROS 2 three-node loop (rig_sim → damper_ctrl → current_driver) in "
                "lock-step for the rig test; bifurcation sweep in direct mode (the same "
                "cores, bit-identical to the lock-step loop)"
            )
        else:
            note = "direct mode: the ROS workspace is not importable here"
            print(
                f"note: ROS 2 workspace not available ({why}); running the loop in direct "
                "mode (the same three node cores, no DDS between them). Build and source the "
                "workspace for the ROS path.",
                file=sys.stderr,
            )
            notes.append(f"ROS path unavailable: {why}")
    print(
        f"rigctl demo: scenario {scenario.source} ({'quick' if args.quick else 'full'}), {note}",
        file=sys.stderr,
    )
    study, report = run_study(
        scenario,
        ros=ros,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
        out_root=args.out,
        path_note=note,
        notes=notes,
    )
    print_summary(study, report)
    return 0


def _campaign(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario)
    if args.mcap and not args.ros:
        print("error: --mcap records the ROS topics and needs --ros", file=sys.stderr)
        return 2
    if args.ros:
        why = ros_available()
        if why is not None:
            print(
                f"error: --ros needs the built and sourced ROS 2 workspace ({why})", file=sys.stderr
            )
            return 2
    study, report = run_study(
        scenario,
        ros=args.ros,
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
        mcap=args.mcap,
        out_root=args.out,
    )
    print_summary(study, report)
    return 0


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help="run on a Dask distributed cluster (e.g. tcp://10.0.0.5:8786) instead "
        "of the local process pool",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="N",
        help="local process-pool size (default: usable CPUs; 1 = in this process)",
    )
    p.add_argument(
        "--out", default="out", metavar="DIR", help="reports go to DIR/<timestamp>/ (default: out)"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def register(subparsers) -> None:
    demo = subparsers.add_parser(
        "demo",
        help="the seed 000 study end to end: rig test, critical speeds, report",
        description="Run the seed 000 §7 roller-rig test (200/240/320/350 km/h; 0, 0.5, 1.0, "
        "1.5 A and semi-active) through the three-node loop in lock-step, the "
        "brute-force and linear critical speeds for passive-off, passive-on and "
        "semi-active, and write out/<timestamp>/report.md.",
    )
    demo.add_argument(
        "--quick",
        action="store_true",
        help="reduced configuration (config/scenarios/quick.yaml, for CI)",
    )
    demo.add_argument(
        "--direct", action="store_true", help="direct mode even when the ROS workspace is available"
    )
    _common(demo)
    demo.set_defaults(func=_demo)

    camp = subparsers.add_parser(
        "campaign",
        help="run a scenario file (speeds × controllers × seeds) and report",
        description="Expand SCENARIO.yaml into runs, run them in parallel, write the result "
        "table and the report (docs/campaigns.md).",
    )
    camp.add_argument(
        "scenario", metavar="SCENARIO.yaml", help="scenario file, or a name in config/scenarios/"
    )
    camp.add_argument(
        "--ros",
        action="store_true",
        help="run each through the real three-node ROS loop in lock-step",
    )
    camp.add_argument(
        "--mcap",
        action="store_true",
        help="with --ros: record every run's topics to DIR/<timestamp>/mcap/",
    )
    _common(camp)
    camp.set_defaults(func=_campaign)
