"""rigctl record against the real loop over real DDS (issue 15, item 4): real processes,
read back with the standard mcap reader.

- lock-step with the recorder in the handshake: every step 0..N of /rig/sensors and
  /rig/state is in the file, even while the recorder is stopped (SIGSTOP) for a while;
- real time with a recorder starved (SIGSTOP) mid-run: the gaps in the file, the count
  it prints, its /diagnostics and the file's metadata all agree, and are not zero;
- SIGKILL mid-run: the file opens as it is, holding all but <= 1 s, and --recover
  rewrites it into an equal file.

Every wait is on a signal (the recorder's RecorderProgress, rig_sim's /diagnostics, a
process's exit), never a fixed sleep.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from roller_rig_msgs.msg import RecorderProgress  # noqa: E402

from rig_ros_common.recording import (  # noqa: E402
    LOOP_STEP_FIELDS,
    METADATA_NAME,
    RecordingTally,
    loop_step_of_cdr,
)
from test.ros_peers.loop import STARTUP_CEILING_S, LoopProcesses  # noqa: E402

RECORD = [sys.executable, "-m", "rig_cli.main", "record"]
TOPICS = ["/rig/sensors", "/rig/state"]


class Observer:
    """A light test node: the recorder's acknowledgements and everyone's /diagnostics
    (not the 1 kHz topics, which a Python test node could not keep up with)."""

    def __init__(self) -> None:
        self.node = rclpy.create_node("recorder_observer")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.progress: list[RecorderProgress] = []
        self.statuses: list = []
        self.progress_subscription = self.node.create_subscription(
            RecorderProgress, "/rig/recorder_progress", self.progress.append, qos
        )
        self.node.create_subscription(
            DiagnosticArray, "/diagnostics", lambda m: self.statuses.extend(m.status), qos
        )

    def matched_to_recorder(self) -> bool:
        """The recorder's acknowledgements will reach this node (endpoint matched)."""
        return self.progress_subscription.get_publisher_count() >= 1

    def acknowledged(self) -> int:
        return self.progress[-1].step_index if self.progress else -1

    def rig_step(self) -> int:
        steps = [int(_value(s, "step_index")) for s in self.statuses if s.name == "rig_sim: loop"]
        return steps[-1] if steps else -1

    def recorded_step(self) -> int:
        """The newest /rig/sensors step the recorder reports on /diagnostics (every 1 s)."""
        status = self.recorder_status()
        values = {} if status is None else {kv.key: kv.value for kv in status.values}
        return int(values.get("/rig/sensors last_step", -1))  # absent before the first reading

    def recorder_status(self):
        mine = [s for s in self.statuses if s.name.startswith("rigctl record:")]
        return mine[-1] if mine else None

    def spin_until(self, predicate, what: str, timeout_s: float = STARTUP_CEILING_S) -> None:
        deadline = time.monotonic() + timeout_s
        while not predicate():
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out after {timeout_s:.0f} s waiting for {what}")
            rclpy.spin_once(self.node, timeout_sec=0.05)


def _value(status, key: str) -> str:
    return {kv.key: kv.value for kv in status.values}[key]


@pytest.fixture
def observer():
    rclpy.init()
    watch = Observer()
    yield watch
    watch.node.destroy_node()
    rclpy.try_shutdown()


def _start_recorder(bag, env, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*RECORD, str(bag), *TOPICS, "--wait", "600", *extra],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _stop_recorder(recorder: subprocess.Popen) -> tuple[str, str]:
    recorder.send_signal(signal.SIGINT)
    out, err = recorder.communicate(timeout=120)
    assert recorder.returncode == 0, err
    return out, err


def _read_back(bag) -> tuple[RecordingTally, dict[str, dict[str, str]], dict[str, list[int]]]:
    """The file as the standard mcap reader sees it: counts, metadata, steps per topic."""
    tally = RecordingTally()
    steps: dict[str, list[int]] = {}
    with open(bag, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if schema.name in LOOP_STEP_FIELDS:
                run_id, step = loop_step_of_cdr(message.data)
                tally.observe(channel.topic, run_id, step)
                steps.setdefault(channel.topic, []).append(step)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return tally, metadata, steps


def _summary_line(out: str) -> str:
    (line,) = [x for x in out.splitlines() if "step dropped" in x or "DROPPED" in x]
    return line


def _has_recorder_handshake() -> bool:
    from rig_sim.core.rig_station import PARAMETERS

    return any(spec.name == "recorders" for spec in PARAMETERS)


@pytest.mark.slow
def test_recorder_paces_a_gated_rig_and_misses_no_step(tmp_path, ros_env, observer):
    """rig_sim's side of the handshake played by this test: wait for the recorder's
    recorder_progress publisher, then publish step k only once the recorder has
    acknowledged k - 5 (recorder_max_lag_steps). With rig_sim's writer history of 10,
    a recorder that acknowledged late or early would lose steps."""
    from roller_rig_msgs.msg import RigSensors, RigState

    from rig_ros_common.ros_support import LOOP_QOS

    n_steps, lag, run_id = 2000, 5, 4242
    node = observer.node
    sensors = node.create_publisher(RigSensors, "/rig/sensors", LOOP_QOS)
    state = node.create_publisher(RigState, "/rig/state", LOOP_QOS)
    bag = tmp_path / "gated.mcap"
    recorder = _start_recorder(bag, ros_env, "--lockstep")
    try:
        observer.spin_until(
            lambda: (
                node.count_publishers("/rig/recorder_progress") >= 1
                and sensors.get_subscription_count() >= 1
                and state.get_subscription_count() >= 1
            ),
            "the recorder's recorder_progress publisher",
        )
        assert observer.progress == []  # nothing to acknowledge yet
        for k in range(n_steps + 1):
            observer.spin_until(
                lambda k=k: observer.acknowledged() >= k - lag, f"the acknowledgement of {k - lag}"
            )
            sensors.publish(RigSensors(run_id=run_id, step_index=k))
            state.publish(RigState(run_id=run_id, step_index=k))
        observer.spin_until(lambda: observer.acknowledged() >= n_steps, "the last step written")
        out, _err = _stop_recorder(recorder)
    finally:
        if recorder.poll() is None:
            recorder.kill()
    tally, metadata, steps = _read_back(bag)
    assert steps["/rig/sensors"] == steps["/rig/state"] == list(range(n_steps + 1))
    assert tally.drops == 0 and metadata[METADATA_NAME]["run_ids"] == str(run_id)
    assert {p.run_id for p in observer.progress} == {run_id}
    assert {p.recorder for p in observer.progress} == {f"/rig/rigctl_record_{recorder.pid}"}
    acked = [p.step_index for p in observer.progress]
    assert acked == sorted(acked) and _summary_line(out).startswith("rigctl record: no step")


@pytest.mark.slow
@pytest.mark.skipif(
    not _has_recorder_handshake(), reason="rig_sim has no 'recorders' parameter yet"
)
def test_lockstep_recorder_in_the_handshake_keeps_every_step(tmp_path, ros_env, observer):
    n_steps = 3000  # about 4 s at 800 steps/s: room to stop the recorder mid-run
    bag = tmp_path / "lockstep.mcap"  # recorder started below with --lockstep
    loop = LoopProcesses(
        tmp_path,
        ros_env,
        overrides={
            "rig_sim": {
                "recorders": 1,
                "sensors_subscribers": 3,  # damper_ctrl, current_driver, the recorder
                "state_subscribers": 1,
                "max_steps": n_steps,
                "diagnostics_period_s": 0.2,
            }
        },
    )
    recorder = _start_recorder(bag, ros_env, "--lockstep")
    rig_sim_ended = lambda: loop.processes["rig_sim"].poll() is not None  # noqa: E731
    try:
        # rig_sim cannot step before damper_ctrl, its third sensors reader, is up: this node
        # matches the recorder's acknowledgements first, or a fast run may end unseen (CI)
        loop.start("rig_sim", "current_driver")
        observer.spin_until(
            lambda: loop.running("rig_sim") and observer.matched_to_recorder(),
            "the recorder's progress publisher",
        )
        loop.start("damper_ctrl")
        observer.spin_until(
            lambda: observer.acknowledged() >= 300 or rig_sim_ended(), "the recording to run"
        )
        recorder.send_signal(signal.SIGSTOP)  # a recorder starved by load: the rig must wait
        try:
            assert not rig_sim_ended(), "rig_sim ended before the recorder was stopped"
            reports = len(observer.statuses)
            observer.spin_until(  # rig_sim's diagnostics go on while its loop waits
                lambda: (
                    sum(1 for s in observer.statuses[reports:] if s.name == "rig_sim: loop") >= 5
                    or rig_sim_ended()
                ),
                "rig_sim to report while the recorder is stopped",
            )
            assert not rig_sim_ended(), "rig_sim ended while its recorder was stopped"
            held, stalled_at = observer.acknowledged(), observer.rig_step()
            # the default recorder_max_lag_steps is 5; the ack seen here may trail by a few
            assert stalled_at <= held + 10, f"rig_sim ran on to {stalled_at} (ack {held})"
        finally:
            recorder.send_signal(signal.SIGCONT)
        observer.spin_until(lambda: loop.processes["rig_sim"].poll() is not None, "rig_sim's end")
        assert loop.processes["rig_sim"].returncode == 0
        observer.spin_until(lambda: observer.acknowledged() >= n_steps, "the last step written")
        out, _err = _stop_recorder(recorder)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        loop.stop()
    tally, metadata, steps = _read_back(bag)
    assert steps["/rig/sensors"][0] == 0 and steps["/rig/state"][0] == 0
    assert sorted(set(steps["/rig/sensors"])) == list(range(n_steps + 1))
    assert sorted(set(steps["/rig/state"])) == list(range(n_steps + 1))
    assert tally.drops == 0 and metadata[METADATA_NAME]["drops"] == "0"
    assert _summary_line(out).startswith("rigctl record: no step dropped")
    print(f"lock-step: {n_steps + 1} steps, recorder stopped at {held}, rig held at {stalled_at}")


@pytest.mark.slow
def test_realtime_drops_are_counted_exactly(tmp_path, ros_env, observer):
    bag = tmp_path / "realtime.mcap"
    loop = LoopProcesses(
        tmp_path, ros_env, mode="realtime", overrides={"rig_sim": {"diagnostics_period_s": 0.2}}
    )
    recorder = _start_recorder(bag, ros_env)
    try:
        loop.start("rig_sim")  # real time steps with or without its peers
        observer.spin_until(lambda: observer.recorded_step() >= 500, "the recording to run")
        recorder.send_signal(signal.SIGSTOP)  # starved: the rig's writer history moves on
        try:
            stopped_at = observer.rig_step()
            observer.spin_until(
                lambda: observer.rig_step() > stopped_at + 1000,
                "rig_sim to run 1000 steps past the stopped recorder",
            )
        finally:
            recorder.send_signal(signal.SIGCONT)
        resumed_at = observer.rig_step()
        observer.spin_until(
            lambda: observer.recorded_step() > resumed_at + 500, "the recorder to catch up"
        )
        observer.spin_until(
            lambda: (s := observer.recorder_status()) is not None and int(_value(s, "drops")) > 0,
            "the drops on the recorder's /diagnostics",
        )
        live = observer.recorder_status()
        out, _err = _stop_recorder(recorder)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        loop.stop()
    assert observer.progress == []  # no --lockstep: not in the handshake, no acknowledgements
    tally, metadata, steps = _read_back(bag)
    line = _summary_line(out)
    dropped_in_file = tally.drops
    assert dropped_in_file > 0, "the stopped recorder lost nothing: the test proves nothing"
    assert line.startswith(f"rigctl record: DROPPED {dropped_in_file} steps"), line
    recorded = metadata[METADATA_NAME]
    assert recorded["complete"] == "true" and recorded["drops"] == str(dropped_in_file)
    for topic in TOPICS:
        assert recorded[f"{topic}.drops"] == str(tally.topics[topic].drops)
        assert recorded[f"{topic}.steps"] == str(len(set(steps[topic])))
        assert f"{topic} {tally.topics[topic].drops} of " in line
    assert live.level == b"\x01" and 0 < int(_value(live, "drops")) <= dropped_in_file
    print(
        f"real time: {len(steps['/rig/sensors'])} sensors steps kept, {dropped_in_file} steps "
        f"dropped while stopped (file = line = metadata); {line}"
    )


@pytest.mark.slow
def test_sigkill_leaves_a_file_that_opens_and_recovers(tmp_path, ros_env, observer):
    bag = tmp_path / "killed.mcap"
    loop = LoopProcesses(tmp_path, ros_env, mode="realtime")
    recorder = _start_recorder(bag, ros_env)
    try:
        loop.start("rig_sim")
        observer.spin_until(lambda: observer.recorded_step() >= 3000, "3000 steps recorded")
        acknowledged = observer.recorded_step()
        killed_ns = time.time_ns()
        recorder.send_signal(signal.SIGKILL)
        recorder.wait(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
        loop.stop()
    size = bag.stat().st_size
    tally, metadata, steps = _read_back(bag)  # as it is: no recovery step
    with open(bag, "rb") as stream:
        # file order, as _read_back: once (1 run in 4) the log-time-ordered read of a
        # killed file yielded no message while the file-order read had them all; the
        # provisional summary's message indexes are suspect (docs/recording.md, Known issue)
        messages = make_reader(stream).iter_messages(log_time_order=False)
        last_log_ns = max(m.log_time for _s, _c, m in messages)
    lost_s = (killed_ns - last_log_ns) / 1e9
    kept = steps["/rig/sensors"]
    assert lost_s <= 1.0, f"{lost_s:.3f} s of the run lost"
    assert metadata[METADATA_NAME]["complete"] == "false"
    assert metadata[METADATA_NAME]["/rig/sensors.last_step"] == str(kept[-1])
    fixed = tmp_path / "fixed.mcap"
    done = subprocess.run(
        [*RECORD, "--recover", str(bag), "-o", str(fixed)],
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    fixed_tally, fixed_metadata, fixed_steps = _read_back(fixed)
    assert fixed_steps == steps and fixed_metadata[METADATA_NAME]["recovered"] == "true"
    assert fixed_tally.drops == tally.drops
    print(
        f"SIGKILL: file {size} bytes opens as it is; {len(kept)} sensors steps "
        f"({kept[0]}..{kept[-1]}), {acknowledged} reported (/diagnostics) before the kill, "
        f"last message {lost_s:.3f} s before it; {done.stdout.splitlines()[0]}"
    )
