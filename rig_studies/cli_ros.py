"""rigctl topics / echo / hz / record: topic inspection without the ros2 command line,
built on rclpy's graph API (DESIGN.md §8). Each joins the graph as a short-lived node.
rigctl hil-check: a substitute node against the contract of docs/hil.md.
"""

from __future__ import annotations

import argparse
import importlib
import signal
import sys
import time


def _message_class(type_name: str):
    """'pkg/msg/Type' → the Python class."""
    package, _, name = type_name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _node(name: str):
    import rclpy

    from rig_studies.ros_support import default_to_localhost

    default_to_localhost()
    rclpy.init()
    return rclpy.create_node(name)


def _close(node) -> None:
    import rclpy

    node.destroy_node()
    rclpy.try_shutdown()


def _discover(node, wait_s: float) -> dict[str, list[str]]:
    import rclpy

    deadline = time.monotonic() + wait_s
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return dict(node.get_topic_names_and_types())


def _topic_type(node, topic: str, wait_s: float) -> str:
    import rclpy

    deadline = time.monotonic() + wait_s
    while True:
        types = dict(node.get_topic_names_and_types()).get(topic)
        if types:
            return types[0]
        if time.monotonic() > deadline:
            raise SystemExit(f"rigctl: no publisher of {topic} found within {wait_s} s")
        rclpy.spin_once(node, timeout_sec=0.05)


def format_message(msg, indent: str = "") -> str:
    """Field-by-field text of a message, like ``ros2 topic echo``."""
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if hasattr(value, "get_fields_and_field_types"):
            lines.append(f"{indent}{field}:")
            lines.append(format_message(value, indent + "  "))
        elif isinstance(value, (list, tuple)) or hasattr(value, "tolist"):
            items = value.tolist() if hasattr(value, "tolist") else list(value)
            if items and hasattr(items[0], "get_fields_and_field_types"):
                lines.append(f"{indent}{field}:")
                for item in items:
                    lines.append(f"{indent}- ")
                    lines.append(format_message(item, indent + "  "))
            else:
                lines.append(f"{indent}{field}: {items}")
        else:
            lines.append(
                f"{indent}{field}: {value!r}"
                if isinstance(value, bytes)
                else f"{indent}{field}: {value}"
            )
    return "\n".join(lines)


def _qos():
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


def cmd_topics(args: argparse.Namespace) -> int:
    node = _node("rigctl_topics")
    try:
        for topic, types in sorted(_discover(node, args.wait).items()):
            print(f"{topic} [{', '.join(types)}]")
    finally:
        _close(node)
    return 0


def cmd_echo(args: argparse.Namespace) -> int:
    import rclpy

    node = _node("rigctl_echo")
    received = [0]
    try:
        msg_class = _message_class(_topic_type(node, args.topic, args.wait))

        def show(msg) -> None:
            received[0] += 1
            print(format_message(msg))
            print("---", flush=True)

        node.create_subscription(msg_class, args.topic, show, _qos())
        while rclpy.ok() and (not args.count or received[0] < args.count):
            rclpy.spin_once(node, timeout_sec=0.1)
    except KeyboardInterrupt:
        pass
    finally:
        _close(node)
    return 0


def cmd_hz(args: argparse.Namespace) -> int:
    import rclpy

    node = _node("rigctl_hz")
    stamps: list[float] = []
    try:
        msg_class = _message_class(_topic_type(node, args.topic, args.wait))
        node.create_subscription(
            msg_class, args.topic, lambda _msg: stamps.append(time.monotonic()), _qos()
        )
        first_deadline = time.monotonic() + args.wait
        while rclpy.ok() and not stamps and time.monotonic() < first_deadline:
            rclpy.spin_once(node, timeout_sec=0.05)  # the window starts at the first message
        end = time.monotonic() + args.duration
        next_report = time.monotonic() + args.window
        while rclpy.ok() and time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.01)
            if time.monotonic() >= next_report:
                next_report += args.window
                print(_rate_line(stamps), flush=True)
        print(_rate_line(stamps), flush=True)
    except KeyboardInterrupt:
        pass
    finally:
        _close(node)
    return 0


def _rate_line(stamps: list[float]) -> str:
    if len(stamps) < 2:
        return f"average rate: n/a ({len(stamps)} messages)"
    import numpy as np

    periods = np.diff(stamps)
    return (
        f"average rate: {1.0 / periods.mean():.3f} Hz  min: {periods.min() * 1e3:.3f} ms  "
        f"max: {periods.max() * 1e3:.3f} ms  std dev: {periods.std() * 1e3:.3f} ms  "
        f"window: {len(stamps)}"
    )


DEFAULT_RECORD_TOPICS = (
    "/rig/sensors",
    "/rig/state",
    "/rig/damper_current_cmd",
    "/rig/damper_force",
    "/clock",
    "/diagnostics",
)


def cmd_record(args: argparse.Namespace) -> int:
    import rclpy

    from rig_studies.mcap_io import RosMcapWriter

    node = _node("rigctl_record")
    topics = args.topics or list(DEFAULT_RECORD_TOPICS)
    writer = RosMcapWriter(args.file)
    stop = [False]
    signal.signal(signal.SIGTERM, lambda *_: stop.__setitem__(0, True))
    try:
        pending = set(topics)
        deadline = time.monotonic() + args.wait
        end = None  # --duration counts from the first recorded message
        give_up = time.monotonic() + args.wait + args.duration  # ...if one comes at all
        while rclpy.ok() and not stop[0] and (end is None or time.monotonic() < end):
            if end is None and args.duration:
                if any(writer.counts.values()):
                    end = time.monotonic() + args.duration
                elif time.monotonic() > give_up:
                    break
            if pending:
                known = dict(node.get_topic_names_and_types())
                for topic in sorted(pending & set(known)):
                    # Subscribed once published (a name may come from a subscriber alone):
                    # the publishers' QoS and type hash go into the channel's metadata as
                    # rosbag2 records them (ros2 bag play offers that QoS again).
                    offers = node.get_publishers_info_by_topic(topic)
                    if not offers:
                        continue
                    writer.offer(
                        topic, [info.qos_profile for info in offers], str(offers[0].topic_type_hash)
                    )
                    node.create_subscription(
                        _message_class(known[topic][0]),
                        topic,
                        lambda msg, topic=topic: writer.write(topic, msg),
                        _qos(),
                    )
                    pending.discard(topic)
                    print(f"recording {topic} [{known[topic][0]}]", flush=True)
                if pending and time.monotonic() > deadline and not args.quiet:
                    print(
                        f"rigctl record: not (yet) published: {', '.join(sorted(pending))}",
                        file=sys.stderr,
                    )
                    deadline = float("inf")
            rclpy.spin_once(node, timeout_sec=0.02)
    except KeyboardInterrupt:
        pass
    finally:
        writer.close()
        _close(node)
    for topic, count in sorted(writer.counts.items()):
        print(f"{topic}: {count} messages")
    print(f"wrote {args.file}")
    return 0


def cmd_hil_check(args: argparse.Namespace) -> int:
    """Start the project's part of the loop around the user's node, judge it, write the
    report (rig_studies/hil_check_ros.py, verdicts in rig_studies/hil_check.py)."""
    import tempfile
    from pathlib import Path

    from rig_studies import hil_check
    from rig_studies.ros_support import default_to_localhost

    user_cmd = list(args.user_cmd)
    if user_cmd[:1] == ["--"]:
        user_cmd = user_cmd[1:]
    if args.steps < 1:
        print(f"rigctl hil-check: --steps = {args.steps}: must be at least 1", file=sys.stderr)
        return 2
    default_to_localhost()
    from rig_studies import hil_check_ros

    report = args.report or f"hil_check_{args.replace}_{args.mode}.md"
    with tempfile.TemporaryDirectory(prefix="hil_check_") as workdir:
        settings = hil_check_ros.Settings(
            replace=args.replace,
            mode=args.mode,
            steps=args.steps,
            user_cmd=user_cmd,
            params_file=args.params_file or "",
            namespace=args.namespace,
            control_period_s=args.control_period_s,
            lockstep_timeout_s=args.lockstep_timeout_s,
            startup_timeout_s=args.startup_timeout_s,
            failsafe_wait_s=args.failsafe_wait_s,
            max_late_fraction=args.max_late_fraction,
            workdir=Path(workdir),
        )
        findings, facts = hil_check_ros.run(settings)
    title = f"hil-check: {args.replace} replaced, {args.mode}"
    Path(report).write_text(hil_check.markdown_report(title, facts, findings))
    mark = {True: "PASS", False: "FAIL", None: "skip"}
    for finding in findings:
        print(f"{mark[finding.passed]:4}  {finding.check}: {finding.detail}")
    code = hil_check.verdict(findings)
    print(f"{'FAIL' if code else 'PASS'}: report in {report}")
    return code


def register(subparsers) -> None:
    hil = subparsers.add_parser(
        "hil-check",
        help="check a substitute node against the HIL contract (docs/hil.md)",
        description="Start the remaining project nodes, run the loop with the user's node "
        "in place of --replace, report handshake, latency, values, QoS and fail-safes; "
        "exit 1 on a violation. With -- USER_CMD the user's node is started (and stopped "
        "for the fail-safe tests); without, the check waits for it.",
    )
    hil.add_argument(
        "--replace", required=True, choices=("damper_ctrl", "current_driver", "rig_sim")
    )
    hil.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep")
    hil.add_argument("--steps", type=int, default=2000, help="answered steps to judge")
    hil.add_argument(
        "--params-file", help="parameters of the project nodes (default config/rig.yaml)"
    )
    hil.add_argument("--namespace", default="/rig")
    hil.add_argument(
        "--control-period-s", type=float, help="control period of the project nodes [s]"
    )
    hil.add_argument(
        "--lockstep-timeout-s", type=float, default=5.0, help="rig_sim's wait for an answer [s]"
    )
    hil.add_argument(
        "--startup-timeout-s",
        type=float,
        default=60.0,
        help="rig_sim's wait for the first answer once the loop is up [s]",
    )
    hil.add_argument(
        "--failsafe-wait-s",
        type=float,
        default=15.0,
        help="how long a fail-safe may take to show after a node stops [s, wall]",
    )
    hil.add_argument(
        "--max-late-fraction",
        type=float,
        default=0.5,
        help="real time: answers later than one control period allowed (fraction)",
    )
    hil.add_argument("--report", help="markdown report (default hil_check_<replace>_<mode>.md)")
    hil.add_argument("user_cmd", nargs=argparse.REMAINDER, help="-- USER_CMD ...: the user's node")
    hil.set_defaults(func=cmd_hil_check)

    topics = subparsers.add_parser("topics", help="list topics and their types")
    topics.add_argument("--wait", type=float, default=2.0, help="discovery time [s]")
    topics.add_argument("--types", action="store_true", help="(types are always shown)")
    topics.set_defaults(func=cmd_topics)

    echo = subparsers.add_parser("echo", help="print messages of a topic field by field")
    echo.add_argument("topic")
    echo.add_argument("-n", "--count", type=int, default=0, help="stop after N messages")
    echo.add_argument("--wait", type=float, default=10.0, help="wait for a publisher [s]")
    echo.set_defaults(func=cmd_echo)

    hz = subparsers.add_parser("hz", help="message rate of a topic (wall clock)")
    hz.add_argument("topic")
    hz.add_argument("--window", type=float, default=1.0, help="report every N seconds")
    hz.add_argument("--duration", type=float, default=float("inf"), help="stop after [s]")
    hz.add_argument("--wait", type=float, default=10.0, help="wait for a publisher [s]")
    hz.set_defaults(func=cmd_hz)

    record = subparsers.add_parser(
        "record",
        help="record topics to an MCAP file (rosbag2 compatible, full message definitions)",
    )
    record.add_argument("file")
    record.add_argument("topics", nargs="*", help=f"default: {' '.join(DEFAULT_RECORD_TOPICS)}")
    record.add_argument("--duration", type=float, default=0.0, help="stop after [s] (0: Ctrl-C)")
    record.add_argument(
        "--wait", type=float, default=5.0, help="warn about missing topics after [s]"
    )
    record.add_argument("--quiet", action="store_true")
    record.set_defaults(func=cmd_record)
