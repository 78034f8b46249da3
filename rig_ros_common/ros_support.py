"""ROS glue shared by the three nodes: parameter declaration from specs, diagnostics, QoS,
array conversion, and the executor. No physics here.
"""

from __future__ import annotations

import array
import time
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from struct import error as struct_error
from typing import Any

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rig_common.config_errors import (
    CONFIG_ERRORS,
    check_parameter_files,
    parameter_source,
    rcl_error_line,
    ros_arguments,
    unknown_key,
)
from rig_common.config_errors import report as report_config_error
from rig_common.parameter_spec import ParamSpec, parse_cpu_list
from rig_common.resources import config_dir
from rig_common.stop_signals import STOP_SIGNALS
from rig_ros_common.hop_timing import hop_probe
from rig_ros_common.recording import damper_force_of_cdr

# Loop topics (sensors, commands, forces): reliable, so lock-step never loses a step;
# volatile, so a late joiner does not act on an old step; depth 10 absorbs bursts.
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# rig_sim's subscription to the forces: the same, deeper. A flood of stale or foreign
# messages (7.8-10.6 kHz from one Python publisher here) is rejected at the cost of an
# integer compare each, and the real answer is not pushed out of a 10-deep queue before
# the lane takes it. Depth does not enter QoS compatibility.
ANSWER_SUBSCRIPTION_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=200,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# /rig/state (ground truth for inspection and recording): same as the loop topics.
STATE_QOS = LOOP_QOS
# /clock: the ROS default for clock (best effort would drop ticks; reliable depth 10).
CLOCK_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
# /diagnostics: reliable, depth 10, as diagnostic_updater does.
DIAGNOSTICS_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def declare_from_specs(node: Node, specs: Iterable[ParamSpec], argv=None) -> dict[str, Any]:
    """Declare every spec with a descriptor (description, range, read-only flag) and return
    the validated values. A start-up value (parameter file, ``-p``, constructor override)
    that is invalid, and an override no spec declares (a misspelt name), raise
    ConfigError naming where it came from (``argv``: the command line, default sys.argv),
    the parameter, the value and the rule, before rclpy's own checks can raise theirs."""
    import sys

    argv = sys.argv if argv is None else argv
    node_name = node.get_name()
    # what rclpy resolved for this node: parameter files, -p, constructor overrides
    overrides = dict(getattr(node, "_parameter_overrides", {}) or {})
    specs = tuple(specs)
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(
            description=spec.description, read_only=False, dynamic_typing=spec.int_as_text
        )
        if spec.choices:
            descriptor.additional_constraints = "one of: " + ", ".join(spec.choices)
        if isinstance(spec.default, float) and spec.minimum is not None:
            descriptor.floating_point_range = [
                FloatingPointRange(
                    from_value=float(spec.minimum),
                    to_value=float(spec.maximum if spec.maximum is not None else 1e300),
                )
            ]
        elif (
            isinstance(spec.default, int)
            and not isinstance(spec.default, bool)
            and spec.minimum is not None
        ):
            descriptor.integer_range = [
                IntegerRange(
                    from_value=int(spec.minimum),
                    to_value=int(spec.maximum if spec.maximum is not None else 2**62),
                    step=1,
                )
            ]
        if spec.name in overrides:
            source = parameter_source(spec.name, node_name, argv)[0]
            value = spec.validate(overrides[spec.name].value, source)
        else:
            value = spec.validate(spec.default)
        # declared with the checked value (an integer given for a float parameter widened)
        node.declare_parameter(spec.name, value, descriptor, ignore_override=True)
        values[spec.name] = value
    declared = set(node._parameters) | {spec.name for spec in specs}
    for name in sorted(set(overrides) - declared):
        if name.startswith("qos_overrides."):
            continue  # read by rclpy when a publisher or subscription is created
        source, scope = parameter_source(name, node_name, argv)
        if scope == "all":
            continue  # a /** section of a file shared by several nodes may hold others' keys
        raise unknown_key(
            name, [spec.name for spec in specs], source=source, value=overrides[name].value
        )
    return values


def on_set_validator(
    specs: Iterable[ParamSpec],
    apply: Callable[[str, Any], None],
    current: Mapping[str, Any] | None = None,
) -> Callable[[list], SetParametersResult]:
    """An on-set-parameters callback: read-only specs refuse changes, others are validated
    and handed to ``apply``; the refusal reason reaches the caller. With ``current`` (the
    node's values), setting a read-only parameter to the value it has is accepted and does
    nothing, so that ``ros2 param dump`` followed by ``ros2 param load`` succeeds."""
    table = {spec.name: spec for spec in specs}

    def callback(parameters: list) -> SetParametersResult:
        try:
            checked = []
            for parameter in parameters:
                spec = table.get(parameter.name)
                if spec is None:
                    continue  # e.g. use_sim_time
                if spec.read_only:
                    if current is not None and current.get(parameter.name) == spec.validate(
                        parameter.value
                    ):
                        continue  # unchanged: nothing to restart for
                    raise ValueError(
                        f"{parameter.name} is fixed at start-up; restart the node to change it"
                    )
                checked.append((parameter.name, spec.validate(parameter.value)))
            for name, value in checked:
                apply(name, value)
        except ValueError as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    return callback


def damper_force_fields(serialized: bytes) -> tuple[int, int, np.ndarray, bool] | None:
    """(run_id, answers_step_index, force [N], watchdog_active) of a serialized DamperForce
    read from its CDR bytes (rig_ros_common.recording.damper_force_of_cdr), None if the bytes
    are no such message: rig_sim checks a force without deserialising it."""

    try:
        return damper_force_of_cdr(serialized)
    except (ValueError, struct_error):
        return None


def to_float_array(values: np.ndarray) -> array.array:
    """numpy → the array.array rosidl stores float64[] fields in (fast path, no per-item check)."""
    return array.array("d", np.ascontiguousarray(values, dtype=float).tobytes())


def diagnostic_status(
    name: str, hardware_id: str, level: int, message: str, values: Mapping[str, Any]
) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([level]),
        name=name,
        message=message,
        hardware_id=hardware_id,
        values=[KeyValue(key=str(k), value=str(v)) for k, v in values.items()],
    )


def diagnostic_array(node: Node, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    message = DiagnosticArray(status=statuses)
    message.header.stamp = node.get_clock().now().to_msg()
    return message


OK, WARN, ERROR = DiagnosticStatus.OK[0], DiagnosticStatus.WARN[0], DiagnosticStatus.ERROR[0]


EXECUTORS = ("lane", "rclpy")


def executor_kind() -> str:
    """Which executor the nodes (and bench/ros_relay.py, the raw floor) spin on:
    ``RIG_EXECUTOR=lane`` (default) or ``RIG_EXECUTOR=rclpy`` (rclpy's own, for comparison)."""
    import os

    kind = os.environ.get("RIG_EXECUTOR", "lane") or "lane"
    if kind not in EXECUTORS:
        raise ValueError(f"RIG_EXECUTOR={kind!r}: one of {', '.join(EXECUTORS)}")
    return kind


def make_executor(context=None, *, skip_subscriptions: bool = False):
    """rclpy's SingleThreadedExecutor (callbacks one at a time, in arrival order); with
    ``skip_subscriptions`` it leaves the subscriptions to a :class:`SubscriptionLane`.

    Not the EventsExecutor of rclpy.experimental, although its per-callback overhead is
    lower: in the Jazzy wheels (rclpy 7.1) it neither returns on Ctrl-C nor lets an
    exception or a completed Future end spin promptly, so a node could not stop cleanly.
    """
    from rclpy.event_handler import EventHandler
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.subscription import Subscription

    if not skip_subscriptions:
        return SingleThreadedExecutor(context=context)

    class ServiceExecutor(SingleThreadedExecutor):
        """Timers, services, clients, guard conditions and publishers' QoS events; no
        subscriptions and none of their QoS events (the lane waits on those)."""

        def can_execute(self, entity) -> bool:
            if isinstance(entity, Subscription) or self._in_lane(entity):
                return False
            return super().can_execute(entity)

        def _in_lane(self, entity) -> bool:
            # Decided here, before either wait set holds it: an event handler in both gets
            # the index of whichever added it last, and the lane's is_ready then raised
            # "wait set index too big" (seen once in CI, at start-up). Cached on it.
            owned = getattr(entity, "in_lane", None)
            if owned is None and isinstance(entity, EventHandler):
                owned = any(
                    entity is handler
                    for node in self.get_nodes()
                    for sub in node.subscriptions
                    for handler in sub.event_handlers
                )
                entity.in_lane = owned
            return bool(owned)

    return ServiceExecutor(context=context)


class SubscriptionLane:
    """The nodes' subscriptions, taken on a thread of their own with a lean wait set.

    rclpy's executor rebuilds its whole wait set (every service, timer, QoS event of the
    node) in Python for each callback and wakes itself once more after each one; at
    1 kHz that is most of a node's CPU time. The lane waits only on the subscriptions
    (rebuilt when the node's list changes, e.g. a /clock subscription after
    ``use_sim_time`` is set), takes every queued message and calls the callback
    directly: oldest first, one message per subscription per round, so a busy topic
    cannot starve another (a backlog of sensor readings must not hold commands back).
    Everything else stays on rclpy's executor (``make_executor(skip_subscriptions=True)``)
    in the spinning thread.

    Callbacks therefore run on another thread than timers and services: a node whose
    callbacks share state guards them with a lock (see :func:`locked`). An exception in
    a callback stops the lane, goes to ``on_error`` and is re-raised by :meth:`stop`.
    """

    def __init__(self, nodes, context, on_error=None) -> None:
        import threading

        from rclpy.guard_condition import GuardCondition

        self.nodes = list(nodes)
        self.context = context
        self.on_error = on_error
        self.error: BaseException | None = None
        self._stop = False
        self._wake = GuardCondition(None, None, context=context)
        self._thread = threading.Thread(target=self._run, name="subscription_lane", daemon=True)

    def start(self) -> SubscriptionLane:
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop and join the lane; re-raise a callback's exception."""
        import contextlib

        self._stop = True
        with contextlib.suppress(Exception):  # the context may already be shut down
            self._wake.trigger()
        self._thread.join(timeout=5.0)
        self._wake.destroy()
        if self.error is not None:
            raise self.error

    def _subscriptions(self) -> list:
        return [sub for node in self.nodes for sub in node.subscriptions]

    def _run(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

        context = self.context
        subs: list = []
        wait_set = None
        handles: list = []
        events: list = []
        probe = hop_probe("+".join(node.get_name() for node in self.nodes))
        try:
            while not self._stop and context.ok():
                current = self._subscriptions()
                if current != subs or wait_set is None:
                    subs = current
                    # A subscription's QoS events wait here too: while another thread's
                    # wait set holds them, the reader's data wake-ups reach this one late
                    # (milliseconds, measured with rmw_fastrtps in the Jazzy wheels).
                    # (the nodes' executor leaves them to the lane: ServiceExecutor._in_lane)
                    events = [handler for sub in subs for handler in sub.event_handlers]
                    with context.handle:
                        wait_set = _rclpy.WaitSet(
                            len(subs), 1, 0, 0, 0, len(events), context.handle
                        )
                    handles = [
                        (
                            sub.handle,
                            sub.msg_type,
                            sub.raw,
                            sub.callback,
                            _with_info(sub),
                            sub.topic_name,
                        )
                        for sub in subs
                    ]
                wait_set.clear_entities()
                for handle, *_ in handles:
                    wait_set.add_subscription(handle)
                for handler in events:
                    handler.add_to_wait_set(wait_set)
                wait_set.add_guard_condition(self._wake.handle)
                wait_set.wait(100_000_000)  # 0.1 s: also notice new subscriptions, shutdown
                if self._stop:
                    break
                ready = wait_set.get_ready_entities("subscription")
                pending = [entry for entry in handles if entry[0].pointer in ready]
                while pending:  # one message per subscription per round, oldest first
                    for entry in tuple(pending):
                        handle, msg_type, raw, callback, with_info, _topic = entry
                        with handle:
                            taken = handle.take_message(msg_type, raw)
                        if taken is None:
                            pending.remove(entry)
                        elif probe is not None:
                            self._timed_call(probe, entry, taken)
                        elif with_info:
                            callback(*taken)
                        else:
                            callback(taken[0])
                for handler in events:
                    if handler.is_ready(wait_set):
                        data = handler.take_data()
                        if data:
                            _run_to_end(handler.execute(data))
        except BaseException as error:  # noqa: BLE001 - handed to the spinning thread
            if not self._stop and context.ok():
                self.error = error
                if self.on_error is not None:
                    self.on_error(error)
        finally:
            if probe is not None:
                probe.write()

    @staticmethod
    def _timed_call(probe, entry, taken) -> None:
        """A callback with the hop probe's stamps (RIG_HOP_TIMING, bench only)."""
        _handle, _type, _raw, callback, with_info, topic = entry
        taken_ns = time.time_ns()
        if with_info:
            callback(*taken)
        else:
            callback(taken[0])
        probe.record(topic, taken[1], taken_ns, time.time_ns())


def _run_to_end(coroutine) -> None:
    """Run a coroutine that never really suspends (an event handler's execute)."""
    try:
        while True:
            coroutine.send(None)
    except StopIteration:
        pass


# Fast DDS 2.14 (the Jazzy wheels) reads the first; Fast DDS 3 renamed it to the second.
PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
FAST_DDS_RMWS = ("", "rmw_fastrtps_cpp", "rmw_fastrtps_dynamic_cpp")


def localhost_profile() -> Path:
    """The loopback-only Fast DDS profile shipped with the package (config/dds)."""

    return config_dir() / "dds" / "fastdds_localhost.xml"


def default_to_localhost() -> str:
    """Keep DDS on this machine unless the user opened it explicitly (README, "Lab
    network"): discovery on loopback and, with Fast DDS, every socket on loopback too.

    Unset ``ROS_AUTOMATIC_DISCOVERY_RANGE`` becomes LOCALHOST. Under LOCALHOST rmw_fastrtps
    (jazzy) adds a UDPv4 transport without an interface whitelist, bound to 0.0.0.0 and the
    LAN addresses (issue 15); so, unless the user set a Fast DDS profile of their own or
    another RMW, this process runs rmw with SYSTEM_DEFAULT (rmw then leaves the participant
    to the XML profile) and :func:`localhost_profile`, which sets LOCALHOST's discovery
    (unicast to 127.0.0.1, no multicast) on loopback-only transports. Under any other
    range (SUBNET: the lab network) our profile, if inherited, is dropped. Called before
    ``rclpy.init``; child processes inherit the result. Returns what was done (for logs).
    """
    import os

    env = os.environ
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    discovery = env["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    ours = localhost_profile()
    profiles = [env[name] for name in PROFILE_VARIABLES if name in env]
    inherited = bool(profiles) and all(_same_file(path, ours) for path in profiles)
    if env.get("RMW_IMPLEMENTATION", "") not in FAST_DDS_RMWS or (profiles and not inherited):
        return f"discovery {discovery}, DDS configuration left to the user"
    if discovery == "LOCALHOST" and ours.is_file():
        env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(ours)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SYSTEM_DEFAULT"
        return f"discovery LOCALHOST, loopback-only sockets ({ours.name})"
    if discovery == "SYSTEM_DEFAULT" and inherited:
        return f"discovery LOCALHOST, loopback-only sockets ({ours.name})"  # set by a parent
    if inherited:  # loopback only: not for SUBNET (the lab network) nor anything else
        for name in PROFILE_VARIABLES:
            env.pop(name, None)
    return f"discovery {discovery}, Fast DDS defaults"


def _same_file(path: str, other: Path) -> bool:
    """Whether ``path`` holds ``other``'s bytes: the environment file names install/'s
    copy, a node run from the source tree finds config/'s."""
    import contextlib
    import filecmp

    with contextlib.suppress(OSError):
        return filecmp.cmp(path, other, shallow=False)
    return False


def _with_info(subscription) -> bool:
    from rclpy.subscription import Subscription

    return subscription._callback_type is not Subscription.CallbackType.MessageOnly


def init_ros(args: list[str] | None = None) -> None:
    """rclpy.init without rclpy's signal handlers; SIGINT/SIGTERM go to STOP_SIGNALS."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    STOP_SIGNALS.install()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)


def spin_node(node, finished=None) -> int:
    """Spin ``node`` until ``finished`` (a Future whose result is the exit code) completes
    or the context shuts down (Ctrl-C); returns the exit code."""
    return spin_nodes([node], node.context, finished)


def spin_nodes(nodes, context, finished=None, drained=None, drain_timeout_s: float = 10.0) -> int:
    """Spin ``nodes`` on the executor ``RIG_EXECUTOR`` names (:func:`executor_kind`) until
    ``finished`` completes, the context shuts down or a stop signal arrives (STOP_SIGNALS),
    then, unless stopped by a signal, on until ``drained()`` is true (at most
    ``drain_timeout_s``); returns ``finished``'s result (0 if it never completed).
    """
    import time

    from rclpy.task import Future

    finished = finished if finished is not None else Future()
    lane = None
    if executor_kind() == "lane":
        executor = make_executor(context, skip_subscriptions=True)

        def failed(error: BaseException) -> None:
            if not finished.done():
                finished.set_exception(error)

        lane = SubscriptionLane(nodes, context, on_error=failed)
    else:
        executor = make_executor(context)
    for node in nodes:
        executor.add_node(node)
    finished.add_done_callback(lambda _: executor.wake())
    stop = STOP_SIGNALS
    try:
        stop.spinning(executor.wake)
        if lane is not None:
            lane.start()
        while context.ok() and not finished.done() and not stop.requested:
            executor.spin_once(timeout_sec=0.2)
        deadline = time.monotonic() + drain_timeout_s
        while drained is not None and not stop.requested and not drained():
            if time.monotonic() >= deadline:
                break
            executor.spin_once(timeout_sec=0.01)
    finally:
        stop.spinning(None)
        if lane is not None:
            lane.stop()
        for node in nodes:
            executor.remove_node(node)
        executor.shutdown(timeout_sec=1.0)
    return finished.result() if finished.done() else 0


def pin_process(cpu_affinity: str) -> str:
    """Pin every thread of this process (DDS's receive and event threads included; threads
    started later inherit it) to the CPUs of ``cpu_affinity`` (taskset's list syntax,
    validated by parameter_spec.parse_cpu_list); returns what was done, for the log."""
    import contextlib
    import os

    cpus = parse_cpu_list(cpu_affinity)
    if not cpus:
        return "not pinned"
    os.sched_setaffinity(0, cpus)  # this thread first: what it starts from now on inherits
    pinned: set[str] = set()
    while new := set(os.listdir("/proc/self/task")) - pinned:  # until no thread is new
        for tid in new:
            with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
                os.sched_setaffinity(int(tid), cpus)
        pinned |= new
    return f"pinned to CPU {','.join(map(str, cpus))}"


def locked(lock, callback):
    """``callback`` run while holding ``lock``: a node's subscription, timer and parameter
    callbacks share its state across the lane, the executor and a stepping thread."""

    def run(*args):
        with lock:
            return callback(*args)

    return run


def run_node(make_node, name: str, args: list[str] | None = None) -> int:
    """A node executable's main: init → construct → spin → clean shutdown (ros2/demos style).

    Exit codes: 0 after Ctrl-C or a finished run, 2 for a configuration error (one line on
    stderr: a missing or malformed parameter file, an invalid or unknown parameter, a
    missing or malformed vehicle/damper/excitation file; rig_common.config_errors),
    otherwise the node's ``finished`` Future result (rig_sim: 1 on timeout).
    """
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException

    dds = default_to_localhost()
    argv = sys.argv if args is None else args
    try:
        check_parameter_files(ros_arguments(argv)[1])
    except CONFIG_ERRORS as error:
        return report_config_error(name, error)
    try:
        init_ros(args)
    except Exception as error:  # rcl's RCLError: arguments or a parameter file it rejects
        print(f"{name}: {rcl_error_line(error)}", file=sys.stderr, flush=True)
        return 2
    if STOP_SIGNALS.requested:  # Ctrl-C during the imports or the checks: a clean stop
        rclpy.try_shutdown()
        return 0
    try:
        node = make_node()
    except KeyboardInterrupt:  # Ctrl-C while still starting up
        rclpy.try_shutdown()
        return 0
    except CONFIG_ERRORS as error:  # an invalid parameter or configuration file: say which
        rclpy.try_shutdown()
        return report_config_error(name, error)
    except Exception:
        # Ctrl-C while the node creates its entities: the KeyboardInterrupt can surface
        # as another exception from inside rclpy's C++ (pybind11 converts it)
        if STOP_SIGNALS.requested or not rclpy.ok():
            rclpy.try_shutdown()
            return 0
        raise
    try:
        # which domain and DDS configuration: what an external node must match (README);
        # inside the try: a Ctrl-C during rclpy's first log call (slow) is a clean stop
        node.get_logger().info(f"ROS_DOMAIN_ID {node.context.get_domain_id()}, {dds}")
        return spin_node(node, getattr(node, "finished", None))
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except Exception:
        if STOP_SIGNALS.requested or not rclpy.ok():  # a callback racing the Ctrl-C stop
            return 0
        raise
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
