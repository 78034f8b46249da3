"""The plain executables, as ``ros2 run roller_rig <node>`` starts them (issue 16).

No arguments at all: the three nodes must find each other on the README's /rig/...
names and run the lock-step loop (test_ros_smoke.py checks that a namespace given on the
command line still overrides the default). The same running loop checks what
RigState.distance carries and that current_driver rejects (and counts) a command whose
mode is not a documented one.
"""

from __future__ import annotations

import os
import subprocess

import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")

from roller_rig_msgs.msg import DamperCurrent  # noqa: E402

from test.ros_peers.loop import LIB, NODES, Watcher, stop_processes  # noqa: E402

# What each node publishes on a loop topic (relative name: it follows the namespace).
PUBLISHES = {
    "rig_sim": ("sensors", "roller_rig_msgs/msg/RigSensors"),
    "damper_ctrl": ("damper_current_cmd", "roller_rig_msgs/msg/DamperCurrent"),
    "current_driver": ("damper_force", "roller_rig_msgs/msg/DamperForce"),
}
DEFAULT_SPEED_MPS = 200.0 / 3.6  # config/rig.yaml and the node's declared default
DEFAULT_PERIOD_S = 0.001


def _start(executable: str, env: dict[str, str], *ros_args: str) -> subprocess.Popen:
    args = ["--ros-args", *ros_args] if ros_args else []
    return subprocess.Popen([str(LIB / executable), *args], env=env)


@pytest.fixture(scope="module")
def plain_loop():
    """The three executables started with no arguments, and a watcher on /rig/...."""
    env = dict(os.environ)
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"  # conftest: private domain
    env["PYTHONUNBUFFERED"] = "1"
    rclpy.init()
    watcher = Watcher()
    processes = [_start(node, env) for node in NODES]
    try:
        yield watcher, processes
    finally:
        codes = stop_processes(processes)
        watcher.close()
        rclpy.try_shutdown()
    assert codes == [0, 0, 0], f"exit codes on SIGINT {dict(zip(NODES, codes, strict=True))}"


def test_plain_executables_use_the_rig_namespace_and_run_the_loop(plain_loop):
    watcher, processes = plain_loop
    node = watcher.node

    def publishers(topic: str) -> list[tuple[str, str]]:
        return [(i.node_name, i.node_namespace) for i in node.get_publishers_info_by_topic(topic)]

    def on_the_graph() -> bool:
        # (the watcher's own subscriptions put the /rig/... names on the graph: look for
        # the nodes and their publishers, not for the names)
        return {(n, "/rig") for n in NODES} <= set(node.get_node_names_and_namespaces()) and all(
            publishers(f"/rig/{topic}") == [(publisher, "/rig")]
            for publisher, (topic, _) in PUBLISHES.items()
        )

    watcher.spin_until(on_the_graph, 90, f"{NODES} in /rig, publishing")
    topics = dict(node.get_topic_names_and_types())
    for publisher, (topic, type_name) in PUBLISHES.items():
        assert topics.get(f"/rig/{topic}") == [type_name], f"/rig/{topic} of {publisher}"
        assert f"/{topic}" not in topics, f"{publisher} still publishes /{topic}"
    # The loop runs: rig_sim advances a step only on a force answering it, so sensors,
    # commands and forces all went round on the /rig names.
    watcher.spin_until(
        lambda: watcher.sensors and watcher.sensors[-1].step_index >= 50, 120, "step 50"
    )
    assert watcher.commands and watcher.forces
    assert all(process.poll() is None for process in processes)


def test_rig_state_distance_integrates_the_roller_speed(plain_loop):
    watcher, _ = plain_loop
    watcher.spin_until(lambda: len(watcher.states) >= 20, 120, "20 /rig/state messages")
    for k, state in list(watcher.states.items())[:200]:
        assert state.speed == pytest.approx(DEFAULT_SPEED_MPS)
        # The simulator adds speed x period once per step, in floating point.
        assert state.distance == pytest.approx(k * DEFAULT_SPEED_MPS * DEFAULT_PERIOD_S, 1e-12)
    assert max(watcher.states.values(), key=lambda s: s.step_index).distance > 0.0


def test_driver_rejects_and_counts_a_command_mode_outside_the_documented_set(plain_loop):
    watcher, processes = plain_loop
    node = watcher.node
    injector = node.create_publisher(DamperCurrent, "/rig/damper_current_cmd", 10)
    try:
        watcher.spin_until(lambda: injector.get_subscription_count() >= 1, 60, "the driver")
        watcher.spin_until(lambda: watcher.states, 120, "the loop to run")
        injected = 3
        for _ in range(injected):
            # The loop's run, finite currents, a step inside the driver's window: only the
            # mode is wrong. The driver checks it before the step index, so the watcher's
            # lag behind the loop (hundreds of steps under load: the command was once
            # counted stale instead) does not matter.
            newest = watcher.states[max(watcher.states)]
            injector.publish(
                DamperCurrent(
                    run_id=newest.run_id,
                    answers_step_index=newest.step_index + 100,
                    mode="peer/const",
                    current=[1.0] * 4,
                )
            )
        watcher.spin_until(
            lambda: (
                int(watcher.status_value("current_driver", "commands_rejected_mode") or 0)
                >= injected
            ),
            30,
            "the rejected modes on /diagnostics",
        )
        values = Watcher.values(watcher.latest_status("current_driver"))
        assert "'peer/const'" in values["commands_last_rejection"]
        # The loop went on: the controller's own commands (strategy/variant) are accepted.
        reached = max(watcher.states)
        watcher.spin_until(lambda: max(watcher.states) > reached + 100, 60, "100 more steps")
        assert watcher.commands[-1].mode == "hybrid/on_off"
        assert all(process.poll() is None for process in processes)
    finally:
        node.destroy_publisher(injector)
