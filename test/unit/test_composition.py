"""The loop composition (rig_loop.composition), written once for rig_bringup, the launch
file and the tests: which choice goes to which node, and what is fixed."""

from __future__ import annotations

from pathlib import Path

from rig_common.resources import config_dir
from rig_loop.composition import CHOICE_TARGETS, FIXED_PARAMETERS, NODES, node_parameters

LAUNCH_FILE = Path(__file__).parents[2] / "launch" / "rig.launch.py"


def test_each_choice_reaches_exactly_its_nodes():
    file_only = node_parameters(config_dir() / "rig.yaml")
    chosen = node_parameters(
        config_dir() / "rig.yaml", mode="realtime", vehicle="commuter_17dof", excitation="none"
    )
    values = {"mode": "realtime", "vehicle": "commuter_17dof", "excitation": "none"}
    for key, targets in CHOICE_TARGETS.items():
        for node in NODES:
            expected = values[key] if node in targets else file_only[node].get(key)
            assert chosen[node].get(key) == expected, (key, node)


def test_fixed_parameters_are_set_last():
    values = node_parameters(
        config_dir() / "rig.yaml", extra={"damper_ctrl": {"use_sim_time": False, "alpha": 0.5}}
    )
    assert values["damper_ctrl"]["alpha"] == 0.5
    for node, fixed in FIXED_PARAMETERS.items():
        assert fixed.items() <= values[node].items()


def test_the_launch_file_declares_no_node_or_parameter_of_its_own():
    """It builds every node from the composition (START_ORDER, chosen_parameters,
    FIXED_PARAMETERS); a parameter name or node name written into it would drift."""
    text = LAUNCH_FILE.read_text().split('"""', 2)[2]  # the code, after the module docstring
    assert text.count("Node(") == 1 and "executable=node" in text
    for name in ("use_sim_time", '"mode":', '"vehicle":', '"excitation":', 'executable="'):
        assert name not in text, name
