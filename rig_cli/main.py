"""``rigctl``: the command line of roller_rig (studies, damper tests, ROS inspection, demo).

Each subcommand family lives in its own module with a ``register(subparsers)``
function; this module only collects them.
"""

from __future__ import annotations

import argparse
import importlib
import sys

# Modules that contribute subcommands, in help order. A module that cannot be
# imported (e.g. the ROS tools without a sourced workspace) is reported, not fatal.
SUBCOMMAND_MODULES = (
    "rig_cli.demo",
    "rig_cli.stability",
    "rig_cli.damper",
    "rig_cli.ros",
    "rig_cli.bench",
    "rig_cli.studies",
    "rig_cli.vehicles",
)


def build_parser() -> tuple[argparse.ArgumentParser, dict[str, str]]:
    """The full parser, and the modules that could not be loaded with why."""
    parser = argparse.ArgumentParser(
        prog="rigctl",
        description="roller_rig: roller-rig emulator with semi-active MR dampers",
    )
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    unavailable: dict[str, str] = {}
    for module_name in SUBCOMMAND_MODULES:
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name == module_name:
                continue  # family not built yet
            unavailable[module_name] = str(error)
            continue
        module.register(subparsers)
    return parser, unavailable


def main(argv: list[str] | None = None) -> int:
    parser, unavailable = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        for module_name, why in unavailable.items():
            print(f"note: {module_name} unavailable: {why}", file=sys.stderr)
        return 2
    from rig_common.config_errors import CONFIG_ERRORS, report

    try:
        return int(args.func(args) or 0)
    except CONFIG_ERRORS as error:  # bad input: one line and exit 2, never a traceback
        return report(f"rigctl {args.command}: error", error)


if __name__ == "__main__":
    sys.exit(main())
