"""The loop's composition, written once: which nodes, which parameters, how the rig's
station gets its fail-safe damper law. Direct mode, the ensemble, rig_bringup and the
nodes build their stations here (the launch file starts the same three nodes with the
same parameter file)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from damper_ctrl.core.controller_station import PARAMETERS as CONTROLLER_PARAMETERS
from damper_ctrl.core.driver_station import PARAMETERS as DRIVER_PARAMETERS
from damper_ctrl.core.mr_damper import off_state_bank
from rig_common.config_files import NODE_NAMES
from rig_common.parameter_spec import ROS_NODE_PARAMETERS, node_section, resolve
from rig_common.resources import config_dir
from rig_sim.core.rig_station import PARAMETERS as RIG_PARAMETERS
from rig_sim.core.rig_station import RigStation, build_rig_station
from rig_sim.core.vehicle import Vehicle

NODES = NODE_NAMES
NODE_PARAMETERS = {
    "rig_sim": RIG_PARAMETERS,
    "damper_ctrl": CONTROLLER_PARAMETERS,
    "current_driver": DRIVER_PARAMETERS,
}
# The nodes that read /rig/sensors: rig_sim's lock-step start waits for this many readers.
SENSOR_READERS = ("damper_ctrl", "current_driver")
# What an interactive start (rig_bringup, the launch file) excites the rollers with, so the
# first look at /rig/sensors shows moving signals (config/excitation/startup_sinusoid.yaml),
# rig_sim's own default too; studies set theirs in the scenario files (default "none").
STARTUP_EXCITATION = "startup_sinusoid"
# Where each loop-wide choice goes (rig_bringup's options, the launch file's arguments).
CHOICE_TARGETS = {
    "mode": ("rig_sim", "current_driver"),
    "vehicle": ("rig_sim",),
    "excitation": ("rig_sim",),
}
# What every composition sets on a node, last: the peers run on rig_sim's /clock.
FIXED_PARAMETERS = {"damper_ctrl": {"use_sim_time": True}, "current_driver": {"use_sim_time": True}}
# Peers first, so that rig_sim, started last, finds them.
START_ORDER = ("current_driver", "damper_ctrl", "rig_sim")


def sensors_subscribers(started: tuple[str, ...], substitute_readers: int | None = None) -> int:
    """How many /rig/sensors readers rig_sim waits for in lock-step: the started readers
    plus the substitutes expected in the place of those left out (``substitute_readers``,
    default one per left-out reader, as the node it replaces)."""
    left_out = [node for node in SENSOR_READERS if node not in started]
    expected = len(left_out) if substitute_readers is None else substitute_readers
    return sum(node in started for node in SENSOR_READERS) + expected


def chosen_parameters(node: str, choices: Mapping[str, Any]) -> dict[str, Any]:
    """The loop-wide ``choices`` (mode, vehicle, excitation; None: the file's) that go to
    ``node`` (CHOICE_TARGETS)."""
    return {
        key: value
        for key, value in choices.items()
        if value is not None and node in CHOICE_TARGETS[key]
    }


def node_parameters(
    params_file: str | Path,
    mode: str | None = None,
    vehicle: str | None = None,
    extra: dict[str, dict[str, Any]] | None = None,
    excitation: str | None = None,
) -> dict[str, dict[str, Any]]:
    """Per-node parameters as every composition (rig_bringup, the launch file, the tests)
    sets them: the parameter file, the choices, ``extra``, then FIXED_PARAMETERS."""
    values = {node: node_section(params_file, node) for node in NODES}
    choices = {"mode": mode or None, "vehicle": vehicle or None, "excitation": excitation}
    for node in NODES:
        values[node].update(chosen_parameters(node, choices))
    for node, more in (extra or {}).items():
        values[node].update(more)
    for node, fixed in FIXED_PARAMETERS.items():
        values[node].update(fixed)
    return values


def check_parameters(values: dict[str, dict[str, Any]], source: str | Path = "") -> None:
    """Each node's parameters are its own and valid (ConfigError naming ``source``, the
    node, the key, the value and the rule; a misspelt key gets a "did you mean"), so bad
    input fails with one line before any node (or child process) starts."""
    for node in NODES:
        section = {
            name: value
            for name, value in values.get(node, {}).items()
            if name not in ROS_NODE_PARAMETERS and not name.startswith("qos_overrides.")
        }
        resolve(NODE_PARAMETERS[node], section, source=f"{source}: {node}" if source else node)


def build_rig(values: dict, vehicle: Vehicle | None = None) -> RigStation:
    """rig_sim's station with the off-state (0 A) MR dampers as its fail-safe force
    (``vehicle``: run this one instead of loading the ``vehicle`` parameter)."""
    return build_rig_station(values, make_off_state_dampers=off_state_bank, vehicle=vehicle)


def loop_parameters(
    parameter_file: str | Path | None = None,
    overrides: Mapping[str, Mapping[str, Any]] | None = None,
) -> dict[str, dict[str, Any]]:
    """Each node's parameters: the file's (default config/rig.yaml) with ``overrides`` on top,
    e.g. ``{"rig_sim": {"speed_kmh": 300.0}, "damper_ctrl": {"strategy": "passive_on"}}``."""
    path = Path(parameter_file) if parameter_file else config_dir() / "rig.yaml"
    out = {node: node_section(path, node) for node in NODES}
    for node, values in (overrides or {}).items():
        if node not in out:
            raise ValueError(f"unknown node {node!r} in overrides; nodes: {', '.join(NODES)}")
        out[node].update(values)
    out["rig_sim"]["mode"] = out["current_driver"]["mode"] = "lockstep"
    return out
