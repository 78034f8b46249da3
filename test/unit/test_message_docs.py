"""The examples in msgs/msg/*.msg comments are names the loop actually sends (issue 16:
dof_names said carbody_lateral while rig_sim sends carbody.lateral)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from damper_ctrl.core.driver_station import COMMAND_MODES
from rig_common.parameter_spec import resolve
from rig_loop.composition import build_rig
from rig_sim.core.rig_station import PARAMETERS

MSG_DIR = Path(__file__).resolve().parents[2] / "msgs" / "msg"


def _commented_fields(text: str) -> dict[str, tuple[str, str]]:
    """field name -> (type, the comment block right above it, '#' markers removed)."""
    fields, block = {}, []
    for line in text.splitlines():
        line = line.strip()
        if not line:
            block = []
        elif line.startswith("#"):
            block.append(line.lstrip("#").strip())
        else:
            field_type, name = line.split()[:2]
            fields[name] = (field_type, " ".join(block))
    return fields


def _examples(comment: str) -> list[str]:
    """The comma-separated names after 'e.g.', up to the end of that sentence."""
    after = comment.split("e.g.", 1)[1]
    sentence = re.split(r"\.(?:\s|$)|\(", after, maxsplit=1)[0]
    return [name.strip() for name in sentence.split(",")]


@pytest.fixture(scope="module")
def sent() -> dict[tuple[str, str], set[str]]:
    """(message, field) -> the names the default configuration publishes in it."""
    station = build_rig(resolve(PARAMETERS, {}))
    reading, sim = station.reading, station.simulator
    dampers = set(reading.damper_names)  # damper_ctrl and current_driver copy the sensors'
    return {
        ("RigSensors", "bogie_frame_accel_locations"): set(reading.bogie_frame_accel_locations),
        ("RigSensors", "carbody_accel_locations"): set(reading.carbody_accel_locations),
        ("RigSensors", "damper_names"): dampers,
        ("RigState", "dof_names"): set(sim.dof_names),
        ("RigState", "wheelset_names"): set(sim.wheelset_names),
        ("RigState", "damper_names"): set(sim.damper_names),
        ("DamperCurrent", "damper_names"): dampers,
        ("DamperForce", "damper_names"): dampers,
        ("DamperCurrent", "mode"): set(COMMAND_MODES),
    }


def test_every_example_name_in_the_message_comments_is_sent(sent):
    checked = []
    for path in sorted(MSG_DIR.glob("*.msg")):
        for field, (field_type, comment) in _commented_fields(path.read_text()).items():
            if "e.g." not in comment or field_type not in ("string", "string[]"):
                continue
            key = (path.stem, field)
            assert key in sent, f"{path.name}: {field} has examples but no known names"
            examples = _examples(comment)
            unknown = [name for name in examples if name not in sent[key]]
            assert not unknown, f"{path.name} {field}: {unknown} are not sent; sent: {sent[key]}"
            checked.append(key)
    assert ("RigState", "dof_names") in checked and len(checked) >= 4, checked
