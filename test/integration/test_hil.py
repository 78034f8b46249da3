"""Substitutes in the loop (issue 16): the examples/ nodes take the place of each project
node, in lock-step and real time, checked by ``rigctl hil-check`` (real processes, real
DDS); deliberately broken controllers fail it with the right reason."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")

from test.ros_peers.loop import STARTUP_CEILING_S  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = {
    "damper_ctrl": REPO / "examples" / "hil_controller.py",
    "current_driver": REPO / "examples" / "hil_driver.py",
    "rig_sim": REPO / "examples" / "hil_rig.py",
}
# Real time at 500 Hz: the Python examples, the monitor (which takes every loop topic in
# Python) and two project nodes share 2 cores; 1 kHz is a rig PC's job.
REALTIME_PERIOD_S = 0.002


def _hil_check(tmp_path, env, replace, mode, user_cmd, steps=300, extra=()) -> tuple:
    report = tmp_path / f"{replace}_{mode}.md"
    args = ["--replace", replace, "--mode", mode, "--steps", str(steps), "--report", str(report)]
    if mode == "realtime":
        # latency is reported, not judged, here: on the shared 2-core VM the Python examples
        # answer 30-80 % of the 2 ms periods late (the verdict: test_hil_check.py)
        args += ["--control-period-s", str(REALTIME_PERIOD_S), "--max-late-fraction", "1.0"]
    done = subprocess.run(
        [sys.executable, "-m", "rig_cli.main", "hil-check", *args, *extra, "--", *user_cmd],
        env=env,
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=STARTUP_CEILING_S + 300,
    )
    return done, report.read_text() if report.exists() else ""


def _example_cmd(replace: str, mode: str) -> list[str]:
    cmd = [sys.executable, str(EXAMPLE[replace]), "--ros-args", "-p", f"mode:={mode}"]
    if mode == "realtime":
        cmd += ["-p", f"control_period_s:={REALTIME_PERIOD_S}"]
    return cmd


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["lockstep", "realtime"])
@pytest.mark.parametrize("replace", ["damper_ctrl", "current_driver", "rig_sim"])
def test_each_example_passes_hil_check_in_place_of_its_node(tmp_path, ros_env, replace, mode):
    done, report = _hil_check(tmp_path, ros_env, replace, mode, _example_cmd(replace, mode))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "**PASS**" in report
    for check in ("run_id", "step index", "qos", "project fail-safe"):
        assert f"| {check} | PASS |" in report, report
    if replace != "damper_ctrl" and mode == "realtime":
        assert "| user fail-safe | PASS |" in report, report  # watchdog / off-state force


@pytest.mark.slow
@pytest.mark.parametrize(
    ("fault", "check", "words"),
    [
        ("wrong_index", "step index", "controller answered step 0 to sensors of step 1"),
        ("nan", "values", "controller, step 5: current [nan"),
        ("silent", "handshake", "controller silent"),
    ],
)
def test_a_broken_controller_fails_hil_check_with_the_reason(
    tmp_path, ros_env, fault, check, words
):
    cmd = [sys.executable, "-m", "test.ros_peers.faulty_controller", fault]
    # (rig_sim's first answer may take --startup-timeout-s: the silent one waits it out)
    done, report = _hil_check(
        tmp_path, ros_env, "damper_ctrl", "lockstep", cmd, extra=("--startup-timeout-s", "20")
    )
    assert done.returncode == 1, done.stdout + done.stderr
    line = next((row for row in report.splitlines() if row.startswith(f"| {check} |")), "")
    assert "| FAIL |" in line and words in line, report


def test_hil_check_refuses_bad_input_with_one_line(ros_env):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "rig_cli.main",
            "hil-check",
            "--replace",
            "damper_ctrl",
            "--steps",
            "0",
        ],  # fmt: skip
        env=ros_env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "rigctl hil-check: --steps = 0: must be at least 1"
    ]
