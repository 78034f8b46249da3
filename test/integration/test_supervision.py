"""rig_bringup --processes supervises its children (issue 15 item 7): a dead child is
reported once, then restarted with back-off or the loop is stopped, and the exit status
says a child failed. Unit tests of the policy on fake processes, and real processes
killed with SIGKILL."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rig_ros.supervision import Supervisor, describe_exit


class FakeProcess:
    def __init__(self) -> None:
        self.returncode: int | None = None
        self.signals: list[int] = []

    def poll(self) -> int | None:
        return self.returncode

    def send_signal(self, sig: int) -> None:
        self.signals.append(sig)
        self.returncode = 0

    def wait(self, timeout=None) -> int:
        return self.returncode

    def kill(self) -> None:
        self.returncode = -9


def _supervisor(policy: str, max_restarts: int = 5):
    now = [0.0]
    started: list[str] = []
    lines: list[str] = []
    made: dict[str, FakeProcess] = {}

    def start(name: str) -> FakeProcess:
        started.append(name)
        made[name] = FakeProcess()
        return made[name]

    sup = Supervisor(
        start,
        ("rig_sim", "damper_ctrl", "current_driver"),
        on_child_exit=policy,
        max_restarts=max_restarts,
        report=lines.append,
        clock=lambda: now[0],
    )
    return sup, now, started, lines, made


def test_describe_exit_names_the_signal():
    assert describe_exit(-9) == "killed by SIGKILL (-9)"
    assert describe_exit(1) == "exited with 1"


def test_stop_policy_reports_once_and_fails():
    sup, now, started, lines, made = _supervisor("stop")
    assert sup.poll() is None
    made["current_driver"].returncode = -9
    for _ in range(10):  # polled ten times a second: still one line
        code = sup.poll()
        now[0] += 0.1
    assert code == 1
    assert lines == ["rig_bringup: current_driver killed by SIGKILL (-9); stopping the loop "
                     "(--on-child-exit stop)"]  # fmt: skip
    sup.stop_all()
    assert made["rig_sim"].signals == [signal.SIGINT]


def test_restart_policy_backs_off_doubling_then_gives_up():
    sup, now, started, lines, made = _supervisor("restart", max_restarts=2)
    restarts_at = []
    for _round in range(3):
        made["current_driver"].returncode = -9
        sup.poll()
        if sup.finished_code is not None:
            break
        before = started.count("current_driver")
        while started.count("current_driver") == before:
            now[0] += 0.25
            sup.poll()
        restarts_at.append(now[0])
    assert restarts_at[1] - restarts_at[0] == pytest.approx(2.0, abs=0.3)  # 1 s, then 2 s
    assert sup.finished_code == 1
    assert sum("killed by SIGKILL" in line for line in lines) == 3  # one line per death
    assert "2 restarts used up" in lines[-1]


def test_rig_sim_finishing_ends_the_loop_with_0_and_its_own_failure_is_not_restarted():
    sup, *_rest, made = _supervisor("restart")
    made["rig_sim"].returncode = 0
    assert sup.poll() == 0
    sup, _now, started, lines, made = _supervisor("restart")
    made["rig_sim"].returncode = 1  # e.g. the lock-step timeout: its verdict on the run
    assert sup.poll() == 1 and started.count("rig_sim") == 1


def test_interrupt_after_a_restarted_failure_still_exits_non_zero():
    sup, now, started, lines, made = _supervisor("restart")
    made["damper_ctrl"].returncode = 1
    sup.poll()
    now[0] += 1.5
    sup.poll()
    assert started.count("damper_ctrl") == 2
    assert sup.interrupted() == 1


# ---------------------------------------------------------------- real processes

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")


def _children(pid: int) -> dict[str, int]:
    """rig_bringup's child processes by node name (read from /proc, by pid)."""
    out = {}
    text = Path(f"/proc/{pid}/task/{pid}/children").read_text()
    for child in text.split():
        # (the wheels' .pth hook re-executes Python: the script is an argument of python)
        cmdline = Path(f"/proc/{child}/cmdline").read_bytes().split(b"\0")[:2]
        for name in {Path(arg.decode()).name for arg in cmdline}:
            if name in ("rig_sim", "damper_ctrl", "current_driver"):
                out[name] = int(child)
    return out


@pytest.fixture
def graph():
    rclpy.init()
    node = rclpy.create_node("supervision_watcher")
    yield node
    node.destroy_node()
    rclpy.try_shutdown()


def _spin_until(node, predicate, timeout_s: float, what: str) -> None:
    from test.ros_peers.loop import STARTUP_CEILING_S

    deadline = time.monotonic() + max(timeout_s, STARTUP_CEILING_S)
    while time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
        if predicate():
            return
    raise AssertionError(f"timed out waiting for {what}")


def _bringup(ros_env, tmp_path, *args: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "rig_ros.bringup", "--processes", "--mode", "realtime", *args],
        env=ros_env,
        stderr=open(tmp_path / "stderr.txt", "w"),  # noqa: SIM115 - closed with the process
        text=True,
    )


def _driver_forces(node):
    from roller_rig_msgs.msg import DamperForce

    forces = []
    node.create_subscription(DamperForce, "/rig/damper_force", forces.append, 100)
    return forces


@pytest.mark.slow
@pytest.mark.parametrize("policy", ["stop", "restart"])
def test_a_child_killed_with_sigkill_is_reported_once_then_stopped_or_restarted(
    policy, tmp_path, ros_env, graph
):
    forces = _driver_forces(graph)
    bringup = _bringup(ros_env, tmp_path, "--on-child-exit", policy)
    try:
        _spin_until(graph, lambda: len(forces) > 50, 60, "the loop's forces")
        children = _children(bringup.pid)
        assert set(children) == {"rig_sim", "damper_ctrl", "current_driver"}, children
        os.kill(children["current_driver"], signal.SIGKILL)
        if policy == "stop":
            code = bringup.wait(timeout=60)
            for pid in children.values():  # every child is gone with it
                assert (
                    not Path(f"/proc/{pid}").exists()
                    or "Z" in Path(f"/proc/{pid}/stat").read_text().split()[2]
                )
        else:
            # the restarted driver answers again: new forces after the ones of the old one
            _spin_until(
                graph,
                lambda: "restarted" in (tmp_path / "stderr.txt").read_text(),
                60,
                "the restart line",
            )
            seen = len(forces)
            _spin_until(graph, lambda: len(forces) > seen + 50, 60, "the restarted driver")
            assert _children(bringup.pid)["current_driver"] != children["current_driver"]
            bringup.send_signal(signal.SIGINT)
            code = bringup.wait(timeout=60)
    finally:
        if bringup.poll() is None:
            bringup.kill()
            bringup.wait()
    stderr = (tmp_path / "stderr.txt").read_text()
    reports = [line for line in stderr.splitlines() if "current_driver killed by SIGKILL" in line]
    assert len(reports) == 1, stderr
    assert ("stopping the loop" in reports[0]) == (policy == "stop")
    assert ("restarting in 1 s" in reports[0]) == (policy == "restart")
    assert code == 1, (code, stderr)
