"""The three-node hardware loop over real DDS, as separate processes (issue 5)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from rcl_interfaces.msg import Parameter as ParameterMsg  # noqa: E402
from rcl_interfaces.msg import ParameterType, ParameterValue  # noqa: E402
from rcl_interfaces.srv import SetParameters  # noqa: E402

from rig_ros_common import hop_timing  # noqa: E402
from test.ros_peers.loop import (  # noqa: E402
    STARTUP_CEILING_S,
    LoopProcesses,
    Watcher,
    direct_positions,
)

SPEED_KMH = 300.0
DISTURBANCE_M = 0.003


def _thread_cpus(pid: int) -> set[frozenset[int]]:
    """The CPU sets of every thread of process ``pid`` (threads ending meanwhile skipped)."""
    cpus = set()
    for tid in os.listdir(f"/proc/{pid}/task"):
        with contextlib.suppress(ProcessLookupError):
            cpus.add(frozenset(os.sched_getaffinity(int(tid))))
    return cpus


@pytest.mark.parametrize("executor", ["lane", "rclpy"])
def test_lockstep_processes_reproduce_direct_mode_exactly(tmp_path, ros_env, watcher, executor):
    """Bit for bit, on the default subscription lane and on rclpy's own executor
    (RIG_EXECUTOR, rig_ros_common.ros_support.spin_nodes). The lane run also carries the
    bench's hop probe (RIG_HOP_TIMING): it must not change a bit, and it must time every
    hop on one clock."""
    n_steps = 300
    hops = tmp_path / "hops"
    hops.mkdir()
    ros_env = {**ros_env, "RIG_EXECUTOR": executor}
    if executor == "lane":
        ros_env[hop_timing.ENV] = str(hops)
    first_cpu, last_cpu = min(os.sched_getaffinity(0)), max(os.sched_getaffinity(0))
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        overrides={
            "rig_sim": {
                "speed_kmh": SPEED_KMH,
                "initial_wheelset_lateral_m": DISTURBANCE_M,
                "state_subscribers": 1,  # runs until stopped; the first n_steps are compared
                "cpu_affinity": first_cpu,  # unquoted in the YAML: an INTEGER parameter
            },
            "damper_ctrl": {"cpu_affinity": f"{last_cpu}"},
        },
    )
    try:
        loop.start_loop(watcher)  # the watcher sees every step from step 0
        watcher.spin_until(lambda: len(watcher.states) > n_steps, 30, "all steps", progress=True)
        expected = {("rig_sim", "/rig"), ("damper_ctrl", "/rig"), ("current_driver", "/rig")}
        watcher.spin_until(  # graph discovery can trail the data on a fast run
            lambda: expected <= set(watcher.node.get_node_names_and_namespaces()),
            30,
            f"nodes {expected} in the graph",
        )
        topics = dict(watcher.node.get_topic_names_and_types())
        assert topics["/rig/sensors"] == ["roller_rig_msgs/msg/RigSensors"]
        assert topics["/rig/state"] == ["roller_rig_msgs/msg/RigState"]
        assert topics["/rig/damper_current_cmd"] == ["roller_rig_msgs/msg/DamperCurrent"]
        assert topics["/rig/damper_force"] == ["roller_rig_msgs/msg/DamperForce"]
        assert topics["/clock"] == ["rosgraph_msgs/msg/Clock"]
        assert topics["/diagnostics"] == ["diagnostic_msgs/msg/DiagnosticArray"]
        # cpu_affinity pins every thread of the node's process (DDS's own included)
        assert _thread_cpus(loop.processes["rig_sim"].pid) == {frozenset({first_cpu})}
        assert _thread_cpus(loop.processes["damper_ctrl"].pid) == {frozenset({last_cpu})}
        unpinned = frozenset(os.sched_getaffinity(0))  # what it inherits from this process
        assert _thread_cpus(loop.processes["current_driver"].pid) == {unpinned}
    finally:
        codes = loop.stop()
    assert codes == {"rig_sim": 0, "damper_ctrl": 0, "current_driver": 0}, codes
    ros_positions = np.array([watcher.states[k].position for k in range(n_steps)])
    direct = direct_positions(loop.values, n_steps)
    assert np.abs(ros_positions[-1]).max() > 1e-4, "the disturbance should still be visible"
    np.testing.assert_array_equal(ros_positions, direct)  # tolerance: zero, bit for bit
    if executor == "lane":
        _check_hop_probes(hop_timing.read_probes(hops), n_steps)


def _check_hop_probes(probes: dict, n_steps: int) -> None:
    """Each node timed the loop input it answers, every step of it, on one clock: the
    sample's timestamps and the lane's agree to well under the loop's round trip."""
    inputs = {
        "rig_sim": "/rig/damper_force",
        "damper_ctrl": "/rig/sensors",
        "current_driver": "/rig/damper_current_cmd",
    }
    assert set(probes) == set(inputs), probes.keys()
    for node, topic in inputs.items():
        summary = probes[node][topic]
        assert summary["count"] >= n_steps, (node, summary)
        assert 0 < summary["delivery"]["p50_us"] < 100_000, (node, summary)
        assert summary["wait"]["min_us"] >= 0, (node, summary)
        assert summary["callback"]["min_us"] >= 0, (node, summary)


def _set(node, service: str, name: str, value) -> tuple[bool, str]:
    client = node.create_client(SetParameters, service)
    # (the node is known to be up: a generous bound, the service's discovery can trail it)
    assert client.wait_for_service(timeout_sec=60), f"{service} not available"
    if isinstance(value, float):
        pv = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value)
    else:
        pv = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=value)
    future = client.call_async(
        SetParameters.Request(parameters=[ParameterMsg(name=name, value=pv)])
    )
    rclpy.spin_until_future_complete(node, future, timeout_sec=60)
    assert future.done(), f"{service} did not answer within 60 s"
    result = future.result().results[0]
    node.destroy_client(client)
    return result.successful, result.reason


def test_speed_and_strategy_change_at_run_time_and_bad_values_are_refused(
    tmp_path, ros_env, watcher
):
    loop = LoopProcesses(tmp_path, ros_env, overrides={"rig_sim": {"speed_kmh": 200.0}})
    loop.start()
    try:
        loop.wait_ready(watcher)
        watcher.spin_until(lambda: len(watcher.states) > 20, 30, "the loop to run", progress=True)
        node = watcher.node
        assert _set(node, "/rig/rig_sim/set_parameters", "speed_kmh", 320.0)[0]
        ok, reason = _set(node, "/rig/rig_sim/set_parameters", "speed_kmh", 5000.0)
        assert not ok and "5000" in reason and "max" in reason.lower()
        ok, reason = _set(node, "/rig/rig_sim/set_parameters", "vehicle", "commuter_17dof")
        assert not ok and "start-up" in reason
        assert _set(node, "/rig/damper_ctrl/set_parameters", "strategy", "passive_on")[0]
        ok, reason = _set(node, "/rig/damper_ctrl/set_parameters", "strategy", "magic")
        assert not ok and "magic" in reason
        ok, reason = _set(node, "/rig/damper_ctrl/set_parameters", "alpha", 1.5)
        assert not ok and "1.5" in reason
        # The watcher trails the loop (it takes every topic in Python): commands computed
        # before the change may still be in its queue, so wait for the first new one, then
        # for 50 more, and check that all of them use the new law.
        watcher.commands.clear()

        def since_change() -> list:
            modes = [c.mode for c in watcher.commands]
            first = modes.index("passive_on/on_off") if "passive_on/on_off" in modes else None
            return [] if first is None else watcher.commands[first:]

        watcher.spin_until(
            lambda: len(since_change()) > 50, 30, "50 commands after the change", progress=True
        )
        # the newest state the watcher holds must be from those steps too (its own queue)
        last_step = since_change()[-1].answers_step_index
        watcher.spin_until(
            lambda: max(watcher.states) >= last_step, 30, "the states of those steps", progress=True
        )
        assert watcher.states[max(watcher.states)].speed == pytest.approx(320.0 / 3.6)
        assert all(c.mode == "passive_on/on_off" for c in since_change())
        assert all(np.allclose(c.current, 1.0) for c in since_change())
    finally:
        loop.stop()


def test_controller_death_drives_current_to_zero_and_driver_death_triggers_fail_safe(
    tmp_path, ros_env, watcher
):
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        mode="realtime",
        overrides={
            # 500 Hz: the test-side watcher takes every topic in Python and must keep up
            # (at 1 kHz it fell hundreds of steps behind and lost samples under load)
            "damper_ctrl": {
                "strategy": "constant",
                "constant_current_a": 1.2,
                "control_period_s": 0.002,
            },
            # watchdog 100 ms instead of 20: on a heavily loaded machine a live controller's
            # commands were once late by more than 20 ms, and the driver (rightly) tripped
            # before the controller died; the test is about the controller's death
            "current_driver": {"control_period_s": 0.002, "watchdog_timeout_s": 0.1},
            "rig_sim": {"diagnostics_period_s": 0.2, "control_period_s": 0.002},
        },
    )
    loop.start()
    try:
        loop.wait_ready(watcher)
        watcher.spin_until(
            lambda: watcher.forces and min(watcher.forces[-1].coil_current) > 1.19,
            30,
            "coil current near the commanded 1.2 A",
            progress=True,
        )
        # Controller dies. The driver holds the last command until its watchdog (100 ms)
        # trips, then the coil (tau 10 ms, slew 150 A/s) decays.
        loop.kill("damper_ctrl")
        # The controller's death is dated by its last command, not by the newest force the
        # watcher holds at the kill: the watcher trails the loop, by more under load. Its
        # commands stop; once the forces are 300 steps past the newest one, all are in.
        watcher.spin_until(
            lambda: (
                watcher.forces[-1].answers_step_index
                > max(c.answers_step_index for c in watcher.commands) + 300
            ),
            30,
            "driver steps after the controller died",
            progress=True,
        )
        killed_at = max(c.answers_step_index for c in watcher.commands)
        by_step = {f.answers_step_index: max(f.coil_current) for f in watcher.forces}
        peak = max(by_step.values())
        trip = max(k for k, current in by_step.items() if current > 0.99 * peak)  # last held
        # (the command reaches the driver some steps after the reading it answers)
        print(f"watchdog: last command at step {killed_at}, held until step {trip} (2 ms)")
        assert killed_at - 5 <= trip <= killed_at + 300, (killed_at, trip)
        watcher.spin_until(
            lambda: watcher.forces[-1].answers_step_index > trip + 150,
            30,
            "driver steps 10 tau after the trip",
            progress=True,
        )
        by_step = {f.answers_step_index: max(f.coil_current) for f in watcher.forces}
        # 5 tau = 25 steps would leave 0.7 %; in realtime the driver's steps can bunch up,
        # so allow 20 tau (100 steps of 2 ms) for the 1 % bound.
        after = [by_step[k] for k in by_step if k >= trip + 100]
        assert after and max(after) < 0.012, f"current 10 tau after the trip: {max(after)}"
        watcher.spin_until(
            lambda: watcher.status_value("current_driver", "watchdog_tripped") == "True",
            30,
            "watchdog state on /diagnostics",
        )
        # rig_sim tells the silent controller from the forces' watchdog_active (issue 15
        # item 7: it used to stay OK while only the driver warned)
        watcher.spin_until(
            lambda: watcher.status_value("rig_sim: loop", "driver_watchdog_active") == "True",
            30,
            "rig_sim reporting the silent controller",
        )
        status = watcher.latest_status("rig_sim: loop")
        assert status.level == b"\x02" and "damper_ctrl silent" in status.message, status

        # Driver dies: rig_sim keeps stepping with off-state forces and reports ERROR.
        # (/rig/state is only published once rig_sim sees the watcher matched: wait for it)
        watcher.spin_until(lambda: watcher.states, 30, "a /rig/state message")
        loop.kill("current_driver")
        # Waits on the report itself: the controller's death already left an ERROR status,
        # and a fixed count of steps can end before the next 1 Hz report under load.
        watcher.spin_until(
            lambda: watcher.status_value("rig_sim: loop", "fail_safe_active") == "True",
            30,
            "rig_sim's fail-safe on /diagnostics",
        )
        status = watcher.latest_status("rig_sim: loop")
        assert status.level == b"\x02" and "current_driver silent" in status.message, status
        step_at_report = max(watcher.states)
        watcher.spin_until(
            lambda: max(watcher.states) > step_at_report + 500,
            30,
            "rig_sim stepping on",
            progress=True,
        )
        status = watcher.latest_status("rig_sim: loop")
        assert Watcher.values(status)["fail_safe_active"] == "True"  # the driver stays dead
        force = np.array(watcher.states[max(watcher.states)].damper_force)
        assert np.all(np.isfinite(force))

        # The driver comes back: picked up without a restart of rig_sim. Its readiness is
        # its first force (the killed one's last ones arrived long ago; its node can linger
        # in the graph until its DDS lease runs out, so the graph cannot tell).
        forces_before = len(watcher.forces)
        loop.start("current_driver")
        watcher.spin_until(
            lambda: loop.running("current_driver") and len(watcher.forces) > forces_before,
            STARTUP_CEILING_S,
            "the restarted driver's first force",
        )
        watcher.spin_until(
            lambda: watcher.status_value("rig_sim: loop", "fail_safe_active") == "False",
            30,
            "recovery from the fail-safe",
        )
        assert loop.processes["rig_sim"].poll() is None
    finally:
        loop.stop()


def test_malformed_messages_are_rejected_counted_and_do_not_touch_the_trajectory(
    tmp_path, ros_env, watcher
):
    from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors

    n_steps = 400
    rounds = 5
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        overrides={
            "rig_sim": {
                "speed_kmh": SPEED_KMH,
                "initial_wheelset_lateral_m": DISTURBANCE_M,
                "state_subscribers": 1,
                "diagnostics_period_s": 0.2,
                # the injectors below publish forces too: name the driver the rig takes
                "paired_driver": "/rig/current_driver",
            }
        },
    )
    node = watcher.node
    bad_force = node.create_publisher(DamperForce, "/rig/damper_force", 10)
    bad_cmd = node.create_publisher(DamperCurrent, "/rig/damper_current_cmd", 10)
    bad_sensors = node.create_publisher(RigSensors, "/rig/sensors", 10)
    RIG, DRIVER, CTRL = "rig_sim: loop", "current_driver", "damper_ctrl"

    def run() -> int:
        return watcher.states[max(watcher.states)].run_id

    def sensors(step_index: int, run_id: int) -> RigSensors:
        return RigSensors(
            run_id=run_id,
            step_index=step_index,
            bogie_frame_lateral_accel=[0.0] * 4,
            carbody_lateral_accel=[0.0] * 3,
            damper_stroke=[0.0] * 4,
            damper_stroke_rate=[0.0] * 4,
        )

    def command(step_index: int, run_id: int, current: float = 1.5) -> DamperCurrent:
        return DamperCurrent(
            run_id=run_id, answers_step_index=step_index, mode="constant", current=[current] * 4
        )

    def force(step_index: int, run_id: int, values: list[float]) -> DamperForce:
        return DamperForce(run_id=run_id, answers_step_index=step_index, force=values)

    # What each injection is, and the counters it must raise by one. The loop's subscriptions
    # keep the last 10 messages (ros_support.LOOP_QOS) and so do these writers: a burst can lose
    # some, and a test counting it would see fewer rejections than it sent. So each wave puts
    # at most one message into each subscription's queue, and the next wave is only sent once
    # every counter of this one has counted it: nothing can be dropped, and every injected
    # message is shown rejected and counted, one by one. Each message names the loop's run
    # (read from /rig/state) unless it tests a foreign run.
    AHEAD = 10**6  # issue 15 item 1: one such reading made every real one stale
    waves = [
        [  # force: non-finite / command: non-finite / sensors: stale (controller and driver)
            (bad_force, lambda k, r: force(k, r, [float("nan")] * 4),
             [(RIG, "force_rejected_non_finite")]),
            (bad_cmd, lambda k, r: command(k, r, float("inf")),
             [(DRIVER, "commands_rejected_non_finite")]),
            (bad_sensors, lambda k, r: sensors(0, r),
             [(DRIVER, "sensors_rejected_stale"), (CTRL, "sensors_rejected_stale")]),
        ],
        [  # force: wrong length / command: stale / sensors: a million steps ahead
            (bad_force, lambda k, r: force(k, r, [1.0, 2.0]),
             [(RIG, "force_rejected_wrong_length")]),
            (bad_cmd, lambda k, r: command(0, r), [(DRIVER, "commands_rejected_stale")]),
            (bad_sensors, lambda k, r: sensors(k + AHEAD, r),
             [(DRIVER, "sensors_rejected_ahead"), (CTRL, "sensors_rejected_ahead")]),
        ],
        [  # force: stale / command: ahead / sensors: another run (a second rig)
            (bad_force, lambda k, r: force(0, r, [1e3] * 4), [(RIG, "force_rejected_stale")]),
            (bad_cmd, lambda k, r: command(k + AHEAD, r), [(DRIVER, "commands_rejected_ahead")]),
            (bad_sensors, lambda k, r: sensors(k, r + 1),
             [(DRIVER, "sensors_rejected_foreign_run"), (CTRL, "sensors_rejected_foreign_run")]),
        ],
        [  # force: 1e30 N (issue 15 item 2) / force and command: another run
            (bad_force, lambda k, r: force(k, r, [1e30] * 4),
             [(RIG, "force_rejected_out_of_range")]),
            (bad_cmd, lambda k, r: command(k, r + 1),
             [(DRIVER, "commands_rejected_foreign_run")]),
        ],
        [
            (bad_force, lambda k, r: force(k, r + 1, [12345.0] * 4),
             [(RIG, "force_rejected_foreign_run")]),
        ],
    ]  # fmt: skip
    counters = sorted({c for wave in waves for _pub, _msg, cs in wave for c in cs})

    def count(counter: tuple[str, str]) -> int | None:
        value = watcher.status_value(*counter)
        return None if value is None else int(value)

    try:
        loop.start_loop(watcher)  # the watcher sees every step from step 0
        watcher.spin_until(lambda: len(watcher.states) > 50, 30, "the loop to run", progress=True)
        # Injections sent before a subscription matched would just be lost. Each publisher
        # matches the watcher's own subscription too: 1 + the loop's subscribers.
        watcher.spin_until(
            lambda: (
                bad_force.get_subscription_count() >= 1 + 1  # rig_sim
                and bad_cmd.get_subscription_count() >= 1 + 1  # current_driver
                and bad_sensors.get_subscription_count() >= 1 + 2  # damper_ctrl, current_driver
            ),
            30,
            "the injectors to match the loop's subscriptions",
        )
        watcher.spin_until(
            lambda: all(count(c) is not None for c in counters), 30, "every node's diagnostics"
        )
        before = {c: count(c) for c in counters}
        sent = dict.fromkeys(counters, 0)
        for _ in range(rounds):
            for i, wave in enumerate(waves):
                k, r = max(watcher.states), run()
                for publisher, make, raised in wave:
                    publisher.publish(make(k, r))
                    for c in raised:
                        sent[c] += 1
                watcher.spin_until(
                    lambda: all(count(c) >= before[c] + sent[c] for c in counters),
                    30,
                    lambda i=i: (
                        f"wave {i} of injections counted on /diagnostics: sent {sent}, counted "
                        + str({c: count(c) - before[c] for c in counters})
                    ),
                )
        watcher.spin_until(lambda: len(watcher.states) > n_steps, 30, "all steps", progress=True)
    finally:
        loop.stop()
    assert all(n == rounds for n in sent.values()), sent
    after = {c: count(c) for c in counters}
    for c in counters:
        if c[1].endswith("_stale"):
            # stale: lock-step's own re-sent readings can add answers that arrive late
            assert after[c] >= before[c] + rounds, (c, before[c], after[c])
        else:  # nothing in the loop itself is non-finite or of the wrong length
            assert before[c] == 0 and after[c] == rounds, (c, before[c], after[c])
    recorded = next(k for k in range(len(watcher.states) + 1) if k not in watcher.states)
    assert recorded > n_steps
    ros_positions = np.array([watcher.states[k].position for k in range(recorded)])
    np.testing.assert_array_equal(ros_positions, direct_positions(loop.values, recorded))


def test_rigctl_echo_hz_and_record_against_a_running_loop(tmp_path, ros_env, watcher):
    from rosbags.highlevel import AnyReader

    loop = LoopProcesses(tmp_path, ros_env)
    loop.start()
    rigctl = [sys.executable, "-m", "rig_cli.main"]
    try:
        loop.wait_ready(watcher)
        watcher.spin_until(lambda: len(watcher.states) > 20, 30, "the loop to run", progress=True)
        # `topics` lists what it discovered in --wait seconds: long enough for a new
        # participant to discover a running loop on a loaded machine. echo and hz return as
        # soon as their publisher is found (--wait only bounds that), hz and record count
        # from the first message; the timeouts only catch a hang.
        topics = subprocess.run(
            [*rigctl, "topics", "--wait", "10"],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert "/rig/sensors [roller_rig_msgs/msg/RigSensors]" in topics.stdout
        echo = subprocess.run(
            [*rigctl, "echo", "/rig/damper_force", "-n", "2", "--wait", "60"],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert echo.returncode == 0 and echo.stdout.count("answers_step_index:") == 2
        assert "coil_current: [" in echo.stdout
        hz = subprocess.run(
            [*rigctl, "hz", "/rig/sensors", "--duration", "2", "--wait", "60"],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        rates = [
            float(line.split()[2])
            for line in hz.stdout.splitlines()
            if line.startswith("average rate:") and "n/a" not in line
        ]
        assert rates and rates[-1] > 10.0, hz.stdout
        bag = tmp_path / "loop.mcap"
        record = subprocess.run(
            [*rigctl, "record", str(bag), "/rig/sensors", "/rig/state", "--duration", "3"],
            env=ros_env,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert record.returncode == 0, record.stderr
    finally:
        loop.stop()
    printed = {
        line.split(":")[0]: int(line.split()[1])
        for line in record.stdout.splitlines()
        if line.startswith("/rig/") and "messages" in line
    }
    with AnyReader([bag]) as reader:
        counts: dict[str, int] = {}
        for connection, _stamp, raw in reader.messages():
            message = reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == "/rig/state":
                assert len(message.position) == len(message.dof_names)
    assert counts == printed and counts["/rig/sensors"] > 10


def test_lockstep_without_peers_ends_with_an_error_not_a_hang(tmp_path, ros_env, watcher):
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        # 10 s: the watcher must have matched rig_sim's /diagnostics (volatile) before rig_sim
        # gives up, or its final ERROR is lost; discovery took > 3 s on a heavily loaded machine
        overrides={"rig_sim": {"startup_timeout_s": 10.0, "diagnostics_period_s": 0.2}},
    )
    loop.start("rig_sim")  # no damper_ctrl, no current_driver: nobody will answer
    try:
        rig = loop.processes["rig_sim"]
        # its 10 s count from its node's start, after its imports: wait for that, not a fixed time
        watcher.spin_until(lambda: rig.poll() is not None, STARTUP_CEILING_S, "rig_sim to give up")
        code = rig.returncode
        # its last diagnostics were sent before it exited: wait for them to arrive, not a
        # fixed time (the watcher may still be taking earlier messages)
        watcher.spin_until(
            lambda: (
                (s := watcher.latest_status("rig_sim: loop")) is not None and s.level == b"\x02"
            ),
            30,
            "rig_sim's ERROR on /diagnostics",
        )
    finally:
        loop.stop()
    assert code == 1
    status = watcher.latest_status("rig_sim: loop")
    assert status is not None and status.level == b"\x02" and "10.0 s" in status.message
    assert "force publishers 0 of 1" in status.message, status.message  # says what it missed
