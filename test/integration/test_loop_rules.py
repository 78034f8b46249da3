"""The loop's rules as plain logic, without spinning (issue 15): which run a peer follows,
which force rig_sim takes, when it stops on a diverging state, when a recorder holds a step."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rig_common.input_check import RejectedInput
from rig_common.resources import config_dir
from rig_common.run_identity import RunFollower, Verdict
from rig_loop.composition import build_rig, node_parameters
from rig_loop.direct import DirectLoop, SimulationDiverged
from rig_ros_common.loop_peers import PublisherCensus, RecorderGate

RUN, OTHER = 11, 22


def _reason(call) -> str:
    with pytest.raises(RejectedInput) as error:
        call()
    return error.value.reason


def test_a_peer_follows_one_run_and_rejects_others_while_it_is_alive():
    follower = RunFollower(max_step_ahead=1000, switch_silence_s=1.0)
    assert follower.classify(RUN, 0, now_s=0.0) is Verdict.NEW_RUN
    follower.commit(RUN, 0, 0.0)
    assert follower.classify(RUN, 1, 0.5) is Verdict.SAME_RUN
    follower.commit(RUN, 1, 0.5)
    assert _reason(lambda: follower.classify(OTHER, 0, 0.6)) == "foreign_run"  # a second rig
    assert _reason(lambda: follower.classify(0, 2, 0.6)) == "foreign_run"  # names no run
    # one stray reading a million steps ahead is rejected, the next real one accepted
    assert _reason(lambda: follower.classify(RUN, 1_000_002, 0.6)) == "ahead"
    assert follower.classify(RUN, 2, 0.7) is Verdict.SAME_RUN


def test_a_new_run_is_adopted_only_after_the_followed_one_went_silent():
    follower = RunFollower(max_step_ahead=10, switch_silence_s=1.0)
    follower.commit(RUN, 500, 0.0)
    assert _reason(lambda: follower.classify(OTHER, 0, 0.9)) == "foreign_run"
    assert follower.classify(OTHER, 0, 1.1) is Verdict.NEW_RUN  # rig_sim restarted
    follower.commit(OTHER, 0, 1.1)
    assert (follower.run_id, follower.newest_step, follower.runs_followed) == (OTHER, 0, 2)
    # the same run back after a silence (a starved peer): the window re-bases, no reset
    assert follower.classify(OTHER, 5000, 3.0) is Verdict.SAME_RUN
    follower.commit(OTHER, 5000, 3.0)
    assert follower.newest_step == 5000 and follower.resyncs == 1


def test_an_answer_never_adopts_a_run_but_may_wait_for_its_reading():
    follower = RunFollower(max_step_ahead=10, switch_silence_s=1.0)
    assert follower.may_adopt(RUN, 0.0)  # a command that overtook step 0's reading
    assert _reason(lambda: follower.check_answer(RUN, 0)) == "foreign_run"
    follower.commit(RUN, 0, 0.0)
    follower.check_answer(RUN, 0)
    assert _reason(lambda: follower.check_answer(RUN, 11)) == "ahead"
    assert not follower.may_adopt(OTHER, 0.5)


def _info(name: str, namespace: str = "/rig", gid: int = 1):
    return SimpleNamespace(node_name=name, node_namespace=namespace, endpoint_gid=[gid] * 16)


def test_the_sole_force_publisher_at_start_is_paired_and_any_other_is_named():
    census = PublisherCensus("", "/rig/rig_sim", "/rig/damper_force")
    census.update([_info("current_driver")], pair=False)
    assert census.paired_gid == "" and not census.intruders()  # not started: none paired
    census.update([_info("current_driver")])
    assert census.paired_description() == "/rig/current_driver (GID " + ".".join(["01"] * 16) + ")"
    census.update([_info("current_driver"), _info("intruder", "/", 0xAB)])
    assert "/intruder (GID " + ".".join(["ab"] * 16) + ")" in census.intruders()
    census.update([_info("current_driver")], [_info("rig_sim"), _info("rig_sim", "/other")])
    assert "another rig publishes the sensors: /other/rig_sim" in census.intruders()


def test_two_force_publishers_at_a_lockstep_start_refuse_unless_one_is_named():
    two = [_info("current_driver"), _info("tool", "/", 2)]
    census = PublisherCensus("", "/rig/rig_sim", "/rig/damper_force")
    census.update(two)
    assert "refusing to start" in census.refusal() and "/tool" in census.refusal()
    named = PublisherCensus("/rig/current_driver", "/rig/rig_sim", "/rig/damper_force")
    assert not named.paired_present([_info("tool", "/", 2)])  # waits for the named driver
    named.update(two)
    assert named.refusal() == "" and "/tool" in named.intruders()
    assert named.intruders().endswith(": /tool (GID " + ".".join(["02"] * 16) + ")")


def test_a_recorder_holds_a_step_until_it_has_the_one_its_lag_allows():
    gate = RecorderGate(expected=1, max_lag_steps=5)
    assert gate.allows(5) and not gate.allows(6)  # nothing acknowledged yet
    gate.acknowledge("/rig/rec", 3)
    assert gate.allows(8) and not gate.allows(9)
    two = RecorderGate(expected=2, max_lag_steps=5)
    two.acknowledge("/a", 100)
    assert not two.allows(50)  # the second recorder has not spoken
    two.acknowledge("/b", 40)
    assert two.allows(45) and not two.allows(46)  # the slowest decides
    assert RecorderGate(expected=0, max_lag_steps=5).allows(10**9)


def _rig(mode: str = "lockstep", **overrides):
    values = node_parameters(config_dir() / "rig.yaml", mode=mode, extra={"rig_sim": overrides})
    return build_rig({k: v for k, v in values["rig_sim"].items() if k != "use_sim_time"})


def test_the_rig_takes_only_forces_of_its_run_within_the_force_limit():
    rig = _rig(run_id=RUN, max_damper_force_n=1000.0)
    assert not rig.on_force(0, np.full(4, 10.0), run_id=OTHER)
    assert not rig.on_force(0, np.full(4, 1e30), run_id=RUN)
    assert not rig.on_force(0, np.full(4, 1e300), run_id=RUN)  # crashed rig_sim before
    assert rig.step_index == 0
    assert rig.counters.rejected["foreign_run"] == 1
    assert rig.counters.rejected["out_of_range"] == 2
    assert rig.on_force(0, np.full(4, 999.0), run_id=RUN) and rig.step_index == 1


@pytest.mark.parametrize("frame_id", ["", "x", "rig_frame"])
@pytest.mark.parametrize("names", [[], ["front_left"], ["a", "bc", "def", "ghij"]])
@pytest.mark.parametrize("coil", [[], [0.25, 1.5, 0.0, 2.0]])
def test_a_force_is_read_from_its_bytes_as_rclpy_serialises_it(frame_id, names, coil):
    """rig_sim checks forces from the CDR bytes (issue 15, item 6): every field it reads
    must equal what rclpy's own serializer wrote, whatever the lengths before it."""
    from rclpy.serialization import serialize_message
    from roller_rig_msgs.msg import DamperForce

    from rig_ros_common.ros_support import damper_force_fields

    for force, watchdog in (([], True), ([1.5, -2e4, float("nan"), 7.0], False)):
        message = DamperForce(
            run_id=2**63 + 5, answers_step_index=77, damper_names=names, force=force,
            coil_current=coil, watchdog_active=watchdog,
        )  # fmt: skip
        message.header.frame_id = frame_id
        run_id, step, read, active = damper_force_fields(serialize_message(message))
        assert (run_id, step, active) == (2**63 + 5, 77, watchdog)
        np.testing.assert_array_equal(read, np.array(force, dtype=float))
    assert damper_force_fields(b"\x00\x01\x00\x00" + bytes(8)) is None  # too short


def test_a_realtime_rig_reports_its_longest_driver_silence_and_answer_lag():
    """Where a fail-safe entry comes from (issue 15, item 6): answers that came late
    (lag) or none for a while (silence); the wait for the first answer is not a silence."""
    rig = _rig(mode="realtime", run_id=RUN)
    rig.start_clock(0.0)
    for k in range(5):
        rig.tick(0.001 * k)
    assert rig.on_force(2, np.zeros(4), 10.0, run_id=RUN) is False  # 10 s start-up: not one
    assert (rig.longest_driver_silence_s, rig.longest_answer_lag_steps) == (0.0, 3)
    rig.on_force(3, np.zeros(4), 10.03, run_id=RUN)
    assert rig.longest_driver_silence_s == pytest.approx(0.03)


def _diverging_parameters() -> dict:
    values = node_parameters(
        config_dir() / "rig.yaml",
        mode="lockstep",
        extra={
            "rig_sim": {
                "vehicle": "sun2013_15dof",
                "speed_kmh": 600.0,
                "nonlinear_contact": False,
                "initial_wheelset_lateral_m": 0.003,
            }
        },
    )
    return {n: {k: v for k, v in p.items() if k != "use_sim_time"} for n, p in values.items()}


def test_a_diverging_run_stops_at_the_bound_with_its_last_finite_state():
    """Linear contact far above the critical speed grows without limit (eigenvalue analysis:
    sun2013_15dof's linear critical speed is below 300 km/h); the loop stops at the bound."""
    loop = DirectLoop(_diverging_parameters())
    with pytest.raises(SimulationDiverged, match="beyond max_displacement 0.5"):
        loop.run(20_000)
    divergence = loop.rig.divergence
    assert 0 < divergence.last_finite_step < 20_000
    assert np.all(np.isfinite(divergence.last_finite_position))
    assert np.abs(divergence.last_finite_position).max() <= 0.5
    steps = loop.rig.step_index
    assert not loop.rig.on_force(steps, np.zeros(4))  # stepping has stopped for good
    loop.rig.tick(1e9)
    assert loop.rig.step_index == steps


def test_the_paired_driver_is_kept_by_gid_when_its_name_is_discovered_late():
    """Discovery lists an endpoint before its node's name: pairing by name once made the
    real driver look foreign (seen under load)."""
    unknown = _info("_NODE_NAME_UNKNOWN_", "_NODE_NAMESPACE_UNKNOWN_", 7)
    census = PublisherCensus("", "/rig/rig_sim", "/rig/damper_force")
    census.update([unknown])
    assert "(name not yet discovered)" in census.paired_description()
    census.update([_info("current_driver", "/rig", 7)])
    assert census.paired_description().startswith("/rig/current_driver (GID 07.")
    assert not census.intruders()


@pytest.mark.parametrize("frame_id", ["", "rig", "a_longer_frame_name"])
def test_the_run_id_is_read_from_the_serialized_force_without_deserialising(frame_id):
    from rclpy.serialization import serialize_message
    from roller_rig_msgs.msg import DamperForce, RigSensors

    from rig_ros_common.recording import loop_step_of_cdr

    for message in (
        DamperForce(run_id=2**63 + 5, answers_step_index=77, force=[1.0] * 4),
        RigSensors(run_id=9, step_index=2**40),
    ):
        message.header.frame_id = frame_id
        step = getattr(message, "answers_step_index", None) or message.step_index
        assert loop_step_of_cdr(serialize_message(message)) == (message.run_id, step)
    for not_a_loop_message in (b"\x00\x01\x00\x00", b"\x12\x34" + bytes(40)):
        with pytest.raises(ValueError):
            loop_step_of_cdr(not_a_loop_message)
