"""Start the three roller_rig executables as separate OS processes, and watch them.

Used by the integration tests: real processes, real DDS on loopback, the
executables found where ``ros2 run`` looks.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from ament_index_python.packages import get_package_prefix
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors, RigState

from rig_common.resources import config_dir
from rig_loop.composition import node_parameters
from rig_ros.bringup import write_parameter_file

NODES = ("rig_sim", "damper_ctrl", "current_driver")
LIB = Path(get_package_prefix("roller_rig")) / "lib" / "roller_rig"

# Start-up is waited for on a readiness signal, never for a fixed time: a node joins the ROS
# graph only once its kernels are loaded (imported before rclpy.init), and each test then waits
# for the loop's own messages. This ceiling only turns a node that never comes up into a
# failure instead of a hang; it is generous because a loaded 2-core machine has taken > 2 min
# to start three nodes whose kernel cache was empty (setup fills it: scripts/warm_kernels.py).
STARTUP_CEILING_S = float(os.environ.get("RIG_TEST_STARTUP_S", "600"))


def stop_processes(processes: list[subprocess.Popen], timeout_s: float = 30.0) -> list[int]:
    """SIGINT each process still running, then its exit code (killed after ``timeout_s``)."""
    for process in processes:
        if process.poll() is None:
            process.send_signal(signal.SIGINT)
    codes = []
    for process in processes:
        try:
            codes.append(process.wait(timeout=timeout_s))
        except subprocess.TimeoutExpired:
            process.kill()
            codes.append(process.wait())
    return codes


class LoopProcesses:
    """The three nodes as child processes, with per-node parameter overrides."""

    def __init__(
        self,
        workdir: Path,
        env: dict[str, str],
        mode: str = "lockstep",
        overrides: dict[str, dict[str, Any]] | None = None,
    ) -> None:
        overrides = {node: dict(v) for node, v in (overrides or {}).items()}
        # Generous lock-step patience: a sibling process's start-up (JIT cache load) can
        # starve the loop for seconds on 2 cores; test_lockstep_timeout checks the timeout.
        overrides.setdefault("rig_sim", {}).setdefault("lockstep_timeout_s", 30.0)
        # rig_sim waits for its peers from its own start; on a loaded machine they can come
        # up much later (test_lockstep_without_peers checks this timeout itself)
        overrides["rig_sim"].setdefault("startup_timeout_s", STARTUP_CEILING_S)
        self.values = node_parameters(config_dir() / "rig.yaml", mode=mode, extra=overrides)
        self.params_file = write_parameter_file(self.values, workdir / "loop_parameters.yaml")
        self.env = env
        self.processes: dict[str, subprocess.Popen] = {}

    def start(self, *nodes: str, stderr=None) -> None:
        """Start ``nodes`` (default: all three); ``stderr``: a file for their stderr."""
        for node in nodes or NODES:
            self.processes[node] = subprocess.Popen(
                [
                    str(LIB / node),
                    "--ros-args",
                    "-r",
                    "__ns:=/rig",
                    "--params-file",
                    str(self.params_file),
                ],
                env=self.env,
                stderr=stderr,
            )

    def start_loop(self, watcher: Watcher) -> None:
        """Start the loop (lock-step) so that ``watcher`` misses none of its first steps:
        rig_sim alone, then its peers (without which it does not step) only once the
        watcher's subscriptions have matched rig_sim's publishers on their own side.
        rig_sim waits for its subscribers (``state_subscribers``) on the publishers' side
        only; what it sent before the subscriber's side had matched is lost once its
        depth-10 writer has moved on, and a test comparing every step then misses some."""
        self.start("rig_sim")
        watcher.spin_until(
            lambda: self.running("rig_sim") and watcher.matched(),
            STARTUP_CEILING_S,
            "the watcher to match rig_sim's publishers",
        )
        self.start("damper_ctrl", "current_driver")
        self.wait_ready(watcher)

    def wait_ready(self, watcher: Watcher, *nodes: str, namespace: str = "/rig") -> None:
        """Spin ``watcher`` until each of ``nodes`` (default: all started) is in the ROS graph;
        fail at once, with its exit code, if one of their processes ends first."""
        nodes = nodes or tuple(self.processes)
        wanted = {(node, namespace) for node in nodes}
        watcher.spin_until(
            lambda: (
                self.running(*nodes) and wanted <= set(watcher.node.get_node_names_and_namespaces())
            ),
            STARTUP_CEILING_S,
            f"nodes {sorted(nodes)} to start",
        )

    def running(self, *nodes: str) -> bool:
        """True if the processes of ``nodes`` still run; AssertionError naming the exit code
        of one that ended (for start-up waits: a dead node is not merely slow)."""
        for node in nodes:
            code = self.processes[node].poll()
            if code is not None:
                raise AssertionError(f"{node} exited with {code}")
        return True

    def kill(self, node: str) -> None:
        process = self.processes.pop(node)
        process.kill()
        process.wait(timeout=10)

    def wait(self, node: str, timeout_s: float) -> int:
        return self.processes[node].wait(timeout=timeout_s)

    def stop(self) -> dict[str, int]:
        codes = {}
        for process in self.processes.values():
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for node, process in self.processes.items():
            try:
                codes[node] = process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
                codes[node] = process.wait()
                print(f"{node} did not stop on SIGINT within 15 s: killed")
        self.processes.clear()
        return codes


class Watcher:
    """A test-side node keeping what the loop publishes, by step index."""

    def __init__(self) -> None:
        self.node = rclpy.create_node("loop_watcher")
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.states: dict[int, RigState] = {}
        self.forces: list[DamperForce] = []
        self.commands: list[DamperCurrent] = []
        self.sensors: list[RigSensors] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.runs: dict[int, dict[int, RigState]] = {}  # run_id -> step_index -> state
        self._state_sub = self.node.create_subscription(RigState, "/rig/state", self._on_state, qos)
        self.node.create_subscription(DamperForce, "/rig/damper_force", self.forces.append, qos)
        self.node.create_subscription(
            DamperCurrent, "/rig/damper_current_cmd", self.commands.append, qos
        )
        self._sensors_sub = self.node.create_subscription(
            RigSensors, "/rig/sensors", self.sensors.append, qos
        )
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self.diagnostics.append, qos)

    def _on_state(self, state: RigState) -> None:
        self.states[state.step_index] = state
        self.runs.setdefault(state.run_id, {})[state.step_index] = state

    def matched(self) -> bool:
        """Whether this watcher's subscriptions have matched rig_sim's /rig/state and
        /rig/sensors publishers (seen from the subscriptions' side)."""
        return self._state_sub.get_publisher_count() >= 1 and (
            self._sensors_sub.get_publisher_count() >= 1
        )

    def received(self) -> int:
        """How many loop messages (states, forces, commands, sensors) have arrived so far."""
        return len(self.states) + len(self.forces) + len(self.commands) + len(self.sensors)

    def spin_until(
        self, predicate, timeout_s: float, what="condition", *, progress: bool = False
    ) -> None:
        """Spin until ``predicate()`` holds; fail after ``timeout_s``. With ``progress``,
        ``timeout_s`` counts from the last loop message that arrived (a loaded machine slows
        the loop, it does not stop it) and STARTUP_CEILING_S bounds the whole wait. ``what``
        may be a callable, for a failure message that shows the state at the timeout."""
        start = last = time.monotonic()
        seen = self.received()
        while True:
            rclpy.spin_once(self.node, timeout_sec=0.02)
            if predicate():
                return
            now = time.monotonic()
            if progress and self.received() != seen:
                seen, last = self.received(), now
            if now - last > timeout_s or now - start > max(timeout_s, STARTUP_CEILING_S):
                break
        quiet = f" ({now - last:.0f} s without a loop message)" if progress else ""
        what = what() if callable(what) else what
        raise AssertionError(f"timed out after {now - start:.0f} s waiting for {what}{quiet}")

    def latest_status(self, name_prefix: str):
        for array in reversed(self.diagnostics):
            for status in array.status:
                if status.name.startswith(name_prefix):
                    return status
        return None

    @staticmethod
    def values(status) -> dict[str, str]:
        return {kv.key: kv.value for kv in status.values}

    def status_value(self, name_prefix: str, key: str) -> str | None:
        """A key of the newest status whose name starts with ``name_prefix`` (None: none yet)."""
        status = self.latest_status(name_prefix)
        return None if status is None else self.values(status).get(key)

    def close(self) -> None:
        self.node.destroy_node()


def direct_positions(values: dict, n_steps: int) -> np.ndarray:
    """The positions of ``n_steps`` steps of direct (no-ROS) mode with the loop's values."""
    from rig_loop.direct import DirectLoop

    params = {
        node: {k: v for k, v in p.items() if k != "use_sim_time"} for node, p in values.items()
    }
    return np.asarray(DirectLoop(params).run(n_steps).positions)
