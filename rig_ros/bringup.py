"""rig_bringup: start the whole hardware loop, with the launch file's arguments.

    rig_bringup [--params-file FILE] [--mode lockstep|realtime] [--namespace /rig]
                [--vehicle NAME] [--speed-kmh V] [--max-steps N] [--excitation E]
                [--no-rig-sim] [--no-damper-ctrl] [--no-current-driver]
                [--sensors-subscribers N] [--processes] [--on-child-exit stop|restart]

By default the three nodes run in this one process on one executor (what the main
job uses); ``--processes`` starts them as three child processes, as
launch/rig.launch.py does, supervises them (rig_ros/supervision.py: a dead child is
reported once, then the loop stops or the child is restarted with back-off) and stops
them all cleanly on Ctrl-C or when rig_sim ends. The choices mirror the launch file:
same parameter file (config/rig.yaml), same overrides (mode to rig_sim and
current_driver, vehicle and excitation to rig_sim), use_sim_time on damper_ctrl and
current_driver, the same ``--no-<node>`` switches (``start_<node>:=false``) that leave
a node out for a hardware-in-the-loop substitute (docs/hil.md).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from damper_ctrl.nodes.controller_node import DamperCtrlNode
from damper_ctrl.nodes.driver_node import CurrentDriverNode
from rig_common.config_errors import CONFIG_ERRORS, report
from rig_common.parameter_spec import CPU_AFFINITY, DEFAULT_NAMESPACE, node_section, parse_cpu_list
from rig_common.resources import config_dir
from rig_loop.composition import (
    NODES,
    START_ORDER,
    STARTUP_EXCITATION,
    check_parameters,
    node_parameters,
    sensors_subscribers,
)
from rig_ros.supervision import Supervisor
from rig_ros_common import ros_support as ros
from rig_ros_common.ros_support import default_to_localhost
from rig_sim.node import RigSimNode


def run_in_process(
    values: dict[str, dict[str, Any]],
    namespace: str,
    context=None,
    extra_nodes: tuple = (),
    drained=None,
    drain_timeout_s: float = 10.0,
    started: tuple[str, ...] = NODES,
) -> int:
    """Spin the ``started`` nodes (and ``extra_nodes``, e.g. a recorder) on one executor (and
    one subscription lane, ros_support.spin_nodes) until rig_sim finishes, then until
    ``drained()`` is true (at most ``drain_timeout_s``); returns rig_sim's exit code. Without
    rig_sim (a substitute rig) they spin until Ctrl-C."""
    from rclpy.parameter import Parameter

    pinned = {
        node: parse_cpu_list(CPU_AFFINITY.validate(v["cpu_affinity"]))
        for node, v in values.items()
        if node in started and v.get("cpu_affinity") not in (None, "")
    }
    if len(set(pinned.values())) > 1:
        raise ValueError(
            f"cpu_affinity differs between nodes that share one process ({pinned}); "
            "one node's pins the whole process: give them the same CPUs, set it on one "
            "node only, or run them as --processes"
        )

    def overrides(node: str) -> list[Parameter]:
        return [Parameter(name, value=value) for name, value in values[node].items()]

    options = {"namespace": namespace, "context": context}
    classes = {
        "current_driver": CurrentDriverNode,
        "damper_ctrl": DamperCtrlNode,
        "rig_sim": RigSimNode,
    }
    nodes = [
        classes[name](parameter_overrides=overrides(name), **options)
        for name in START_ORDER
        if name in started
    ]
    rig = nodes[-1] if "rig_sim" in started else None
    try:
        return ros.spin_nodes(
            [*nodes, *extra_nodes],
            nodes[0].context,
            rig.finished if rig else None,
            drained=drained,
            drain_timeout_s=drain_timeout_s,
        )
    finally:
        for node in nodes:
            node.destroy_node()


def write_parameter_file(values: dict[str, dict[str, Any]], path: Path) -> Path:
    import yaml

    path.write_text(
        yaml.safe_dump(
            {f"/**/{node}": {"ros__parameters": params} for node, params in values.items()}
        )
    )
    return path


def run_processes(
    values: dict[str, dict[str, Any]],
    namespace: str,
    workdir: Path,
    started: tuple[str, ...] = NODES,
    on_child_exit: str = "stop",
    max_restarts: int = 5,
) -> int:
    """Start the ``started`` executables (where ros2 run finds them), supervise them
    (rig_ros/supervision.py), stop them cleanly; the exit status is non-zero once a
    child failed."""
    from ament_index_python.packages import get_package_prefix

    lib = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig"
    params = write_parameter_file(values, workdir / "rig_bringup_parameters.yaml")
    args = ["--ros-args", "-r", f"__ns:={namespace}", "--params-file", str(params)]

    def start(node: str) -> subprocess.Popen:
        # own process group: a terminal's Ctrl-C reaches rig_bringup alone, which then stops
        # the children in order (a child ending on its own is then always a failure)
        return subprocess.Popen([str(lib / node), *args], process_group=0)

    def report(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    supervisor = Supervisor(
        start,
        tuple(node for node in NODES if node in started),
        on_child_exit=on_child_exit,
        max_restarts=max_restarts,
        report=report,
    )

    def on_sigterm(*_):
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_sigterm)
    code = None
    try:
        while code is None:
            code = supervisor.poll()
            if code is None:
                time.sleep(0.1)
    except KeyboardInterrupt:
        code = supervisor.interrupted()
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not cut the stop
        supervisor.stop_all()
        signal.signal(signal.SIGTERM, previous)
    return code


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="rig_bringup", description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--params-file",
        default=str(config_dir() / "rig.yaml"),
        help="ROS 2 parameter file for the three nodes (default config/rig.yaml)",
    )
    parser.add_argument("--mode", choices=("lockstep", "realtime"), help="loop timing")
    parser.add_argument(
        "--namespace", default=DEFAULT_NAMESPACE, help="namespace of the loop topics (default /rig)"
    )
    parser.add_argument("--vehicle", help="vehicle name (config/vehicles/) or YAML file")
    parser.add_argument("--speed-kmh", type=float, help="roller speed [km/h]")
    parser.add_argument("--max-steps", type=int, help="stop after N steps (default: run on)")
    parser.add_argument(
        "--excitation",
        default=STARTUP_EXCITATION,
        help=f"roller excitation for rig_sim (default {STARTUP_EXCITATION}, a small "
        "sinusoid so the signals move; 'none' for a still rig; config/excitation/ name, "
        "YAML file or inline mapping)",
    )
    for node in NODES:
        parser.add_argument(
            f"--no-{node.replace('_', '-')}",
            dest=f"start_{node}",
            action="store_false",
            help=f"leave {node} out: a substitute takes its place (docs/hil.md)",
        )
    parser.add_argument(
        "--sensors-subscribers",
        type=int,
        help="lock-step: /rig/sensors readers rig_sim waits for (default: the started "
        "readers plus one substitute per left-out reader; e.g. 1 for a substitute driver "
        "that measures its strokes itself)",
    )
    parser.add_argument(
        "--processes", action="store_true", help="child processes instead of one process"
    )
    parser.add_argument(
        "--on-child-exit",
        choices=("stop", "restart"),
        default="stop",
        help="--processes: when a child dies, stop the loop (default) or restart it with "
        "back-off (1 s, doubling, at most 30 s)",
    )
    parser.add_argument(
        "--max-restarts", type=int, default=5, help="restarts per child before stopping"
    )
    args = parser.parse_args(argv)
    started = tuple(node for node in NODES if getattr(args, f"start_{node}"))
    if not started:
        print("rig_bringup: every node left out (--no-...): nothing to start", file=sys.stderr)
        return 2

    extra: dict[str, dict[str, Any]] = {"rig_sim": {}}
    if args.sensors_subscribers is not None:
        extra["rig_sim"]["sensors_subscribers"] = args.sensors_subscribers
    elif started != NODES:
        extra["rig_sim"]["sensors_subscribers"] = sensors_subscribers(started)
    if args.speed_kmh is not None:
        extra["rig_sim"]["speed_kmh"] = args.speed_kmh
    if args.max_steps is not None:
        extra["rig_sim"]["max_steps"] = args.max_steps
    try:
        from_file = {node: node_section(args.params_file, node) for node in NODES}
        check_parameters(from_file, args.params_file)
        values = node_parameters(
            args.params_file, args.mode, args.vehicle, extra, excitation=args.excitation
        )
        check_parameters(values)  # with --mode, --vehicle, --excitation, --speed-kmh, ...
    except CONFIG_ERRORS as error:
        return report("rig_bringup", error)

    default_to_localhost()
    if args.processes:
        import tempfile

        with tempfile.TemporaryDirectory(prefix="rig_bringup_") as workdir:
            return run_processes(
                values,
                args.namespace,
                Path(workdir),
                started,
                on_child_exit=args.on_child_exit,
                max_restarts=args.max_restarts,
            )

    import rclpy
    from rclpy.executors import ExternalShutdownException

    ros.init_ros()  # Ctrl-C ends the spin between callbacks (ros_support.StopSignals)
    try:
        return run_in_process(values, args.namespace, started=started)
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    except CONFIG_ERRORS as error:  # e.g. --speed-kmh out of range, a bad --vehicle file
        return report("rig_bringup", error)
    finally:
        rclpy.try_shutdown()


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
