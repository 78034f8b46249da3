"""rigctl topics / echo / hz / record: topic inspection without the ros2 command line,
built on rclpy's graph API (DESIGN.md §8). Each joins the graph as a short-lived node.
rigctl hil-check: a substitute node against the contract of docs/hil.md.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time


def _message_class(type_name: str):
    """'pkg/msg/Type' → the Python class."""
    package, _, name = type_name.replace("/msg/", "/").partition("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _node(name: str):
    import rclpy

    from rig_ros_common.ros_support import default_to_localhost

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
    """rigctl record (docs/recording.md); with --recover, rewrite a damaged file instead."""
    if args.recover:
        return _recover(args)
    if not args.file:
        print("rigctl record: FILE: missing (the MCAP file to write)", file=sys.stderr)
        return 2
    if args.output:
        print("rigctl record: -o/--output: only with --recover", file=sys.stderr)
        return 2
    for flag, value in (("--checkpoint-interval", args.checkpoint_interval),):
        if not 0.01 <= value <= 1.0:
            print(f"rigctl record: {flag} = {value}: must be in [0.01, 1.0] s", file=sys.stderr)
            return 2
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from rig_ros.recorder import RecorderNode, RecorderOptions
    from rig_ros_common.ros_support import default_to_localhost, init_ros, spin_nodes

    default_to_localhost()
    init_ros()  # SIGINT and SIGTERM end the spin; the file is closed in order either way
    options = RecorderOptions(
        topics=args.topics or list(DEFAULT_RECORD_TOPICS),
        duration_s=args.duration,
        wait_s=args.wait,
        checkpoint_interval_s=args.checkpoint_interval,
        lockstep=args.lockstep,
        quiet=args.quiet,
    )

    def log(line: str) -> None:
        stream = sys.stderr if line.startswith("rigctl record:") else sys.stdout
        print(line, file=stream, flush=True)

    try:
        node = RecorderNode(args.file, options, log=log, namespace=args.namespace)
    except OSError as error:
        rclpy.try_shutdown()
        print(f"rigctl record: {args.file}: {error.strerror}", file=sys.stderr)
        return 2
    try:
        spin_nodes([node], node.context, node.finished)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        line = node.close()
        counts = dict(node.writer.counts)
        node.destroy_node()
        rclpy.try_shutdown()
    for topic, count in sorted(counts.items()):
        print(f"{topic}: {count} messages")
    print(f"rigctl record: {line}", flush=True)
    print(f"wrote {args.file}")
    return 0


def _recover(args: argparse.Namespace) -> int:
    from pathlib import Path

    from rig_ros.mcap_io import recover_mcap

    source = Path(args.recover)
    if args.file or args.topics:
        print("rigctl record --recover: takes no FILE or topics (use -o OUT)", file=sys.stderr)
        return 2
    if not source.is_file():
        print(f"rigctl record --recover: {source}: no such file", file=sys.stderr)
        return 2
    target = Path(args.output) if args.output else source.with_suffix(".recovered.mcap")
    try:
        report = recover_mcap(source, target)
    except (OSError, ValueError) as error:
        print(f"rigctl record --recover: {error}", file=sys.stderr)
        return 2
    print(report.line(source, target))
    print(f"rigctl record: {report.tally.summary_line()}")
    return 0


def cmd_hil_check(args: argparse.Namespace) -> int:
    """Start the project's part of the loop around the user's node, judge it, write the
    report (rig_ros/hil_check_ros.py, verdicts in rig_ros/hil_check.py)."""
    import tempfile
    from pathlib import Path

    from rig_ros import hil_check
    from rig_ros_common.ros_support import default_to_localhost

    user_cmd = list(args.user_cmd)
    if user_cmd[:1] == ["--"]:
        user_cmd = user_cmd[1:]
    if args.steps < 1:
        print(f"rigctl hil-check: --steps = {args.steps}: must be at least 1", file=sys.stderr)
        return 2
    default_to_localhost()
    from rig_ros import hil_check_ros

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
    record.description = (
        "Record topics to MCAP, counting every dropped step (docs/recording.md). In "
        "lock-step, give --lockstep and start rig_sim with recorders:=1 and one more "
        "sensors_subscribers (-p recorders:=1 -p sensors_subscribers:=3 "
        "-p state_subscribers:=1) and it never runs ahead of the file. The file is complete "
        "on disk at every checkpoint: after a SIGKILL it opens as it is; --recover rewrites "
        "a file some other writer left truncated."
    )
    record.add_argument("file", nargs="?", help="the MCAP file to write")
    record.add_argument("topics", nargs="*", help=f"default: {' '.join(DEFAULT_RECORD_TOPICS)}")
    record.add_argument("--duration", type=float, default=0.0, help="stop after [s] (0: Ctrl-C)")
    record.add_argument(
        "--wait", type=float, default=5.0, help="warn about missing topics after [s]"
    )
    record.add_argument(
        "--namespace",
        default="/rig",
        help="the rig's namespace: recorder_progress goes there (default /rig)",
    )
    record.add_argument(
        "--lockstep",
        action="store_true",
        help="join the lock-step handshake: acknowledge steps on recorder_progress, so a "
        "rig_sim started with -p recorders:=1 -p sensors_subscribers:=3 waits for this "
        "recorder and no step is lost",
    )
    record.add_argument(
        "--checkpoint-interval",
        type=float,
        default=0.5,
        metavar="S",
        help="write the file (chunk + summary + footer) at least every S s of wall time: "
        "what a SIGKILL can lose (default 0.5)",
    )
    record.add_argument(
        "--recover",
        metavar="DAMAGED",
        help="rewrite the intact part of a truncated MCAP file as a valid one, then exit",
    )
    record.add_argument(
        "-o", "--output", help="with --recover: the file to write (default DAMAGED.recovered.mcap)"
    )
    record.add_argument("--quiet", action="store_true")
    record.set_defaults(func=cmd_record)
