"""Configuration errors: one clear line and exit status 2, never a traceback.

Every entry point (the three node executables, ``rig_bringup``, ``rigctl``) turns bad
input — a start-up parameter out of range or of the wrong type, an unknown key, a
malformed or missing parameter/vehicle/damper/scenario file — into one line on stderr,

    <program>: <file>: <key> = <value>: <rule>

and exit status 2 (:func:`report`). The loaders raise :class:`ConfigError` (a
ValueError, so code that already catches ValueError keeps working); :func:`load_yaml`
is the one reader of configuration YAML, so a missing file or a YAML syntax error
reads the same everywhere. Shared basics: no ROS, studies or CLI imports here.
"""

from __future__ import annotations

import difflib
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import yaml

EXIT_CONFIG_ERROR = 2

_UNSET = object()
UNSET = _UNSET  # ConfigError(value=UNSET): no value to show (a missing key, a rule across keys)


class ConfigError(ValueError):
    """Bad configuration input: where (file or option), which key, which value, what rule.

    ``str()`` is ``<source>: <key> = <value>: <rule>`` with the parts that are known.
    """

    def __init__(
        self, rule: str, *, source: str | Path = "", key: str = "", value: Any = _UNSET
    ) -> None:
        self.rule = rule
        self.source = str(source)
        self.key = key
        self.value = value
        super().__init__(self._text())

    def _text(self) -> str:
        parts = [self.source] if self.source else []
        if self.key and self.value is not _UNSET:
            parts.append(f"{self.key} = {self.value!r}")
        elif self.key:
            parts.append(self.key)
        rule = self.rule
        # a rule from an older check may repeat "key=value: " or "value: " in front
        if self.value is not _UNSET:
            for prefix in (f"{self.key}={self.value!r}: ", f"{self.value!r}: "):
                if rule.startswith(prefix):
                    rule = rule[len(prefix) :]
        parts.append(rule)
        return ": ".join(parts)

    def with_source(self, source: str | Path) -> ConfigError:
        """The same error, said to come from ``source`` (kept if it already names one)."""
        if self.source or not source:
            return self
        return ConfigError(self.rule, source=source, key=self.key, value=self.value)

    def __str__(self) -> str:
        return self._text()


def did_you_mean(name: str, known: Iterable[str]) -> str:
    """``"; did you mean X?"`` for a near miss of ``name`` among ``known``, else ``""``
    (a known name that ``name`` begins, e.g. ``speed`` → ``speeds_kmh``, comes first)."""
    known = list(known)
    close = [k for k in known if k.startswith(name) and len(name) >= 3][:1]
    close = close or difflib.get_close_matches(name, known, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def unknown_key(
    name: str,
    known: Iterable[str],
    *,
    source: str | Path = "",
    what: str = "parameter",
    value: Any = _UNSET,
) -> ConfigError:
    """The error for a key nobody reads: a near miss gets a suggestion, else the known list."""
    known = sorted(known)
    hint = did_you_mean(name, known)
    rule = f"unknown {what}{hint}" if hint else f"unknown {what}; known: {', '.join(known)}"
    return ConfigError(rule, source=source, key=name, value=value)


def load_yaml(path: str | Path, what: str = "configuration") -> Any:
    """Parse the YAML file ``path``; a missing/unreadable file or a syntax error is a
    ConfigError naming the file (and the line and column of the syntax error)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{what} file not found", source=path) from None
    except IsADirectoryError:
        raise ConfigError(f"{what} file is a directory", source=path) from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"cannot read the {what} file: {error}", source=path) from None
    return parse_yaml(text, path, what)


def parse_yaml(text: str, source: str | Path, what: str = "configuration") -> Any:
    """``yaml.safe_load(text)``; a syntax error is a one-line ConfigError naming ``source``."""
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ConfigError(
            f"not valid YAML ({what}): {yaml_problem(error)}", source=source
        ) from None


def yaml_problem(error: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where it is (line, column)."""
    mark = getattr(error, "problem_mark", None)
    problem = getattr(error, "problem", None) or str(error).splitlines()[0]
    if mark is not None:
        return f"line {mark.line + 1} column {mark.column + 1}: {problem}"
    return str(problem)


def load_mapping(path: str | Path, what: str = "configuration") -> dict:
    """:func:`load_yaml`, and the top level must be a mapping (an empty file is ``{}``)."""
    data = load_yaml(path, what)
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ConfigError(
            f"the top level of a {what} file must be a mapping, not a {type(data).__name__}",
            source=path,
        )
    return data


# ---------------------------------------------------------------- ROS command-line arguments

COMMAND_LINE = "command line (-p)"
# ROS arguments that take a value (rcl's arguments.c), besides -p/--param and --params-file
_ROS_FLAGS_WITH_VALUE = {"-r", "--remap", "-e", "--enclave", "--log-level", "--log-file-name"}


def ros_arguments(argv: Iterable[str]) -> tuple[dict[str, str], list[str]]:
    """The ``-p NAME:=VALUE`` overrides (name → the argument as written) and the
    ``--params-file`` paths of the ``--ros-args`` sections of ``argv``, in order."""
    cli: dict[str, str] = {}
    files: list[str] = []
    inside = False
    items = list(argv)
    i = 0
    while i < len(items):
        item = items[i]
        if item == "--ros-args":
            inside = True
        elif item == "--":
            inside = False
        elif inside and item in ("-p", "--param", "--params-file") and i + 1 < len(items):
            i += 1
            if item == "--params-file":
                files.append(items[i])
            else:
                name = items[i].split(":=", 1)[0]
                cli[name.rsplit(":", 1)[-1]] = items[i]
        elif inside and item in _ROS_FLAGS_WITH_VALUE:
            i += 1
        i += 1
    return cli, files


def check_parameter_files(files: Iterable[str]) -> None:
    """Each ``--params-file`` must exist and be a YAML mapping (ConfigError naming it);
    rcl's own message for these is a multi-line RCLError."""
    for path in files:
        load_mapping(path, "parameter")


def _applies_to(section: str, node_name: str) -> str:
    """``"node"`` if a parameter-file section names ``node_name``, ``"all"`` for a
    wildcard-only section (``/**``, ``/*``), else ``""``."""
    last = section.rstrip("/").rsplit("/", 1)[-1]
    if last == node_name:
        return "node"
    return "all" if last in ("**", "*") else ""


def parameter_source(name: str, node_name: str, argv: Iterable[str]) -> tuple[str, str]:
    """Where the override of parameter ``name`` of ``node_name`` came from, as
    (source, scope): (``COMMAND_LINE``, "node") for ``-p``, (file, "node" or "all") for
    the last parameter file that sets it, ("", "") when unknown (e.g. set in code)."""
    cli, files = ros_arguments(argv)
    if name in cli:
        return COMMAND_LINE, "node"
    for path in reversed(files):
        try:
            data = load_mapping(path, "parameter")
        except ConfigError:
            continue
        for section, body in data.items():
            scope = _applies_to(str(section), node_name)
            parameters = body.get("ros__parameters") if isinstance(body, dict) else None
            if scope and isinstance(parameters, dict) and name in parameters:
                return path, scope
    return "", ""


def rcl_error_line(error: BaseException) -> str:
    """rcl's error text (``RCLError``) on one line, without its C source locations."""
    import re

    text = one_line(error)
    return re.sub(r",? at \S+\.c:\d+", "", text)


def one_line(error: BaseException) -> str:
    """An error's message on one line (a multi-line message is joined with ' | ')."""
    text = str(error).strip() or type(error).__name__
    if isinstance(error, KeyError) and error.args:
        text = str(error.args[0])
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    return " | ".join(lines)


# What an entry point reports as a configuration error (one line, exit 2) rather than a
# traceback. FileNotFoundError: a named file (vehicle, damper, scenario, excitation) that
# does not exist; yaml.YAMLError: a loader that parsed YAML without load_yaml.
CONFIG_ERRORS: tuple[type[BaseException], ...] = (
    ConfigError,
    ValueError,
    FileNotFoundError,
    yaml.YAMLError,
)


def report(program: str, error: BaseException, stream=None) -> int:
    """Print ``<program>: <error>`` as one line on stderr; return the exit status 2."""
    message = one_line(error)
    if isinstance(error, yaml.YAMLError):
        message = f"not valid YAML: {yaml_problem(error)}"
    print(f"{program}: {message}", file=stream or sys.stderr, flush=True)
    return EXIT_CONFIG_ERROR
