"""Fault injection against the real three-node loop (issue 15): a restarted rig_sim, a
diverging simulation, a second force publisher, a flood of stale and foreign forces.

Real processes, real DDS on loopback (each test process has its own ROS_DOMAIN_ID). Each
test but the flood's reproduces a finding of issue 15 and fails on the code before the
fix (f5fd2bd); the flood test fails on a fail-safe entry while the driver answered in
time (item 6; docs/reliability.md has what earlier code did under the same flood). The
malformed, future-step and foreign-run messages of items 1-2 are in test_ros_loop.py's
test_malformed_messages..., the silent controller (item 7) in its controller-death test.
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")

from rig_ros_common.loop_peers import endpoint_gid  # noqa: E402
from test.ros_peers.loop import (  # noqa: E402
    STARTUP_CEILING_S,
    LoopProcesses,
    Watcher,
    direct_positions,
)

SPEED_KMH = 300.0
DISTURBANCE_M = 0.003
ERROR = b"\x02"


def _new_run(watcher: Watcher, old_run: int) -> int | None:
    return next((run for run in watcher.runs if run != old_run), None)


def _wait_for_rig_diagnostics(loop: LoopProcesses, watcher: Watcher) -> None:
    """Until the watcher has rig_sim's /diagnostics (volatile): a rig_sim that ends soon
    after its peers come (a refusal, a divergence) must not end before the watcher hears."""
    watcher.spin_until(
        lambda: loop.running("rig_sim") and watcher.latest_status("rig_sim: loop") is not None,
        STARTUP_CEILING_S,
        "rig_sim's first diagnostics",
    )


def _rig_error(watcher: Watcher, text: str) -> bool:
    status = watcher.latest_status("rig_sim: loop")
    return status is not None and status.level == ERROR and text in status.message


def test_a_restarted_rig_sim_is_answered_from_step_0_and_its_run_is_a_fresh_one(
    tmp_path, ros_env, watcher
):
    """Item 1/3, lockstep: the old peers rejected the new run's step 0 as stale and the new
    rig_sim ended with "no damper force answering step 0 (lockstep timeout)"."""
    n_steps = 300
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        overrides={
            "rig_sim": {
                "speed_kmh": SPEED_KMH,
                "initial_wheelset_lateral_m": DISTURBANCE_M,
                "state_subscribers": 1,
            }
        },
    )
    try:
        loop.start_loop(watcher)
        watcher.spin_until(lambda: len(watcher.states) > n_steps, 30, "run 1", progress=True)
        first_run = watcher.states[0].run_id
        loop.kill("rig_sim")  # SIGKILL: the peers get no goodbye
        restarted = time.monotonic()
        loop.start("rig_sim")
        watcher.spin_until(
            lambda: (
                loop.running("rig_sim")
                and (run := _new_run(watcher, first_run)) is not None
                and max(watcher.runs[run]) >= n_steps
            ),
            STARTUP_CEILING_S,
            "the restarted rig_sim's run to be answered",
        )
        second_run = _new_run(watcher, first_run)
        states = watcher.runs[second_run]
        answered_after_s = time.monotonic() - restarted
        watcher.spin_until(
            lambda: (
                watcher.status_value("damper_ctrl", "runs_followed") == "2"
                and watcher.status_value("current_driver", "runs_followed") == "2"
            ),
            30,
            "the peers to report the second run",
        )
    finally:
        loop.stop()
    print(f"restarted rig_sim: {n_steps} steps of run {second_run} {answered_after_s:.1f} s after")
    # The peers reset their cores: the new run is the fresh start direct mode computes, bit
    # for bit (controller filters, coil currents and Bouc-Wen states start from zero again).
    expected = direct_positions(loop.values, n_steps + 1)
    seen = sorted(k for k in states if k <= n_steps)
    assert len(seen) > n_steps // 2, "the watcher saw too little of the new run"
    got = np.array([states[k].position for k in seen])
    np.testing.assert_array_equal(got, expected[seen])


def test_a_restarted_rig_sim_in_realtime_is_answered_at_once_not_after_the_old_step_count(
    tmp_path, ros_env, watcher
):
    """Item 3, realtime: the old peers took the new run's readings as stale until it passed
    the old run's step count (passive-off for 14.8-50.2 s)."""
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        mode="realtime",
        overrides={
            "rig_sim": {"control_period_s": 0.002, "diagnostics_period_s": 0.2},
            "damper_ctrl": {"control_period_s": 0.002},
            "current_driver": {"control_period_s": 0.002, "watchdog_timeout_s": 0.1},
        },
    )
    loop.start()
    try:
        loop.wait_ready(watcher)
        watcher.spin_until(
            lambda: watcher.forces and watcher.forces[-1].answers_step_index > 3000,
            60,
            "6 s of the first run answered",
            progress=True,
        )
        old_run, old_steps = watcher.forces[-1].run_id, watcher.forces[-1].answers_step_index
        loop.kill("rig_sim")
        loop.start("rig_sim")
        watcher.spin_until(
            lambda: loop.running("rig_sim") and any(f.run_id != old_run for f in watcher.forces),
            STARTUP_CEILING_S,
            "a force answering the restarted rig_sim",
        )
        new_forces = [f for f in watcher.forces if f.run_id != old_run]
        first_answered = min(f.answers_step_index for f in new_forces)
        new_run = new_forces[0].run_id
        watcher.spin_until(
            lambda: (
                watcher.status_value("rig_sim: loop", "run_id") == str(new_run)
                and watcher.status_value("rig_sim: loop", "fail_safe_active") == "False"
            ),
            30,
            "the new run out of the fail-safe",
        )
    finally:
        loop.stop()
    print(
        f"realtime restart: the peers first answered step {first_answered} of the new run "
        f"(old run: {old_steps} steps)"
    )
    assert first_answered < old_steps


@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
def test_a_diverging_simulation_stops_stepping_with_an_error_and_no_traceback(
    tmp_path, ros_env, watcher, mode
):
    """Item 4: linear contact far above the critical speed (sun2013_15dof at 600 km/h:
    direct mode leaves max_displacement at step 384) ran on to 2e67 m/s^2 and exited 0, or
    died with a FloatingPointError traceback."""
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        mode=mode,
        overrides={
            "rig_sim": {
                "vehicle": "sun2013_15dof",
                "speed_kmh": 600.0,
                "nonlinear_contact": False,
                "initial_wheelset_lateral_m": DISTURBANCE_M,
                "diagnostics_period_s": 0.2,
                "max_steps": 20000,
            }
        },
    )
    log = tmp_path / "rig_sim.log"
    with open(log, "w") as stderr:
        loop.start("rig_sim", stderr=stderr)
        try:
            _wait_for_rig_diagnostics(loop, watcher)  # or its last ERROR could be missed
            loop.start("damper_ctrl", "current_driver")
            watcher.spin_until(
                lambda: _rig_error(watcher, "simulation diverged"),
                STARTUP_CEILING_S,
                "rig_sim's divergence ERROR",
            )
            status = Watcher.values(watcher.latest_status("rig_sim: loop"))
            if mode == "lockstep":
                code = loop.wait("rig_sim", 60)
            else:  # stays up and holds: the step index no longer moves
                steps = status["step_index"]
                watcher.spin_until(
                    lambda: (
                        watcher.status_value("rig_sim: loop", "step_index") == steps
                        and len(watcher.diagnostics) > 5
                    ),
                    30,
                    "more diagnostics",
                )
                assert loop.running("rig_sim")
                assert watcher.status_value("rig_sim: loop", "step_index") == steps
                code = None
        finally:
            codes = loop.stop()
    text = log.read_text()
    print(f"{mode}: {status['last_finite_step']=}, exit {code}, {codes}")
    assert "Traceback" not in text and "FloatingPointError" not in text, text
    assert int(status["last_finite_step"]) < 20000
    positions = dict(item.split("=") for item in status["last_finite_position"].split(","))
    assert max(abs(float(v)) for v in positions.values()) <= 0.5
    if mode == "lockstep":
        assert code == 1
    else:
        assert codes["rig_sim"] == 0  # SIGINT after the hold: a clean stop


def test_a_second_force_publisher_at_start_refuses_a_lockstep_run(tmp_path, ros_env, watcher):
    """Item 2: one foreign force for step k advanced the physics (12345 N applied) and a
    foreign publisher drove 387-389 steps in 3 s, unnamed on /diagnostics. Here the
    driver and a second force publisher are up before rig_sim: it must refuse to start."""
    from roller_rig_msgs.msg import DamperForce

    intruder = watcher.node.create_publisher(DamperForce, "/rig/damper_force", 10)
    # max_steps: a run started by mistake ends at once (exit 0) instead of never
    loop = LoopProcesses(
        tmp_path, ros_env, overrides={"rig_sim": {"diagnostics_period_s": 0.2, "max_steps": 200}}
    )
    log = tmp_path / "rig_sim.log"
    try:
        loop.start("damper_ctrl", "current_driver")
        watcher.spin_until(  # both force publishers exist before rig_sim starts
            lambda: (
                loop.running("current_driver")
                and len(watcher.node.get_publishers_info_by_topic("/rig/damper_force")) >= 2
            ),
            STARTUP_CEILING_S,
            "the driver's force publisher",
        )
        ours = next(
            info
            for info in watcher.node.get_publishers_info_by_topic("/rig/damper_force")
            if info.node_name == "loop_watcher"
        )
        with open(log, "w") as stderr:
            loop.start("rig_sim", stderr=stderr)
            code = loop.wait("rig_sim", STARTUP_CEILING_S)
    finally:
        loop.stop()
        watcher.node.destroy_publisher(intruder)
        print(log.read_text() if log.exists() else "(no rig_sim log)")  # also on a timeout
    text = log.read_text()
    assert code == 1
    assert "refusing to start" in text and "paired_driver names none" in text
    assert f"GID {endpoint_gid(ours)}" in text
    assert not watcher.states, "a refused run must not step"


def test_a_foreign_force_publisher_is_named_and_its_forces_are_not_applied(
    tmp_path, ros_env, watcher
):
    """Item 2, realtime: 1e30 N from a foreign publisher was applied silently (positions of
    2e24 m); 1e300 N crashed rig_sim. Now: ERROR naming the publisher, rejected and counted."""
    from roller_rig_msgs.msg import DamperForce

    loop = LoopProcesses(
        tmp_path,
        ros_env,
        mode="realtime",
        overrides={
            "rig_sim": {"control_period_s": 0.002, "diagnostics_period_s": 0.2},
            "damper_ctrl": {"control_period_s": 0.002},
            "current_driver": {"control_period_s": 0.002, "watchdog_timeout_s": 0.1},
        },
    )
    loop.start()
    intruder = None
    try:
        loop.wait_ready(watcher)
        watcher.spin_until(lambda: len(watcher.states) > 500, 60, "the loop", progress=True)
        intruder = watcher.node.create_publisher(DamperForce, "/rig/damper_force", 10)
        run = watcher.states[max(watcher.states)].run_id
        watcher.spin_until(
            lambda: _rig_error(watcher, "foreign publisher on /rig/damper_force"),
            30,
            "rig_sim to name the foreign publisher",
        )
        sent = 0
        for value in (1e30, 1e300):
            for _ in range(20):
                k = max(watcher.states)
                intruder.publish(DamperForce(run_id=run, answers_step_index=k, force=[value] * 4))
                sent += 1
                watcher.spin_until(lambda k=k: max(watcher.states) > k + 5, 30, "steps")
        watcher.spin_until(
            lambda: (
                int(watcher.status_value("rig_sim: loop", "force_rejected_out_of_range")) >= sent
            ),
            30,
            f"{sent} out-of-range forces counted",
        )
        positions = np.array([s.position for s in watcher.states.values()])
        assert loop.running("rig_sim")
        named = watcher.status_value("rig_sim: loop", "foreign_publishers")
        ours = next(
            info
            for info in watcher.node.get_publishers_info_by_topic("/rig/damper_force")
            if info.node_name == "loop_watcher"
        )
    finally:
        loop.stop()
    print(named)
    assert f"GID {endpoint_gid(ours)}" in named
    assert np.all(np.isfinite(positions)) and np.abs(positions).max() < 0.05


def test_a_flood_of_stale_and_foreign_forces_is_rejected_and_counted_while_the_loop_runs(
    tmp_path, ros_env, watcher
):
    """Item 6: ~10 kHz of stale DamperForce messages pushed a realtime rig_sim into
    passive-off 6-39 times in 2 s. The flood (half naming no run, half stale) comes from a
    thread of this process as fast as it publishes (a separate flooding process delivered
    almost nothing: its reliable writer's history ran over before DDS sent it); a dry run
    of the same loop that publishes nothing is the control. Asserted: the flood is
    rejected and counted, the paired driver's forces keep being taken, the state stays
    sound, and the fail-safe is never entered while the driver answered in time (its
    /diagnostics ``longest_answer_gap_ms`` below half of rig_sim's ``driver_timeout_s``
    in both windows); on a machine so loaded that the driver itself is later than that,
    the assertion cannot tell a flood from the load and is reported instead (see the gate
    below). With the default
    placement (SCHED_FIFO rig_sim confined to one CPU, issue 18) an idle machine took all
    of the control's real forces under a 6-11 kHz flood, with no fail-safe entry, in 5 of
    5 runs; see docs/reliability.md."""
    from roller_rig_msgs.msg import DamperForce

    from rig_ros_common.ros_support import LOOP_QOS

    flood_s = 3.0
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        mode="realtime",
        overrides={
            "rig_sim": {"diagnostics_period_s": 0.2, "paired_driver": "/rig/current_driver"}
        },
    )
    flooder = watcher.node.create_publisher(DamperForce, "/rig/damper_force", LOOP_QOS)
    loop.start()

    def flood(run: int, dry: bool) -> dict:
        before = Watcher.values(watcher.latest_status("rig_sim: loop"))
        first_report = len(watcher.diagnostics)
        sent = []

        def publish_flat_out() -> None:
            foreign = DamperForce(run_id=0, answers_step_index=0, force=[1e4] * 4)
            stale = DamperForce(run_id=run, answers_step_index=0, force=[1e4] * 4)
            publish = (lambda _message: None) if dry else flooder.publish
            count, end = 0, time.monotonic() + flood_s
            while time.monotonic() < end:
                publish(stale if count % 2 else foreign)
                count += 1
            sent.append(count)

        thread = threading.Thread(target=publish_flat_out)
        thread.start()
        watcher.spin_until(lambda: not thread.is_alive(), 60, "the flood to end")
        seen = len(watcher.diagnostics)
        watcher.spin_until(lambda: len(watcher.diagnostics) > seen + 3, 30, "diagnostics")
        after = Watcher.values(watcher.latest_status("rig_sim: loop"))
        driver_reports = len(_driver_gaps_ms(watcher.diagnostics[first_report:]))
        watcher.spin_until(  # the driver's report that covers the end of the window
            lambda: len(_driver_gaps_ms(watcher.diagnostics[first_report:])) > driver_reports,
            30,
            "the driver's next /diagnostics",
        )
        keys = ("fail_safe_entries", "force_rejected_total", "force_accepted", "deadline_misses")
        since_start = ("longest_driver_silence_ms", "longest_answer_lag_steps")  # maxima
        return {
            "sent": sent[0],
            **{k: int(after[k]) - int(before[k]) for k in keys},
            **{k: float(after[k]) for k in since_start},
            "driver_longest_answer_gap_ms": max(
                _driver_gaps_ms(watcher.diagnostics[first_report:])
            ),
        }

    try:
        loop.wait_ready(watcher)
        watcher.spin_until(
            lambda: int(watcher.status_value("rig_sim: loop", "force_accepted") or 0) > 2000,
            60,
            "the loop to run",
        )
        run = int(watcher.status_value("rig_sim: loop", "run_id"))
        control = flood(run, dry=True)
        flooded = flood(run, dry=False)
        positions = np.array([s.position for s in watcher.states.values()])
    finally:
        loop.stop()
    print(f"control (dry): {control}; flood: {flooded} ({flooded['sent'] / flood_s:.0f} Hz)")
    assert control["force_rejected_total"] == 0
    # (a reliable KEEP_LAST writer overwrites what a reader has not taken: not all arrive)
    assert 0 < flooded["force_rejected_total"] <= flooded["sent"], flooded
    assert flooded["force_accepted"] > 0, (control, flooded)  # the paired driver still counts
    assert np.all(np.isfinite(positions)) and np.abs(positions).max() < 0.05
    timeout_ms = 1e3 * loop.values["rig_sim"]["driver_timeout_s"]
    # Judged where the driver answered in time with room for the delivery: in both windows
    # its longest answer gap left at least half of the timeout (assumed margin: two loaded
    # fresh clones, three realtime rigs confined to one CPU, entered the fail-safe once
    # each with the driver at 41 and 49 ms). Then neither window may enter the fail-safe.
    # A machine so loaded that the driver itself is that late is reported, not judged.
    margin_ms = timeout_ms / 2
    driver_gaps = (control["driver_longest_answer_gap_ms"], flooded["driver_longest_answer_gap_ms"])
    if max(driver_gaps) >= margin_ms:
        print(
            f"the driver's longest answer gaps {driver_gaps} ms left < {margin_ms} ms: not judged"
        )
    else:
        assert (control["fail_safe_entries"], flooded["fail_safe_entries"]) == (0, 0), (
            control,
            flooded,
        )


def _driver_gaps_ms(arrays) -> list[float]:
    """The current_driver's ``longest_answer_gap_ms`` of each /diagnostics report."""
    return [
        float(Watcher.values(status)["longest_answer_gap_ms"])
        for array in arrays
        for status in array.status
        if status.name.startswith("current_driver")
    ]
