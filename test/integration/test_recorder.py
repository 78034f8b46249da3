"""The recorder's pure parts and its file (issue 15, item 4): step and drop counting, the
lock-step acknowledgement, the CDR step reader, the SIGKILL-safe MCAP writer and
``rigctl record --recover``. The ROS runs are in test_recorder_ros.py."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from rig_ros_common.recording import Acknowledger, RecordingTally, TopicSteps, loop_step_of_cdr

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from mcap.reader import make_reader  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors, RigState  # noqa: E402

from rig_ros.mcap_io import RosMcapWriter, recover_mcap  # noqa: E402
from rig_ros_common.recording import METADATA_NAME  # noqa: E402

RUN = 7_000_000_000_000_000_123  # above 2**62: all 64 bits read


def test_gaps_repeats_and_runs_are_told_apart():
    steps = TopicSteps()
    assert [steps.observe(RUN, k) for k in (0, 1, 2, 5, 5, 6, 4, 10)] == [0, 0, 0, 2, 0, 0, 0, 3]
    (run,) = steps.runs
    assert (run.first_step, run.last_step, run.drops, run.repeats, run.out_of_order) == (
        0,
        10,
        5,
        1,
        1,
    )
    assert run.steps == 6  # 0 1 2 5 6 10 held; 3 4(late, once) 7 8 9 not
    # a new run_id is a new run from its own first step: no gap across the switch
    assert steps.observe(99, 0) == 0 and steps.observe(99, 1) == 0
    assert steps.drops == 5 and len(steps.runs) == 2
    # a rig_sim without run_id (0) that restarts: a new run too, not a late message
    legacy = TopicSteps()
    for k in (100, 101, 103, 0, 1):
        legacy.observe(0, k)
    assert [(r.first_step, r.last_step, r.drops) for r in legacy.runs] == [(100, 103, 1), (0, 1, 0)]


def test_tally_reports_the_same_drops_everywhere():
    tally = RecordingTally()
    for k in (3, 4, 8):
        tally.observe("/rig/sensors", RUN, k)
    for k in (3, 4, 5, 6, 7, 8):
        tally.observe("/rig/state", RUN, k)
    tally.observe_other("/clock")
    line = tally.summary_line()
    assert line.startswith("DROPPED 3 steps") and "/rig/sensors 3 of 6 (3..8)" in line
    assert "/rig/state 0 of 6" in line and str(RUN) in line
    meta = tally.metadata(complete=True, recorder="/rig/rec")
    assert meta["drops"] == "3" and meta["/rig/sensors.drops"] == "3"
    assert meta["/rig/sensors.first_step"] == "3" and meta["/rig/sensors.last_step"] == "8"
    assert meta["run_ids"] == str(RUN) and meta["/clock.messages"] == "1"
    assert {r["topic"]: r["drops"] for r in json.loads(meta["runs"])} == {
        "/rig/sensors": 3,
        "/rig/state": 0,
    }
    assert tally.diagnostic_values()["/rig/sensors drops"] == "3"
    assert RecordingTally().summary_line().startswith("recorded no loop messages")


def test_acknowledgement_waits_for_the_state_of_the_step():
    ack = Acknowledger()
    assert ack.acknowledged() is None
    ack.on_sensors(RUN, 0)
    assert ack.acknowledged() == (RUN, 0)
    ack.on_sensors(RUN, 1)
    ack.on_state(RUN, 0)
    assert ack.acknowledged() == (RUN, 0)  # state of step 1 not written yet
    ack.on_state(RUN, 1)
    assert ack.acknowledged() == (RUN, 1)
    # /rig/state every 10 steps (state_publish_every): a state at 10 covers 10..19
    every = Acknowledger()
    for k in range(25):
        every.on_sensors(RUN, k)
        if k % 10 == 0:
            every.on_state(RUN, k)
    assert every.acknowledged() == (RUN, 24)
    every.on_sensors(RUN, 31)
    assert every.acknowledged() == (RUN, 29)


@pytest.mark.parametrize("message_type", [RigSensors, RigState, DamperCurrent, DamperForce])
@pytest.mark.parametrize("frame_id", ["", "r", "rig", "rig_frame"])
def test_step_is_read_from_the_cdr_bytes(message_type, frame_id):
    field = "step_index" if message_type in (RigSensors, RigState) else "answers_step_index"
    msg = message_type(run_id=RUN, **{field: 123_456})
    msg.header.frame_id = frame_id
    assert loop_step_of_cdr(serialize_message(msg)) == (RUN, 123_456)
    with pytest.raises(ValueError):
        loop_step_of_cdr(b"\x00\x01\x00\x00")
    with pytest.raises(ValueError, match="encapsulation"):
        loop_step_of_cdr(b"\x00\x0b" + bytes(40))


def _sensors(k: int) -> RigSensors:
    msg = RigSensors(run_id=RUN, step_index=k, damper_stroke=[0.001 * k] * 4)
    msg.header.frame_id = "rig"
    return msg


def _read(path) -> tuple[list[int], dict[str, dict[str, str]]]:
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        steps = [
            loop_step_of_cdr(m.data)[1]
            for _s, _c, m in reader.iter_messages(topics=["/rig/sensors"], log_time_order=False)
        ]
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return steps, metadata


def test_the_file_on_disk_is_complete_at_every_checkpoint(tmp_path):
    """Nothing written after a checkpoint reaches the disk before the next one, so the
    file as it is between two checkpoints is what a SIGKILL leaves: it must open."""
    path = tmp_path / "run.mcap"
    tally = RecordingTally()
    writer = RosMcapWriter(
        path,
        checkpoint_interval_s=3600,
        provisional_metadata=lambda: (METADATA_NAME, tally.metadata(complete=False)),
    )
    assert _read(path)[0] == []  # valid from the start
    for k in range(200):
        writer.write("/rig/sensors", _sensors(k), log_time_ns=1_000 + k)
        tally.observe("/rig/sensors", RUN, k)
        if k in (49, 149):
            writer.checkpoint()
    steps, metadata = _read(path)  # as a kill now would leave it: up to the checkpoint at 149
    assert steps == list(range(150))
    assert metadata[METADATA_NAME]["complete"] == "false"
    assert metadata[METADATA_NAME]["/rig/sensors.last_step"] == "149"  # what the file holds
    from rosbags.highlevel import AnyReader  # the other reader the README names

    with AnyReader([path]) as reader:
        assert sum(1 for _ in reader.messages()) == 150
    writer.add_metadata(METADATA_NAME, tally.metadata(complete=True))
    writer.close()
    steps, metadata = _read(path)
    assert steps == list(range(200)) and metadata[METADATA_NAME]["complete"] == "true"
    assert writer.checkpoints == 3  # at the start and twice by hand; the interval never came


def test_a_checkpoint_comes_with_the_interval(tmp_path):
    path = tmp_path / "run.mcap"
    writer = RosMcapWriter(path, checkpoint_interval_s=0.0)
    for k in range(5):
        writer.write("/rig/sensors", _sensors(k))
    assert _read(path)[0] == list(range(5)) and writer.checkpoints == 6
    writer.close()


def _old_style_file(path, n: int) -> None:
    """An unfinished file as the old recorder left it after SIGKILL: 1 MB chunks, no
    checkpoint, no footer (mcap's Writer into a plain file, never finished)."""
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream, chunk_size=64 * 1024)
        writer.start(profile="ros2", library="test")
        schema = writer.register_schema("roller_rig_msgs/msg/RigSensors", "ros2msg", b"")
        channel = writer.register_channel("/rig/sensors", "cdr", schema, {})
        for k in range(n):
            writer.add_message(channel, 1_000_000 * k, serialize_message(_sensors(k)), 0)
        stream.flush()  # the last chunk stays in memory: lost, as after a kill


def test_recover_rewrites_the_intact_part_of_a_truncated_file(tmp_path):
    damaged = tmp_path / "killed.mcap"
    _old_style_file(damaged, 5000)
    with open(damaged, "rb") as stream, pytest.raises(Exception):  # noqa: B017, PT011
        list(make_reader(stream).iter_messages())  # what issue 15 reported
    size = damaged.stat().st_size
    with open(damaged, "r+b") as stream:
        stream.truncate(size - 1000)  # and torn inside its last chunk
    report = recover_mcap(damaged, tmp_path / "fixed.mcap")
    steps, metadata = _read(tmp_path / "fixed.mcap")
    assert steps == list(range(len(steps))) and 0 < len(steps) < 5000
    assert report.messages == len(steps) and report.intact_bytes < size - 1000
    assert "EndOfFile" in report.stopped or "Error" in report.stopped
    recount = metadata[METADATA_NAME]
    assert (recount["recovered"], recount["complete"]) == ("true", "false")
    assert recount["/rig/sensors.steps"] == str(len(steps)) and recount["drops"] == "0"


def test_rigctl_record_recover(tmp_path):
    damaged = tmp_path / "killed.mcap"
    _old_style_file(damaged, 3000)
    done = subprocess.run(
        [sys.executable, "-m", "rig_cli.main", "record", "--recover", str(damaged)],
        capture_output=True,
        text=True,
        env=dict(os.environ),
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    fixed = tmp_path / "killed.recovered.mcap"
    assert "recovered " in done.stdout and "no step dropped" in done.stdout, done.stdout
    steps = _read(fixed)[0]
    assert steps == list(range(len(steps))) and len(steps) > 1000


def test_rigctl_record_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    from rig_cli.main import main

    damaged = tmp_path / "killed.mcap"
    _old_style_file(damaged, 10)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file at all")
    fixed = tmp_path / "fixed.mcap"
    for args, words in (
        (["--recover", str(tmp_path / "absent.mcap")], "absent.mcap: no such file"),
        (["--recover", str(damaged), "-o", str(damaged)], "must not be the file"),
        (["--recover", str(tmp_path / "junk.mcap")], "junk.mcap: not an MCAP file"),
        (["--recover", str(damaged), str(fixed)], "takes no FILE or topics"),
        (["-o", str(fixed)], "FILE: missing"),
        ([str(fixed), "-o", str(fixed)], "-o/--output: only with --recover"),
        ([str(fixed), "--checkpoint-interval", "5"], "--checkpoint-interval = 5.0"),
    ):
        assert main(["record", *args]) == 2, args
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1, (args, err)
    assert not (tmp_path / "junk.recovered.mcap").exists()


def test_recover_a_checkpoint_torn_by_the_kill(tmp_path):
    """A kill inside the checkpoint's own write (a short pwrite): the new chunk is half
    on disk over the old provisional tail. --recover keeps everything up to the previous
    checkpoint."""
    path = tmp_path / "run.mcap"
    writer = RosMcapWriter(path, checkpoint_interval_s=3600)
    for k in range(300):
        writer.write("/rig/sensors", _sensors(k), log_time_ns=1_000 + k)
    writer.checkpoint()
    before = path.read_bytes()
    data_end = writer._stream.committed  # where the next checkpoint writes
    for k in range(300, 600):
        writer.write("/rig/sensors", _sensors(k), log_time_ns=1_000 + k)
    writer.checkpoint()
    after = path.read_bytes()
    torn = tmp_path / "torn.mcap"
    cut = data_end + 64  # the write stopped inside the new chunk's record
    assert after[data_end] == 0x06  # (it is a chunk record, opcode 6)
    torn.write_bytes(after[:cut] + before[cut:])
    report = recover_mcap(torn, tmp_path / "fixed.mcap")
    steps, metadata = _read(tmp_path / "fixed.mcap")
    assert steps == list(range(300)) and report.messages == 300
    assert report.intact_bytes == data_end
    assert metadata[METADATA_NAME]["/rig/sensors.last_step"] == "299"
    writer.close()
