"""Smoke tests of the real stack: messages across OS processes, executables where ros2 run looks."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from ament_index_python.packages import get_package_prefix  # noqa: E402

from test.ros_peers.loop import STARTUP_CEILING_S, stop_processes  # noqa: E402
from test.ros_peers.msg_samples import MESSAGE_TYPES, sample  # noqa: E402

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture
def node():
    rclpy.init()
    test_node = rclpy.create_node("smoke_checker")
    yield test_node
    test_node.destroy_node()
    rclpy.try_shutdown()


def _spin_until(node, predicate, *processes: subprocess.Popen) -> bool:
    """Spin until ``predicate()``: a readiness signal of ``processes``, which may start slowly
    on a loaded machine (bounded by STARTUP_CEILING_S only); fails at once if one exits first."""
    deadline = time.monotonic() + STARTUP_CEILING_S
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if predicate():
            return True
        for process in processes:
            assert process.poll() is None, f"{process.args[0]} exited with {process.returncode}"
    return False


def _fields(msg) -> dict:
    """Every field of a message as plain Python values (arrays → lists)."""
    out = {}
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if hasattr(value, "get_fields_and_field_types"):
            value = _fields(value)
        elif not isinstance(value, (str, int, float)):
            value = list(value)
        out[name] = value
    return out


@pytest.mark.parametrize("type_name", sorted(MESSAGE_TYPES))
def test_message_round_trips_between_processes(type_name, node, ros_env):
    received = []
    node.create_subscription(MESSAGE_TYPES[type_name], f"/smoke/{type_name}", received.append, 10)
    publisher = subprocess.Popen(
        [sys.executable, "-m", "test.ros_peers.publish_sample", type_name], cwd=REPO, env=ros_env
    )
    try:
        assert _spin_until(node, lambda: received, publisher), (
            f"no {type_name} arrived from the publisher"
        )
    finally:
        publisher.send_signal(signal.SIGINT)
        assert publisher.wait(timeout=15) == 0
    assert _fields(received[0]) == _fields(sample(type_name))


@pytest.mark.parametrize(
    ("executable", "node_name"),
    [("rig_sim", "rig_sim"), ("damper_ctrl", "damper_ctrl"), ("current_driver", "current_driver")],
)
def test_executable_is_where_ros2_run_looks_and_stops_cleanly(executable, node_name, node, ros_env):
    path = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig" / executable
    assert path.is_file() and os.access(path, os.X_OK), f"{path} missing or not executable"
    unique_name = f"{node_name}_{os.getpid()}"  # a leftover process cannot pass for ours
    process = subprocess.Popen(
        [str(path), "--ros-args", "-r", f"__node:={unique_name}"], env=ros_env
    )
    try:
        seen = _spin_until(node, lambda: unique_name in node.get_node_names(), process)
        assert seen, f"node {unique_name} never joined the graph; nodes: {node.get_node_names()}"
        process.send_signal(signal.SIGINT)
        code = process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    assert code == 0, f"{executable} exited with {code} on SIGINT"


# What each node publishes on a loop topic (a relative name: it follows the namespace).
LOOP_TOPIC = {
    "rig_sim": "sensors",
    "damper_ctrl": "damper_current_cmd",
    "current_driver": "damper_force",
}


@pytest.mark.parametrize("executable", sorted(LOOP_TOPIC))
def test_executable_defaults_to_the_rig_namespace_and_a_namespace_overrides_it(
    executable, node, ros_env
):
    """Started as ``ros2 run`` does, the node is in /rig (README's /rig/... names); with
    ``-r __ns:=...`` it is there instead, its topic with it."""
    path = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig" / executable
    other, topic = f"/ns_{os.getpid()}", LOOP_TOPIC[executable]
    names = {"/rig": f"{executable}_default_{os.getpid()}", other: f"{executable}_{os.getpid()}"}
    processes = [
        subprocess.Popen([str(path), "--ros-args", "-r", f"__node:={names['/rig']}"], env=ros_env),
        subprocess.Popen(
            [str(path), "--ros-args", "-r", f"__ns:={other}", "-r", f"__node:={names[other]}"],
            env=ros_env,
        ),
    ]

    def publishers(namespace: str) -> list[tuple[str, str]]:
        infos = node.get_publishers_info_by_topic(f"{namespace}/{topic}")
        return [(info.node_name, info.node_namespace) for info in infos]

    try:

        def each_in_its_namespace() -> bool:  # (a node's name may reach the graph late)
            return publishers("/rig") == [(names["/rig"], "/rig")] and publishers(other) == [
                (names[other], other)
            ]

        found = _spin_until(node, each_in_its_namespace, *processes)
        assert found, f"/rig/{topic}: {publishers('/rig')}, {other}/{topic}: {publishers(other)}"
        assert f"/{topic}" not in dict(node.get_topic_names_and_types())
    finally:
        codes = stop_processes(processes)
    assert codes == [0, 0], f"{executable} exit codes on SIGINT: {codes}"


def test_the_nodes_executor_leaves_every_subscription_event_to_the_lane(node):
    """A subscription's QoS event handler in both wait sets gets the index of whichever added
    it last; the lane's is_ready then raised "wait set index too big" (once, in CI). The
    executor must refuse it from the start, before any lane has run, yet keep the
    publishers' handlers."""
    from roller_rig_msgs.msg import RigSensors

    from rig_ros_common import ros_support as ros

    subscription = node.create_subscription(RigSensors, "sensors", lambda _msg: None, 10)
    publisher = node.create_publisher(RigSensors, "sensors_out", 10)
    executor = ros.make_executor(node.context, skip_subscriptions=True)
    executor.add_node(node)
    try:
        assert subscription.event_handlers and publisher.event_handlers
        assert not executor.can_execute(subscription)
        assert not any(executor.can_execute(h) for h in subscription.event_handlers)
        assert all(executor.can_execute(h) for h in publisher.event_handlers)
    finally:
        executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)
