"""Vehicle YAML loading, validation, overrides, source comments."""

from __future__ import annotations

import re

import pytest

from rig_common.resources import config_dir
from rig_sim.core.vehicle import load_vehicle, parameter_keys


def _write_variant(tmp_path, transform):
    src = (config_dir() / "vehicles" / "high_speed_train.yaml").read_text()
    out = tmp_path / "variant.yaml"
    out.write_text(transform(src))
    return out


def test_default_vehicle_loads():
    v = load_vehicle("high_speed_train")
    assert v.get("carbody.mass_kg") == 35940
    assert v.get("secondary.lateral_damping_ns_per_m") == 15e3


def test_missing_key_names_key_and_file(tmp_path):
    path = _write_variant(tmp_path, lambda s: re.sub(r"\n  lateral_creep_n:[^\n]*", "", s))
    with pytest.raises(ValueError, match=r"contact\.lateral_creep_n") as err:
        load_vehicle(str(path))
    assert "variant.yaml" in str(err.value)


def test_negative_value_names_key(tmp_path):
    path = _write_variant(tmp_path, lambda s: s.replace("mass_kg: 2200", "mass_kg: -2200"))
    with pytest.raises(ValueError, match=r"bogie\.mass_kg = -2200: must be > 0"):
        load_vehicle(str(path))


def test_non_numeric_value_names_key(tmp_path):
    path = _write_variant(tmp_path, lambda s: s.replace("conicity: 0.15", "conicity: steep"))
    with pytest.raises(ValueError, match=r"contact\.conicity.*number"):
        load_vehicle(str(path))


def test_overrides_by_dotted_key():
    v = load_vehicle("high_speed_train", {"secondary.lateral_damping_ns_per_m": 3e4})
    assert v.get("secondary.lateral_damping_ns_per_m") == 3e4
    with pytest.raises(ValueError, match="unknown parameter"):
        load_vehicle("high_speed_train", {"secondary.nonsense": 1.0})
    with pytest.raises(ValueError, match=r"lateral_stiffness_n_per_m = -1\.0: below the minimum 0"):
        load_vehicle("high_speed_train", {"primary.lateral_stiffness_n_per_m": -1.0})
    with pytest.raises(ValueError, match="number"):
        load_vehicle("high_speed_train", {"primary.lateral_stiffness_n_per_m": "abc"})


def test_parameter_keys_cover_sweep_parameters():
    keys = parameter_keys(load_vehicle("high_speed_train"))
    for k in (
        "secondary.lateral_damping_ns_per_m",
        "primary.longitudinal_stiffness_n_per_m",
        "primary.lateral_stiffness_n_per_m",
        "secondary.lateral_stiffness_n_per_m",
        "contact.conicity",
    ):
        assert k in keys


@pytest.mark.parametrize(
    "path", sorted((config_dir() / "vehicles").glob("*.yaml")), ids=lambda p: p.stem
)
def test_every_numeric_value_cites_a_source(path):
    for line in path.read_text().splitlines():
        m = re.match(r"^\s+[a-z_0-9]+:\s*([-+.0-9eE]+|\.inf)\s*(#.*)?$", line)
        if m:
            assert m.group(2) and len(m.group(2)) > 3, f"{path.name}: no source comment: {line!r}"
    load_vehicle(str(path))
