"""Scenario files: the declarative description of a campaign (docs/campaigns.md),
validated into a :class:`Scenario` with errors that name the file, the key and the rule."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rig_common.config_errors import ConfigError, load_yaml, unknown_key
from rig_common.resources import config_dir, resolve_config
from rig_loop.composition import NODES, loop_parameters

_SCENARIO_KEYS = {
    "name",
    "description",
    "vehicle",
    "parameter_file",
    "speeds_kmh",
    "currents_a",
    "controllers",
    "excitation",
    "duration_s",
    "discard_s",
    "tail_s",
    "seeds",
    "initial_wheelset_lateral_m",
    "nonlinear_contact",
    "overrides",
    "history_decimation",
    "bifurcation",
    "linear",
    "random_track",
}
_CONTROLLER_KEYS = {"label", "strategy", "current_a", "variant", "alpha"}
_STRATEGIES = ("passive_off", "passive_on", "constant", "skyhook", "groundhook", "hybrid")


@dataclass(frozen=True)
class Controller:
    """One damper-controller setting of a scenario (a damper_ctrl configuration)."""

    label: str
    strategy: str
    current_a: float | None = None  # constant mode only
    variant: str | None = None
    alpha: float | None = None

    def overrides(self) -> dict[str, Any]:
        out: dict[str, Any] = {"strategy": self.strategy}
        if self.current_a is not None:
            out["constant_current_a"] = float(self.current_a)
        if self.variant is not None:
            out["variant"] = self.variant
        if self.alpha is not None:
            out["alpha"] = float(self.alpha)
        return out


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario file (see docs/campaigns.md for every key)."""

    name: str
    vehicle: str
    speeds_kmh: tuple[float, ...]
    controllers: tuple[Controller, ...]
    excitation: str = "none"
    duration_s: float = 3.0
    discard_s: float = 1.0
    tail_s: float = 1.0
    seeds: tuple[int, ...] = (1,)
    initial_wheelset_lateral_m: float = 0.0
    nonlinear_contact: bool = True
    overrides: dict[str, dict[str, Any]] = field(default_factory=dict)
    parameter_file: str | None = None
    history_decimation: int = 5
    description: str = ""
    bifurcation: dict[str, Any] | None = None
    linear: dict[str, Any] | None = None
    random_track: dict[str, Any] | None = None
    source: str = "<dict>"

    def loop_parameters(self) -> dict[str, dict[str, Any]]:
        """Each node's parameters for this scenario (file, overrides, the vehicle), as every
        study of it (rig test, bifurcation, linear models) must see them."""
        overrides = {node: dict(v) for node, v in self.overrides.items()}
        overrides.setdefault("rig_sim", {})["vehicle"] = self.vehicle
        return loop_parameters(self.parameter_file, overrides)


def _fail(source: str, what: str) -> ValueError:
    return ValueError(f"{source}: {what}")


def _number(source: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError("must be a finite number", source=source, key=key, value=value)
    return float(value)


def _float_list(source: str, key: str, value: Any) -> tuple[float, ...]:
    values = value if isinstance(value, list | tuple) else [value]
    out = []
    for v in values:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise _fail(source, f"{key} must be numbers, got {v!r}")
        out.append(float(v))
    if not out:
        raise _fail(source, f"{key} is empty")
    return tuple(out)


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """Validate a scenario mapping; errors name the file and the key."""
    if not isinstance(data, Mapping):
        raise _fail(source, "top level must be a mapping")
    for key in sorted(set(data) - _SCENARIO_KEYS):
        raise unknown_key(key, _SCENARIO_KEYS, source=source, what="key", value=data[key])
    speeds = _float_list(source, "speeds_kmh", data.get("speeds_kmh", [200.0]))
    if any(s <= 0 for s in speeds):
        raise _fail(source, f"speeds_kmh must be > 0, got {list(speeds)}")
    controllers: list[Controller] = []
    for current in (
        _float_list(source, "currents_a", data["currents_a"]) if "currents_a" in data else ()
    ):
        if current < 0:
            raise _fail(source, f"currents_a must be >= 0, got {current}")
        controllers.append(Controller(f"{current:g} A", "constant", current))
    for i, entry in enumerate(data.get("controllers") or []):
        where = f"controllers[{i}]"
        if isinstance(entry, str):
            entry = {"strategy": entry}
        if not isinstance(entry, Mapping):
            raise _fail(source, f"{where} must be a mapping or a strategy name, got {entry!r}")
        bad = sorted(set(entry) - _CONTROLLER_KEYS)
        if bad:
            raise _fail(source, f"{where}: unknown key(s) {', '.join(bad)}")
        strategy = entry.get("strategy")
        if strategy not in _STRATEGIES:
            raise _fail(
                source,
                f"{where}.strategy must be one of {', '.join(_STRATEGIES)}, got {strategy!r}",
            )
        current = entry.get("current_a")
        if strategy == "constant" and current is None:
            raise _fail(source, f"{where}: strategy constant needs current_a")
        label = entry.get("label") or (
            f"{float(current):g} A" if strategy == "constant" else strategy
        )
        controllers.append(
            Controller(
                str(label),
                strategy,
                None if current is None else float(current),
                entry.get("variant"),
                entry.get("alpha"),
            )
        )
    if not controllers:
        raise _fail(source, "no controller: give currents_a and/or controllers")
    labels = [c.label for c in controllers]
    if len(set(labels)) != len(labels):
        raise _fail(source, f"controller labels must be distinct, got {labels}")
    seeds = data.get("seeds", [1])
    seeds = seeds if isinstance(seeds, list | tuple) else [seeds]
    if not seeds or any(isinstance(s, bool) or not isinstance(s, int) for s in seeds):
        raise _fail(source, f"seeds must be integers, got {data.get('seeds')!r}")
    duration = _number(source, "duration_s", data.get("duration_s", 3.0))
    discard = _number(source, "discard_s", data.get("discard_s", min(1.0, duration / 3)))
    tail = _number(source, "tail_s", data.get("tail_s", min(1.0, duration - discard)))
    if not (duration > 0 and 0 <= discard < duration and 0 < tail <= duration):
        raise _fail(
            source,
            f"need duration_s > discard_s >= 0 and 0 < tail_s <= duration_s, "
            f"got {duration}, {discard}, {tail}",
        )
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, Mapping) or any(
        node not in NODES or not isinstance(v, Mapping) for node, v in overrides.items()
    ):
        raise _fail(source, f"overrides must map node names ({', '.join(NODES)}) to mappings")
    excitation = data.get("excitation", "none")
    if isinstance(excitation, Mapping):
        excitation = yaml.safe_dump(dict(excitation), default_flow_style=True).strip()
    for key in ("bifurcation", "linear", "random_track"):
        if data.get(key) is not None and not isinstance(data[key], Mapping):
            raise _fail(source, f"{key} must be a mapping")
    vehicle = str(data.get("vehicle", "high_speed_train"))
    try:  # a missing vehicle fails here, not in the first run
        resolve_config("vehicles", vehicle)
    except FileNotFoundError as error:
        raise ConfigError(str(error), source=source, key="vehicle", value=vehicle) from None
    return Scenario(
        name=str(data.get("name") or Path(source).stem),
        vehicle=vehicle,
        speeds_kmh=speeds,
        controllers=tuple(controllers),
        excitation=str(excitation),
        duration_s=duration,
        discard_s=discard,
        tail_s=tail,
        seeds=tuple(int(s) for s in seeds),
        initial_wheelset_lateral_m=_number(
            source, "initial_wheelset_lateral_m", data.get("initial_wheelset_lateral_m", 0.0)
        ),
        nonlinear_contact=bool(data.get("nonlinear_contact", True)),
        overrides={k: dict(v) for k, v in overrides.items()},
        parameter_file=data.get("parameter_file"),
        history_decimation=int(data.get("history_decimation", 5)),
        description=str(data.get("description", "")),
        bifurcation=dict(data["bifurcation"]) if data.get("bifurcation") else None,
        linear=dict(data["linear"]) if data.get("linear") else None,
        random_track=dict(data["random_track"]) if data.get("random_track") else None,
        source=source,
    )


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario YAML file (a path, or a name in config/scenarios/)."""
    p = Path(path)
    if not p.exists() and not p.suffix:
        p = config_dir() / "scenarios" / f"{path}.yaml"
    if not p.exists():
        raise FileNotFoundError(f"scenario {path!r} not found (nor {p})")
    data = load_yaml(p, "scenario")
    return scenario_from_dict(data or {}, source=str(p))


def excitation_with_seed(excitation: str, seed: int) -> str:
    """The excitation parameter text with the random ``seed`` set (random types only).

    Named excitations (config/excitation/NAME.yaml) and inline mappings are read and, if
    their ``type`` is ``random``, re-emitted as an inline mapping with ``seed`` replaced;
    anything else is returned unchanged (the seed then only labels the run).
    """
    text = excitation.strip()
    if text in ("", "none"):
        return "none"
    if text.startswith("{"):
        spec = yaml.safe_load(text)
    else:
        path = Path(text)
        if not path.exists():
            path = config_dir() / "excitation" / f"{text}.yaml"
        if not path.exists():
            return excitation
        with open(path, encoding="utf-8") as fh:
            spec = yaml.safe_load(fh)
        if spec.get("type") != "random":
            return excitation
        # relative file references of the named spec stay resolvable
        for key in ("file", "path"):
            if key in spec and not Path(spec[key]).is_absolute():
                spec[key] = str(path.parent / spec[key])
    if not isinstance(spec, dict) or spec.get("type") != "random":
        return excitation
    spec["seed"] = int(seed)
    return yaml.safe_dump(spec, default_flow_style=True, sort_keys=True).strip().replace("\n", " ")
