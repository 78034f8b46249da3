"""Pieces shared by the rigctl subcommand modules: vehicle arguments, --set parsing,
and the guard that turns bad input into a one-line error and exit code 2."""

from __future__ import annotations

import argparse
import sys


def add_vehicle_arguments(p: argparse.ArgumentParser, set_help: str) -> None:
    """``--vehicle NAME|FILE`` and repeatable ``--set KEY=VALUE`` (dotted vehicle keys)."""
    p.add_argument(
        "--vehicle",
        default="high_speed_train",
        help="vehicle name in config/vehicles or a YAML path",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help=set_help,
    )


def parse_overrides(items: list[str]) -> dict[str, float]:
    """``["key=value", …]`` → ``{key: float}``; a malformed item raises ValueError naming it."""
    out: dict[str, float] = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"--set expects KEY=VALUE, got {item!r}")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = float(value)
        except ValueError:
            raise ValueError(
                f"--set {key.strip()}: value must be a number, got {value!r}"
            ) from None
    return out


def guard(fn):
    """Run a handler; ValueError / FileNotFoundError / KeyError → message on stderr, exit 2."""

    def wrapper(args: argparse.Namespace) -> int:
        try:
            return fn(args)
        except (ValueError, FileNotFoundError, KeyError) as err:
            print(f"rigctl {getattr(args, 'command', '') or ''}: error: {err}", file=sys.stderr)
            return 2

    wrapper.__name__ = fn.__name__
    wrapper.__doc__ = fn.__doc__
    return wrapper
