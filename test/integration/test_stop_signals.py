"""Ctrl-C and SIGTERM end a spinning node between callbacks (ros_support.StopSignals).

With rclpy's own signal handler, the KeyboardInterrupt lands wherever the main thread
is: on rclpy's executor that is often inside a take, where pybind11 turns it into
``RuntimeError: Unable to convert call argument`` (damper_ctrl exited 1 under load).
Here a child process spins a subscription that a second thread floods, so the main
thread is nearly always inside a take when the signal comes; spin_nodes must return 0.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import textwrap
import time

import pytest

pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")

CHILD = textwrap.dedent(
    """
    import os, sys, threading
    from std_msgs.msg import String
    from rig_ros_common.ros_support import LOOP_QOS, init_ros, spin_nodes
    import rclpy

    init_ros()
    node = rclpy.create_node("stop_signal_probe")
    received = []
    node.create_subscription(String, "flood", received.append, LOOP_QOS)
    publisher = node.create_publisher(String, "flood", LOOP_QOS)
    ready, spun = threading.Event(), threading.Event()

    def flood():  # until the spin has ended: then the node is destroyed
        message = String(data="x" * 64)
        while not spun.is_set():
            publisher.publish(message)
            if len(received) > 200:
                ready.set()

    flooder = threading.Thread(target=flood, daemon=True)
    flooder.start()
    announce = lambda: ready.wait() and print("flooded", flush=True)  # noqa: E731
    threading.Thread(target=announce, daemon=True).start()
    code = spin_nodes([node], node.context)
    print(f"spin returned {code} after {len(received)} messages", flush=True)
    spun.set()
    flooder.join()
    node.destroy_node()
    rclpy.try_shutdown()
    """
)


@pytest.mark.parametrize("executor", ["rclpy", "lane"])
@pytest.mark.parametrize("signal_number", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_ends_the_spin_cleanly(ros_env, executor, signal_number):
    env = {**ros_env, "RIG_EXECUTOR": executor}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert child.stdout.readline().strip() == "flooded", child.stderr.read()
        child.send_signal(signal_number)
        out, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 0, err
    assert out.startswith("spin returned 0"), (out, err)
    assert "Traceback" not in err, err


@pytest.mark.parametrize("executable", ["rig_sim", "damper_ctrl", "current_driver"])
def test_a_signal_during_start_up_stops_the_node_cleanly(ros_env, executable):
    """Ctrl-C while the node still imports (its kernels, SciPy, rclpy: seconds): exit 0
    and no traceback; before the fix the KeyboardInterrupt surfaced inside an import
    (a traceback), or was swallowed there and the node ran on."""
    from test.ros_peers.loop import LIB

    child = subprocess.Popen(
        [str(LIB / executable)], env=ros_env, stderr=subprocess.PIPE, text=True
    )
    try:
        _wait_for_stop_handler(child.pid)  # then the node's imports begin: seconds
        assert not _kernels_loaded(child.pid), "the stop handler came only after the imports"
        child.send_signal(signal.SIGINT)
        _, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 0, err
    assert "Traceback" not in err, err


def _wait_for_stop_handler(pid: int, timeout_s: float = 60.0) -> None:
    """Until the process catches SIGTERM (/proc status SigCgt): Python's default does
    not, rig_common.stop_signals does; the node's imports follow at once."""
    bit = 1 << (signal.SIGTERM - 1)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with open(f"/proc/{pid}/status") as status:
            caught = next(line for line in status if line.startswith("SigCgt:"))
        if int(caught.split()[1], 16) & bit:
            return
        time.sleep(0.005)
    raise AssertionError(f"process {pid} installed no SIGTERM handler in {timeout_s} s")


def _kernels_loaded(pid: int) -> bool:
    """Whether the process has mapped llvmlite (numba's compiler, loaded by the node's
    kernel imports): a handler installed before the imports finds it not yet there."""
    with open(f"/proc/{pid}/maps") as maps:
        return "llvmlite" in maps.read()
