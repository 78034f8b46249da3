"""The one configuration schema (rig_common.config_files on rig_common.config_schema):
every shipped file validates, and a bad file gets one line naming file, key, value, rule."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from damper_ctrl.core.mr_damper import load_damper
from damper_ctrl.core.yaw_damper import load_yaw_damper
from rig_common.config_errors import ConfigError
from rig_common.config_files import excitation_spec
from rig_common.resources import config_dir
from rig_sim.core.rig_station import PARAMETERS as RIG_PARAMETERS
from rig_sim.core.vehicle import load_vehicle, vehicle_from_dict
from rig_studies.scenario import load_scenario, scenario_from_dict

CONFIG = config_dir()


def _names(folder: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG / folder).glob("*.yaml"))


@pytest.mark.parametrize("name", _names("vehicles"))
def test_every_shipped_vehicle_validates(name):
    assert load_vehicle(name).params


@pytest.mark.parametrize("name", _names("dampers"))
def test_every_shipped_damper_validates(name):
    model = yaml.safe_load((CONFIG / "dampers" / f"{name}.yaml").read_text())["model"]
    loaded = load_yaw_damper(name) if model == "maxwell" else load_damper(name)
    assert loaded.name


@pytest.mark.parametrize("name", _names("scenarios"))
def test_every_shipped_scenario_validates(name):
    assert load_scenario(name).controllers


@pytest.mark.parametrize("name", _names("excitation"))
def test_every_shipped_excitation_validates(name):
    spec = yaml.safe_load((CONFIG / "excitation" / f"{name}.yaml").read_text())
    assert excitation_spec(spec).type == spec["type"]


def _vehicle(**changes) -> dict:
    data = yaml.safe_load((CONFIG / "vehicles" / "high_speed_train.yaml").read_text())
    data.update(changes)
    return data


def test_a_misspelt_vehicle_section_is_an_error_with_a_suggestion():
    """The hand-written loader ignored unknown top-level keys: a misspelt section fell
    back to nothing, or to the defaults, silently."""
    data = _vehicle(bogei={"mass_kg": 1.0})
    with pytest.raises(ConfigError) as error:
        vehicle_from_dict(data, "car.yaml")
    assert (
        str(error.value) == "car.yaml: bogei = {'mass_kg': 1.0}: unknown key; did you mean bogie?"
    )


def test_a_section_the_topology_needs_must_be_there():
    data = _vehicle()
    del data["carbody"]
    with pytest.raises(ConfigError, match=r"^car\.yaml: carbody: missing \(this topology needs"):
        vehicle_from_dict(data, "car.yaml")


def test_yaml_text_numbers_are_numbers_and_booleans_are_not():
    data = _vehicle()
    data["bogie"] = {**data["bogie"], "mass_kg": "2.2e3"}  # PyYAML reads 2.2e3 as text
    assert vehicle_from_dict(data, "car.yaml").get("bogie.mass_kg") == 2200.0
    data["bogie"]["mass_kg"] = True
    with pytest.raises(
        ConfigError, match="bogie.mass_kg = True: expected a number, not true/false"
    ):
        vehicle_from_dict(data, "car.yaml")


def test_an_error_deep_in_a_list_names_its_index():
    data = {"controllers": ["passive_on", {"strategy": "skyhok"}]}
    with pytest.raises(ConfigError) as error:
        scenario_from_dict(data, "s.yaml")
    assert str(error.value).startswith("s.yaml: controllers[1].strategy = 'skyhok': must be ")


def test_a_rule_across_keys_names_its_key():
    data = {"currents_a": [0.5], "duration_s": 2.0, "discard_s": 3.0}
    with pytest.raises(ConfigError) as error:
        scenario_from_dict(data, "s.yaml")
    assert str(error.value) == "s.yaml: discard_s = 3.0: must be < duration_s = 2.0"


def test_an_unknown_damper_parameter_gets_a_suggestion(tmp_path: Path):
    data = yaml.safe_load((CONFIG / "dampers" / "railway_secondary_lateral.yaml").read_text())
    data["parameters"]["alpha_nn"] = data["parameters"].pop("alpha_n")
    path = tmp_path / "d.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(
        ConfigError, match=r"parameters\.alpha_nn = .*did you mean parameters\.alpha_n\?"
    ):
        load_damper(str(path))


def test_node_parameters_share_the_rules():
    speed = next(spec for spec in RIG_PARAMETERS if spec.name == "speed_kmh")
    assert speed.validate(100) == 100.0 and isinstance(speed.validate(100), float)
    for value, rule in ((5000.0, "above the maximum"), (True, "not true/false"), ("x", "number")):
        with pytest.raises(ConfigError, match=rule):
            speed.validate(value, "-p")


def test_the_excitation_api_obeys_the_file_rules():
    from rig_sim.core.excitation import RandomTrackExcitation

    spec = {"type": "random", "spectrum": "german_low", "seed": 1, "grid_step_m": 0.9}
    with pytest.raises(ConfigError, match="grid_step_m = 0.9: must be <= min_wavelength_m/2"):
        excitation_spec(spec)
    with pytest.raises(ConfigError, match="grid_step_m = 0.9: must be <= min_wavelength_m/2"):
        RandomTrackExcitation("german_low", 1, grid_step_m=0.9)
