"""The configuration schema machinery: pydantic v2 models whose validation errors become
one :class:`~rig_common.config_errors.ConfigError` naming the file, the key, the value
and the rule.

Why pydantic: it is the well-kept declarative validator of the Python ecosystem (types,
ranges, unknown keys, nested sections and lists, with the failing location and input in
every error), so each file format is written once as data (rig_common.config_files)
instead of as nested ``if``s. Rules pydantic cannot state as a field constraint (a
polynomial that must not go negative over the current range, a yaw-damper curve that
must rise) are model validators raising :class:`KeyRule`, which names its own key.

Shared basics: no ROS, core, studies or CLI imports here.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, TypeVar

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, TypeAdapter, ValidationError

from rig_common.config_errors import ConfigError, unknown_key


class Schema(BaseModel):
    """A configuration section: unknown keys are errors, types are not coerced, and a
    validated section is immutable."""

    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


class KeyRule(ValueError):
    """A rule across fields, raised in a model validator: names the ``key`` (dotted,
    relative to the section) and ``value`` it is about."""

    def __init__(self, key: str, value: Any, rule: str) -> None:  # value UNSET: none shown
        self.key = key
        self.value = value
        super().__init__(rule)


def number(value: Any) -> Any:
    """YAML numbers (int or float), or text that reads as one (PyYAML reads ``1e5`` as
    text); never true/false."""
    if isinstance(value, bool):
        raise ValueError("expected a number, not true/false")
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            raise ValueError("expected a number") from None
    return value


# float fields: int or float (or numeric text); NaN never, infinity only where stated
Number = Annotated[float, BeforeValidator(number), Field(strict=False, allow_inf_nan=False)]
NumberOrInfinity = Annotated[float, BeforeValidator(number), Field(strict=False)]
Positive = Annotated[Number, Field(gt=0)]
NonNegative = Annotated[Number, Field(ge=0)]
PositiveInteger = Annotated[int, Field(ge=1)]
NonNegativeInteger = Annotated[int, Field(ge=0)]


def one_or_many(value: Any) -> Any:
    """A scalar where a list is expected is a list of one (``speeds_kmh: 200``)."""
    return value if isinstance(value, list | tuple) else [value]


NumberList = Annotated[list[Number], BeforeValidator(one_or_many), Field(min_length=1)]

M = TypeVar("M", bound=BaseModel)


def validate_config(model: type[M], data: Any, source: str | Path = "") -> M:
    """``data`` validated as ``model``; ConfigError (the first problem) naming ``source``."""
    if not isinstance(data, dict):
        raise ConfigError(f"top level must be a mapping, got {type(data).__name__}", source=source)
    try:
        return model.model_validate(data)
    except ValidationError as error:
        raise config_error(error, model, source) from None


def validate_value(adapter: TypeAdapter, value: Any, key: str, source: str | Path = "") -> Any:
    """One value validated by ``adapter``; ConfigError naming ``source``, ``key``, value."""
    try:
        return adapter.validate_python(value)
    except ValidationError as error:
        detail = error.errors()[0]
        raise ConfigError(_rule(detail), source=source, key=key, value=value) from None


def config_error(error: ValidationError, model: type[BaseModel], source: str | Path) -> ConfigError:
    """The first error of ``error`` as a ConfigError: dotted key (``controllers[1].strategy``),
    the offending value, the rule in words; an unknown key gets a "did you mean" and comes
    first (a misspelt key is also a missing one: the misspelling is the news)."""
    errors = error.errors()
    detail = next((e for e in errors if e["type"] == "extra_forbidden"), errors[0])
    loc = list(detail["loc"])
    value = detail["input"]
    cause = (detail.get("ctx") or {}).get("error")
    if isinstance(cause, KeyRule):
        loc += cause.key.split(".") if cause.key else []
        value = cause.value
    rule = _rule(detail)
    if "[key]" in loc:  # a mapping's key failed its rule (overrides: node names)
        loc.remove("[key]")
        rule = f"the key {rule}"
    key = dotted(loc)
    if detail["type"] == "extra_forbidden":
        prefix = f"{dotted(loc[:-1])}." if len(loc) > 1 else ""
        known = [prefix + name for name in fields_at(model, loc[:-1])]
        return unknown_key(key, known, source=source, what="key", value=value)
    if detail["type"] == "missing":
        return ConfigError("missing (required)", source=source, key=key)
    return ConfigError(rule, source=source, key=key, value=value)


# pydantic's error types in the project's words (the rest: its message, "Input should" → "must")
_RULES = {
    "greater_than": "must be > {gt}",
    "greater_than_equal": "below the minimum {ge}",
    "less_than": "must be < {lt}",
    "less_than_equal": "above the maximum {le}",
    "finite_number": "must be finite",
    "int_type": "expected an integer",
    "int_from_float": "expected an integer",
    "float_type": "expected a number",
    "string_type": "expected text",
    "bool_type": "expected true or false",
    "dict_type": "expected a mapping",
    "model_type": "expected a mapping",
    "model_attributes_type": "expected a mapping",
    "list_type": "expected a list",
    "too_short": "needs at least {min_length} item(s)",
}


def _rule(detail: dict) -> str:
    context = detail.get("ctx") or {}
    cause = context.get("error")
    if isinstance(cause, ValueError):
        return str(cause)
    if detail["type"] in _RULES:
        return _RULES[detail["type"]].format(**context)
    return detail["msg"].replace("Input should be", "must be")


def dotted(loc: list) -> str:
    """``["controllers", 1, "strategy"]`` → ``controllers[1].strategy``."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out


def fields_at(model: type[BaseModel], loc: list) -> list[str]:
    """The field names of the section at ``loc`` (list indices and union tags skipped)."""
    current: Any = model
    for part in loc:
        if not isinstance(part, str) or not _is_model(current):
            continue
        field = current.model_fields.get(part)
        if field is None:
            continue
        current = _section_type(field.annotation)
    return sorted(current.model_fields) if _is_model(current) else []


def _is_model(kind: Any) -> bool:
    return isinstance(kind, type) and issubclass(kind, BaseModel)


def _section_type(annotation: Any) -> Any:
    """The model inside ``X``, ``X | None``, ``list[X]`` or ``tuple[X, ...]``."""
    if _is_model(annotation):
        return annotation
    for argument in getattr(annotation, "__args__", ()):
        found = _section_type(argument)
        if found is not None:
            return found
    return None
