"""The recorder node behind ``rigctl record`` (docs/recording.md).

Thin glue around rig_ros_common.recording (step and drop counts, the acknowledgement) and
rig_ros.mcap_io (the SIGKILL-safe MCAP writer):

- subscribes to each topic once it has a publisher, with that publisher's QoS stored in
  the channel metadata; subscriptions take the serialized bytes (``raw``) and the
  subscription lane (ros_support.SubscriptionLane) takes them, so no message is
  deserialized or serialized again: what lets a Python recorder keep up with 1 kHz;
- counts every gap in the steps of each loop topic, per run, and reports the drops on
  /diagnostics (every ``diagnostics_period_s``), in the file's metadata and in one line
  at the end;
- with ``lockstep`` (``rigctl record --lockstep``), publishes ``recorder_progress``
  (roller_rig_msgs/RecorderProgress, LOOP_QOS) so a lock-step rig_sim started with
  ``recorders:=1`` never runs more than
  ``recorder_max_lag_steps`` ahead of the file. The publisher is created only once the
  recorder's own /rig/sensors (and /rig/state) subscriptions have matched rig_sim's
  publishers: rig_sim waits for it, so the recorder cannot miss step 0.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from roller_rig_msgs.msg import RecorderProgress

from rig_ros.mcap_io import RosMcapWriter
from rig_ros_common import ros_support as ros
from rig_ros_common.recording import (
    LOOP_STEP_FIELDS,
    METADATA_NAME,
    Acknowledger,
    RecordingTally,
    loop_step_of_cdr,
)

PROGRESS_TOPIC = "recorder_progress"  # relative: /rig/recorder_progress in the rig's namespace


@dataclass
class RecorderOptions:
    topics: list[str]
    duration_s: float = 0.0  # 0: until stopped; else counted from the first message
    wait_s: float = 5.0  # warn about topics still without a publisher after this
    checkpoint_interval_s: float = 0.5  # wall time between checkpoints (≤ what SIGKILL loses)
    acknowledge_every: int = 2  # publish progress when the step acknowledged advanced this much
    diagnostics_period_s: float = 1.0
    lockstep: bool = False  # take part in the lock-step handshake (publish recorder_progress)
    quiet: bool = False


def _subscription_qos() -> QoSProfile:
    # reliable, deep: a burst (a checkpoint's compression) waits in the reader's queue
    return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class RecorderNode(Node):
    """Records ``options.topics`` into ``path`` (module docstring)."""

    def __init__(self, path, options: RecorderOptions, log=print, **node_options) -> None:
        import os

        # one name per process: rig_sim tracks each lock-step recorder by its name
        super().__init__(f"rigctl_record_{os.getpid()}", **node_options)
        self.options = options
        self.log = log
        self.lock = threading.Lock()  # the lane's callbacks vs the executor's timers
        self.tally = RecordingTally()
        self.acknowledger = Acknowledger()
        self.rig_handshake = "unknown"  # what rig_sim's parameters say (_check_rig)
        self.writer = RosMcapWriter(
            path,
            checkpoint_interval_s=options.checkpoint_interval_s,
            provisional_metadata=lambda: (METADATA_NAME, self._metadata(complete=False)),
        )
        self.pending = set(options.topics)
        self.subscriptions_by_topic: dict[str, object] = {}
        self.progress_pub = None
        self.acknowledged = (0, -1)  # (run_id, step) last published
        self.finished = Future()
        self.first_message_wall: float | None = None
        self.give_up_wall = time.monotonic() + options.wait_s + options.duration_s
        self.warn_wall = time.monotonic() + options.wait_s
        self._next_discovery = 0.0
        self._rig_query = None
        self._next_rig_check = 0.0
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.diagnostics_pub = self.create_publisher(
            ros.DiagnosticArray, "/diagnostics", ros.DIAGNOSTICS_QOS
        )
        self.create_timer(0.01, ros.locked(self.lock, self._tick), clock=steady)
        self.create_timer(options.diagnostics_period_s, self._publish_diagnostics, clock=steady)

    # ------------------------------------------------------------------ subscriptions
    def _discover(self) -> None:
        known = dict(self.get_topic_names_and_types())
        for topic in sorted(self.pending & set(known)):
            # Subscribed once published (a name may come from a subscriber alone): the
            # publishers' QoS and type hash go into the channel's metadata as rosbag2
            # records them (ros2 bag play offers that QoS again).
            offers = self.get_publishers_info_by_topic(topic)
            if not offers:
                continue
            type_name = known[topic][0]
            self.writer.offer(
                topic, [info.qos_profile for info in offers], str(offers[0].topic_type_hash)
            )
            self.subscriptions_by_topic[topic] = self.create_subscription(
                _message_class(type_name),
                topic,
                self._callback(topic, type_name),
                _subscription_qos(),
                raw=True,
            )
            self.pending.discard(topic)
            self.log(f"recording {topic} [{type_name}]")
        if self.pending and time.monotonic() > self.warn_wall and not self.options.quiet:
            self.log(f"rigctl record: not (yet) published: {', '.join(sorted(self.pending))}")
            self.warn_wall = float("inf")

    def _callback(self, topic: str, type_name: str):
        writer, tally, lock = self.writer, self.tally, self.lock
        sensors = topic == self.resolve_topic_name("sensors")
        state = topic == self.resolve_topic_name("state")
        if type_name not in LOOP_STEP_FIELDS:

            def other(data: bytes, info) -> None:
                with lock:
                    tally.observe_other(topic)
                    writer.write_serialized(
                        topic, type_name, data, info["received_timestamp"], info["source_timestamp"]
                    )
                    if topic != "/diagnostics":  # this recorder's own status is there too
                        self._first_message()

            return other

        def loop(data: bytes, info) -> None:
            try:
                run_id, step = loop_step_of_cdr(data)
            except ValueError:
                run_id, step = _step_by_deserializing(type_name, data)
            with lock:
                # counted first: a checkpoint inside write_serialized then writes counts
                # that include this message, as the file does
                tally.observe(topic, run_id, step)
                writer.write_serialized(
                    topic, type_name, data, info["received_timestamp"], info["source_timestamp"]
                )
                self._first_message()
                if sensors:
                    self.acknowledger.on_sensors(run_id, step)
                elif state:
                    self.acknowledger.on_state(run_id, step)
                else:
                    return
                self._acknowledge(self.options.acknowledge_every)

        return loop

    def _first_message(self) -> None:
        if self.first_message_wall is None:
            self.first_message_wall = time.monotonic()

    # ------------------------------------------------------------------ lock-step handshake
    def _ready_for_handshake(self) -> bool:
        """Own side matched for /rig/sensors (and /rig/state if recorded)."""
        wanted = [self.resolve_topic_name("sensors"), self.resolve_topic_name("state")]
        subs = [self.subscriptions_by_topic.get(t) for t in wanted if t in self.options.topics]
        return bool(subs) and all(s is not None and s.get_publisher_count() >= 1 for s in subs)

    def _acknowledge(self, every: int) -> None:
        """(lock held) Publish progress once the acknowledged step is ``every`` past the last
        one published (1: any advance)."""
        if self.progress_pub is None:
            return
        newest = self.acknowledger.acknowledged()
        if newest is None:
            return
        run_id, step = newest
        last_run, last_step = self.acknowledged
        if run_id == last_run and step < last_step + every:
            return
        self.acknowledged = newest
        msg = RecorderProgress(run_id=run_id, step_index=step, recorder=self._name)
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(time.time_ns(), 1_000_000_000)
        self.progress_pub.publish(msg)

    # ------------------------------------------------------------------ timers
    def _tick(self) -> None:
        """(lock held) Every 10 ms: discovery, handshake start, a lagging acknowledgement,
        a due checkpoint, the stop conditions."""
        now = time.monotonic()
        if self.pending and now >= self._next_discovery:
            self._next_discovery = now + 0.2
            self._discover()
        if self.options.lockstep and self.progress_pub is None and self._ready_for_handshake():
            self._name = self.get_fully_qualified_name()
            self.progress_pub = self.create_publisher(
                RecorderProgress, PROGRESS_TOPIC, ros.LOOP_QOS
            )
        self._acknowledge(1)
        self._check_rig()
        self.writer.maybe_checkpoint()
        if self.finished.done():
            return
        if self.options.duration_s:
            if self.first_message_wall is None:
                if now > self.give_up_wall:
                    self.finished.set_result(0)
            elif now - self.first_message_wall >= self.options.duration_s:
                self.finished.set_result(0)

    def _check_rig(self) -> None:
        """(lock held) Once rig_sim is in the graph, ask its mode and ``recorders``: a
        lock-step rig that does not wait for recorders can outrun this one, so say how to
        start it (one warning line); the answer also goes to /diagnostics."""
        if self._rig_query is not None or self.rig_handshake != "unknown":
            return
        from rcl_interfaces.srv import GetParameters

        service = f"{self.get_namespace().rstrip('/')}/rig_sim/get_parameters"
        now = time.monotonic()
        if now < self._next_rig_check:
            return
        self._next_rig_check = now + 0.5
        names = [name for name, _ in self.get_service_names_and_types()]
        if service not in names:
            return
        client = self.create_client(GetParameters, service)
        self._rig_query = client.call_async(
            GetParameters.Request(names=["mode", "recorders", "sensors_subscribers"])
        )
        self._rig_query.add_done_callback(self._on_rig_parameters)

    def _on_rig_parameters(self, future) -> None:
        try:
            mode, recorders, subscribers = future.result().values
        except Exception:  # noqa: BLE001 - an old or foreign rig_sim: just not known
            self.rig_handshake = "not known"
            return
        waits_for = recorders.integer_value if recorders.type else 0
        if mode.string_value != "lockstep":
            self.rig_handshake = f"{mode.string_value or 'unknown mode'}: not needed"
        elif waits_for < 1:
            self.rig_handshake = "off"
            self.log(
                "rigctl record: rig_sim runs lock-step without waiting for recorders "
                f"(recorders = {waits_for if recorders.type else 'not a parameter'}, "
                f"sensors_subscribers = {subscribers.integer_value}): a step this recorder "
                "misses is lost (counted); start rig_sim with -p recorders:=1 and one more "
                "sensors_subscribers, and rigctl record --lockstep (docs/recording.md)"
            )
        elif not self.options.lockstep:
            self.rig_handshake = f"rig waits for {waits_for}, this recorder not in it"
            self.log(
                f"rigctl record: rig_sim waits for {waits_for} lock-step recorder(s) and this "
                "one is not one of them (no --lockstep): it may lose steps (counted)"
            )
        else:
            self.rig_handshake = f"on (recorders = {waits_for})"

    def _metadata(self, complete: bool) -> dict[str, str]:
        values = self.tally.metadata(complete=complete, recorder=self.get_fully_qualified_name())
        values["rig_handshake"] = self.rig_handshake
        return values

    def _publish_diagnostics(self) -> None:
        with self.lock:
            drops = self.tally.drops
            values = self.tally.diagnostic_values()
            values["bytes_on_disk"] = str(self.writer.bytes_on_disk)
            values["checkpoints"] = str(self.writer.checkpoints)
            values["acknowledged_step"] = str(self.acknowledged[1])
            values["waiting_for_topics"] = ",".join(sorted(self.pending))
            values["rig_handshake"] = self.rig_handshake
        level, message = ros.OK, "recording, no step dropped"
        if drops:
            level, message = ros.WARN, f"dropped {drops} steps"
        status = ros.diagnostic_status(
            f"rigctl record: {self.get_name()}",
            self.get_fully_qualified_name(),
            level,
            message,
            values,
        )
        self.diagnostics_pub.publish(ros.diagnostic_array(self, [status]))

    # ------------------------------------------------------------------ end
    def close(self) -> str:
        """Write the final metadata and summary, close the file; the end-of-run line."""
        with self.lock:
            self.writer.add_metadata(METADATA_NAME, self._metadata(complete=True))
            self.writer.close()
            return self.tally.summary_line()

    _name = ""


def _message_class(type_name: str):
    import importlib

    package, _, name = type_name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _step_by_deserializing(type_name: str, data: bytes) -> tuple[int, int]:
    """(run_id, step) the slow way, for an encapsulation loop_step_of_cdr does not read."""
    from rclpy.serialization import deserialize_message

    msg = deserialize_message(data, _message_class(type_name))
    return msg.run_id, getattr(msg, LOOP_STEP_FIELDS[type_name])
