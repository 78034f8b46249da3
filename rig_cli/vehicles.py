"""``rigctl vehicle-check``: the seed vehicles checked against their sources.

``rigctl vehicle-check lrv`` — why the Addis Ababa LRV (seed 003) has a linear critical
speed below its service speed: control runs that remove or bracket each candidate
mechanism (rig_studies/vehicle_checks.py, docs/vehicles.md §1).
``rigctl vehicle-check seed001`` — the commuter 17-DOF vehicle under seed 001's sinusoidal
input, RMS next to seed 001 Tables 3–7 with a stated tolerance and PASS / FAIL /
FAIL-EXPLAINED per row (rig_studies/seed001_check.py, docs/vehicles.md §2).
"""

from __future__ import annotations

import argparse
import json
from typing import Any

from rig_cli.common import guard


def register(subparsers: Any) -> None:
    p = subparsers.add_parser(
        "vehicle-check",
        help="check a seed vehicle against its source (lrv: seed 003; seed001: Tables 3-7)",
        description="lrv: linear critical speed of addis_ababa_lrv with control runs; "
        "seed001: commuter_17dof RMS under seed 001's 0.05 m / 1 rad/s sinusoid next to "
        "seed 001 Tables 3-7.",
    )
    p.add_argument("which", choices=("lrv", "seed001"))
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.add_argument(
        "--no-controls",
        action="store_true",
        help="seed001: skip the control runs (every failing row stays FAIL)",
    )
    p.add_argument(
        "--quick", action="store_true", help="seed001: Table 7 only (benchmark and proposed)"
    )
    p.add_argument("--markdown", action="store_true", help="seed001: the table as Markdown")
    p.set_defaults(func=_vehicle_check)


@guard
def _vehicle_check(args: argparse.Namespace) -> int:
    if args.which == "lrv":
        from rig_studies import vehicle_checks as vc

        runs = vc.lrv_control_runs()
        closed, ratios = vc.wheelset_on_frame_kmh(), vc.lrv_damping_ratios()
        hunting = {k: vc.lrv_hunting_amplitude_mm(ov) for k, ov in vc.HUNTING_RUNS.items()}
        if args.json:
            print(json.dumps({"runs": [r.as_dict() for r in runs],
                              "wheelset_on_frame_kmh": closed, "damping_ratios": ratios,
                              "hunting_60kmh_mm": hunting}, indent=2))  # fmt: skip
        else:
            print(vc.format_lrv(runs, closed, ratios, hunting))
        return 0
    from rig_studies import seed001_check as s1

    cmp = s1.compare(cases=s1.quick_cases() if args.quick else None)
    if not args.no_controls:
        s1.apply_controls(cmp)
    if args.json:
        print(json.dumps(s1.as_json(cmp), indent=2))
    elif args.markdown:
        print(s1.format_markdown(cmp))
    else:
        print(s1.format_table(cmp))
    return 0
