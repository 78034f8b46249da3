"""Scenario files: the declarative description of a campaign (docs/campaigns.md),
validated into a :class:`Scenario` with errors that name the file, the key and the rule."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rig_common.config_errors import ConfigError, load_yaml
from rig_common.config_files import ScenarioFile
from rig_common.config_schema import validate_config
from rig_common.resources import config_dir, resolve_config
from rig_loop.composition import loop_parameters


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


def scenario_from_dict(data: Mapping[str, Any], source: str = "<dict>") -> Scenario:
    """A :class:`Scenario` from a parsed mapping, validated by the schema
    (rig_common.config_files.ScenarioFile); ConfigError naming the file, key, value, rule."""
    section = validate_config(
        ScenarioFile, dict(data) if isinstance(data, Mapping) else data, source
    )
    try:  # a missing vehicle fails here, not in the first run
        resolve_config("vehicles", section.vehicle)
    except FileNotFoundError as error:
        raise ConfigError(str(error), source=source, key="vehicle", value=section.vehicle) from None
    controllers = tuple(
        Controller(label, entry.strategy, entry.current_a, entry.variant, entry.alpha)
        for label, entry in section.controller_settings()
    )
    duration = section.duration_s
    discard = section.discard_s if section.discard_s is not None else min(1.0, duration / 3)
    tail = section.tail_s if section.tail_s is not None else min(1.0, duration - discard)
    excitation = section.excitation
    if isinstance(excitation, dict):
        excitation = yaml.safe_dump(excitation, default_flow_style=True).strip()
    return Scenario(
        name=section.name or Path(source).stem,
        vehicle=section.vehicle,
        speeds_kmh=tuple(section.speeds_kmh),
        controllers=controllers,
        excitation=excitation,
        duration_s=duration,
        discard_s=discard,
        tail_s=tail,
        seeds=tuple(section.seeds),
        initial_wheelset_lateral_m=section.initial_wheelset_lateral_m,
        nonlinear_contact=section.nonlinear_contact,
        overrides={node: dict(values) for node, values in section.overrides.items()},
        parameter_file=section.parameter_file,
        history_decimation=section.history_decimation,
        description=section.description,
        bifurcation=section.bifurcation or None,
        linear=section.linear or None,
        random_track=section.random_track or None,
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
