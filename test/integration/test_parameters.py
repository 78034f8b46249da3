"""Node parameters: config/rig.yaml states exactly the declared defaults, and bad values are
refused with a reason that names them (the same checks run in the nodes' on-set callback)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from damper_ctrl.core.controller_station import PARAMETERS as CONTROLLER
from damper_ctrl.core.driver_station import PARAMETERS as DRIVER
from rig_common.parameter_spec import node_section, parse_cpu_list, resolve
from rig_common.resources import config_dir
from rig_sim.core.rig_station import PARAMETERS as RIG

NODES = {"rig_sim": RIG, "damper_ctrl": CONTROLLER, "current_driver": DRIVER}


@pytest.mark.parametrize("node", sorted(NODES))
def test_config_file_states_the_declared_defaults(node):
    in_file = node_section(config_dir() / "rig.yaml", node)
    declared = {spec.name: spec.default for spec in NODES[node]}
    assert in_file == declared


@pytest.mark.parametrize(
    ("node", "name", "value", "words"),
    [
        ("rig_sim", "speed_kmh", 900.0, ["speed_kmh", "900", "maximum"]),
        ("rig_sim", "speed_kmh", float("nan"), ["speed_kmh", "finite"]),
        ("rig_sim", "mode", "sometimes", ["mode", "sometimes", "lockstep"]),
        ("rig_sim", "vehicle", "no_such_train", ["no_such_train", "high_speed_train"]),
        ("rig_sim", "excitation", "{type: wobble}", ["wobble"]),
        ("rig_sim", "physics_substeps", 0, ["physics_substeps", "minimum"]),
        ("damper_ctrl", "alpha", 1.5, ["alpha", "1.5"]),
        ("damper_ctrl", "strategy", "magic", ["strategy", "magic", "hybrid"]),
        ("current_driver", "time_constant_s", -1.0, ["time_constant_s", "-1.0"]),
        ("current_driver", "damper", "nope", ["nope", "railway_secondary_lateral"]),
        ("rig_sim", "cpu_affinity", "0-x", ["cpu_affinity", "'0-x'", "not a CPU id"]),
        ("damper_ctrl", "cpu_affinity", "3-1", ["cpu_affinity", "'3-1'", "not a valid range"]),
        ("current_driver", "cpu_affinity", "4096", ["cpu_affinity", "CPU 4096", "available"]),
        ("rig_sim", "cpu_affinity", "0-4294967295", ["CPU 4294967295", "available"]),
        ("rig_sim", "cpu_affinity", "0,", ["cpu_affinity", "'0,'", "empty entry"]),
        ("rig_sim", "cpu_affinity", "+1", ["cpu_affinity", "'+1'", "not a CPU id"]),
        ("rig_sim", "cpu_affinity", "0-", ["cpu_affinity", "'0-'", "not a CPU id"]),
    ],
)
def test_bad_values_are_refused_with_a_reason(node, name, value, words):
    with pytest.raises(ValueError) as error:
        resolve(NODES[node], {name: value})
    for word in words:
        assert word in str(error.value)


def test_unknown_parameter_is_refused():
    with pytest.raises(ValueError, match="spead_kmh"):
        resolve(RIG, {"spead_kmh": 300.0})


def test_integers_widen_to_float_but_not_the_reverse():
    assert resolve(RIG, {"speed_kmh": 300})["speed_kmh"] == 300.0
    with pytest.raises(ValueError, match="physics_substeps"):
        resolve(RIG, {"physics_substeps": 2.5})


def test_cpu_lists_read_as_taskset_does():
    cpus = sorted(os.sched_getaffinity(0))
    assert parse_cpu_list("") == parse_cpu_list("  ") == ()
    # written unquoted (cpu_affinity: 0 in YAML, -p cpu_affinity:=0), it arrives as an int
    assert resolve(RIG, {"cpu_affinity": cpus[0]})["cpu_affinity"] == str(cpus[0])
    assert parse_cpu_list(f" {cpus[0]} ") == (cpus[0],)
    assert parse_cpu_list(f"{cpus[0]}-{cpus[-1]},{cpus[0]}") == tuple(range(cpus[0], cpus[-1] + 1))


def test_pin_process_pins_threads_started_before_and_after_it():
    """(in a fresh process: pinning this one would slow the rest of the run)"""
    cpu = max(os.sched_getaffinity(0))
    code = (
        "import os, threading, time\n"
        "from rig_ros_common.ros_support import pin_process\n"
        "stop = threading.Event()\n"
        "before = threading.Thread(target=stop.wait); before.start()\n"
        f"print(pin_process('{cpu}'))\n"
        "after = threading.Thread(target=stop.wait); after.start()\n"
        "tids = os.listdir('/proc/self/task')\n"
        "print(sorted({tuple(os.sched_getaffinity(int(t))) for t in tids}))\n"
        "stop.set()\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split("\n")[:2] == [f"pinned to CPU {cpu}", f"[({cpu},)]"]


def test_nodes_sharing_one_process_must_agree_on_their_cpus():
    from rig_loop.composition import node_parameters
    from rig_ros.bringup import run_in_process

    cpus = sorted(os.sched_getaffinity(0))
    if len(cpus) < 2:
        pytest.skip("needs two CPUs to name two different sets")
    values = node_parameters(
        config_dir() / "rig.yaml",
        extra={
            "rig_sim": {"cpu_affinity": str(cpus[0])},
            "damper_ctrl": {"cpu_affinity": f"{cpus[0]},{cpus[1]}"},
        },
    )
    with pytest.raises(ValueError, match="cpu_affinity differs"):
        run_in_process(values, "/rig")


@pytest.mark.parametrize("node_name", sorted(NODES))
def test_a_parameter_dump_loads_back_but_a_changed_fixed_value_is_still_refused(node_name):
    """``ros2 param dump`` then ``ros2 param load`` sets every parameter to the value it
    has: the fixed-at-start ones must accept that (issue 16), and still refuse a change."""
    import rclpy
    from rclpy.parameter import Parameter

    from damper_ctrl.nodes.controller_node import DamperCtrlNode
    from damper_ctrl.nodes.driver_node import CurrentDriverNode
    from rig_sim.node import RigSimNode

    make = {
        "rig_sim": RigSimNode,
        "damper_ctrl": DamperCtrlNode,
        "current_driver": CurrentDriverNode,
    }
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = make[node_name](context=context)
        try:
            # (rclpy's own read-only start_type_description_service refuses any set, in
            # every rclpy node: not ours to change; use_sim_time is settable)
            ours = [spec.name for spec in NODES[node_name]] + ["use_sim_time"]
            dumped = [node.get_parameter(name) for name in ours]
            fixed = [spec for spec in NODES[node_name] if spec.read_only]
            assert fixed, "no fixed-at-start parameter to check"
            results = node.set_parameters(dumped)
            refused = {
                p.name: r.reason for p, r in zip(dumped, results, strict=True) if not r.successful
            }
            assert not refused
            spec = next(s for s in fixed if s.choices or isinstance(s.default, (int, float)))
            other = Parameter(spec.name, value=_another_valid_value(spec))
            (result,) = node.set_parameters([other])
            assert not result.successful and "fixed at start-up" in result.reason
            assert node.get_parameter(spec.name).value == spec.default
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)


def _another_valid_value(spec):
    if spec.choices:
        return next(c for c in spec.choices if c != spec.default)
    if isinstance(spec.default, bool):
        return not spec.default
    if isinstance(spec.default, (int, float)):
        return spec.default + (
            1 if spec.maximum is None or spec.default + 1 <= spec.maximum else -1
        )
    raise AssertionError(f"no other value for {spec.name}")
