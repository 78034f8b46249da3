"""Node parameters as data: name, default, unit-bearing description, range, mutability.

The same table drives three things, so they cannot drift apart: the ROS node's
declarations (descriptors with ranges, on-set validation), direct mode's defaults,
and the check that ``config/rig.yaml`` states exactly these defaults.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import AfterValidator, BeforeValidator, ConfigDict, Field, TypeAdapter

from rig_common.config_errors import ConfigError, load_mapping, unknown_key
from rig_common.config_schema import number as _number
from rig_common.config_schema import validate_value


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: Any
    description: str
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = True  # False: may be changed while running
    check: Callable[[Any], None] | None = None  # raises ValueError with a reason
    int_as_text: bool = False  # a text parameter that may be written as a bare integer

    def validate(self, value: Any, source: str = "") -> Any:
        """Return ``value`` (ints widened to float for float parameters, and to text where
        ``int_as_text``) or raise ConfigError (a ValueError) naming ``source``, the
        parameter, the value and the rule (the schema of :meth:`schema`)."""
        return validate_value(self.schema(), value, self.name, source)

    def schema(self) -> TypeAdapter:
        """This parameter's type, range, choices and check as a pydantic validator."""
        return _parameter_schema(self)


@functools.cache
def _parameter_schema(spec: ParamSpec) -> TypeAdapter:
    kind = type(spec.default)
    constraints: list[Any] = []
    if kind is float:
        constraints.append(BeforeValidator(_number))
        constraints.append(Field(strict=False, allow_inf_nan=False))
    if spec.int_as_text:
        constraints.append(BeforeValidator(_int_as_text))
    if spec.minimum is not None:
        constraints.append(Field(ge=spec.minimum))
    if spec.maximum is not None:
        constraints.append(Field(le=spec.maximum))
    annotation: Any = Literal[spec.choices] if spec.choices else kind
    if spec.check is not None:
        constraints.append(AfterValidator(_checked(spec.check)))
    return TypeAdapter(
        Annotated[(annotation, *constraints)] if constraints else annotation,
        config=ConfigDict(strict=True),
    )


def _int_as_text(value: Any) -> Any:
    """cpu_affinity: ``1`` in YAML or ``-p cpu_affinity:=1`` is the text "1"."""
    return str(value) if isinstance(value, int) and not isinstance(value, bool) else value


def _checked(check: Callable[[Any], None]) -> Callable[[Any], Any]:
    def run(value: Any) -> Any:
        check(value)
        return value

    return run


def resolve(
    specs: Iterable[ParamSpec], values: Mapping[str, Any] | None = None, source: str = ""
) -> dict[str, Any]:
    """Defaults overridden by ``values``, every value validated; unknown names rejected
    (with a "did you mean" for a near miss). Errors are ConfigError naming ``source``."""
    table = {spec.name: spec for spec in specs}
    values = dict(values or {})
    check_known(values, table, source)
    return {
        name: spec.validate(values.get(name, spec.default), source if name in values else "")
        for name, spec in table.items()
    }


# Parameters every ROS node has besides its own (declared by rclpy, or read by it).
ROS_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service")


def check_known(values: Mapping[str, Any], known: Iterable[str], source: str = "") -> None:
    """ConfigError for the first name of ``values`` not in ``known`` (with its value and
    a "did you mean" for a near miss)."""
    known = set(known)
    for name in sorted(set(values) - known):
        raise unknown_key(name, known, source=source, value=values[name])


# The namespace of the loop topics (DESIGN.md §4: /rig/sensors, ...): every entry point
# (the executables run bare, the launch file, rig_bringup) puts the nodes here unless told
# otherwise (``--ros-args -r __ns:=/other``, ``namespace:=``, ``--namespace``).
DEFAULT_NAMESPACE = "/rig"


def node_section(parameter_file: str | Path, node_name: str) -> dict[str, Any]:
    """The ``ros__parameters`` of ``node_name`` in a ROS 2 parameter file (``/**/name`` or
    ``name`` keys), as used by the launch file, so direct mode reads the same file.

    A missing or malformed file, or a section that is not a mapping, is a ConfigError."""
    data = load_mapping(parameter_file, "parameter")
    for key in (f"/**/{node_name}", node_name, f"{DEFAULT_NAMESPACE}/{node_name}"):
        if key in data:
            section = data[key]
            if section is None:
                return {}
            if not isinstance(section, dict):
                raise ConfigError("must be a mapping", source=parameter_file, key=key)
            parameters = section.get("ros__parameters", {})
            if parameters is None:
                return {}
            if not isinstance(parameters, dict):
                raise ConfigError(
                    "must be a mapping", source=parameter_file, key=f"{key}.ros__parameters"
                )
            return dict(parameters)
    return {}


def parse_cpu_list(text: str) -> tuple[int, ...]:
    """CPU ids from taskset's list syntax ("0", "1,3", "0-2,5"); "" means no pinning.

    Raises ValueError naming the offending part, or a CPU this process may not run on."""
    import os
    import re

    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []

    def unavailable(cpu: int) -> ValueError:
        return ValueError(
            f"cpu_affinity={text!r}: CPU {cpu} is not available to this process "
            f"(available: {','.join(map(str, allowed))})"
        )

    cpus: set[int] = set()
    parts = [p.strip() for p in text.split(",")]
    if text.strip() and not all(parts):
        raise ValueError(f"cpu_affinity={text!r}: an empty entry between commas")
    for part in filter(None, parts):
        match = re.fullmatch(r"([0-9]+)(?:-([0-9]+))?", part)
        if match is None:
            raise ValueError(f"cpu_affinity={text!r}: {part!r} is not a CPU id or range")
        low, high = int(match[1]), int(match[2] or match[1])
        if high < low:
            raise ValueError(f"cpu_affinity={text!r}: {part!r} is not a valid range")
        if allowed and high > allowed[-1]:  # (before building a huge range)
            raise unavailable(high)
        cpus.update(range(low, high + 1))
    outside = sorted(cpus - set(allowed)) if allowed else []
    if outside:
        raise unavailable(outside[0])
    return tuple(sorted(cpus))


def _check_cpu_list(text: str) -> None:
    parse_cpu_list(text)


CPU_AFFINITY = ParamSpec(
    "cpu_affinity",
    "",
    'CPUs this node\'s process runs on, in taskset\'s list syntax ("0", "1,3", "0-2"), '
    'as ros2_control\'s cpu_affinity; "" (default): wherever the OS schedules it. Pinning '
    "rig_sim to a core of its own is what makes 1 kHz realtime work on a small machine "
    "(docs/performance.md)",
    check=_check_cpu_list,
    int_as_text=True,
)


# How a peer follows rig_sim's run (rig_common/run_identity.py, docs/hil.md "Run identity").
RUN_FOLLOWING = (
    ParamSpec(
        "run_switch_silence_s",
        1.0,
        "wall-clock silence [s] of the followed run after which a reading of another run is "
        "adopted as a new run (a restarted rig_sim) and this node's state is reset; until "
        "then readings of other runs are rejected (foreign_run)",
        minimum=0.05,
        maximum=60.0,
    ),
    ParamSpec(
        "max_step_ahead",
        1000,
        "a reading (or command) more than this many steps past the newest accepted reading "
        "is rejected (ahead), so one stray message cannot make every real reading stale",
        minimum=1,
        maximum=1_000_000_000,
    ),
)
