"""Soak: the three-node loop in real time for half an hour, memory sampled (issue 15).

rig_sim, damper_ctrl and current_driver run as separate processes over real DDS, in
real time at 1 kHz, for ``RIG_SOAK_MINUTES`` simulated minutes (default 30; rig_sim stops
itself after that many steps). Every ``SAMPLE_S`` seconds each process's resident set
(``VmRSS`` of /proc/PID/status, what ``ps`` and ``top`` show) is written to a CSV
(``RIG_SOAK_CSV``, default ``soak_rss.csv`` in the test's tmp dir), and the test asserts
a plateau per process:

* after start-up (sample at ``WARM_S``) RSS grows by less than ``AFTER_WARMUP_MB``: the
  buffers are allocated when the loop starts; issue 15's 600 000-entry deques of Python
  floats would add ~60 MB here before they saturate at ten minutes;
* over the second half, the least-squares line through the samples rises by less than
  ``SECOND_HALF_MB``: at 1 kHz that is under 1.2 bytes per step over 15 minutes, so a
  leak of one small object per step (≥ 24 bytes: 21 MB in 15 minutes) cannot pass, while
  allocator noise does (measured on 2 loaded cores, 30 simulated minutes: growth after
  start-up <= 0.18 MB, second-half rise <= 0.09 MB per process; with the old deques,
  rig_sim grew 63 MB after start-up and rose 31 MB in the second half of a 12-minute run).

Marked ``soak``: not part of the default or the slow stage; ``--run-soak -m soak`` runs
it (scripts/run_tests.sh with RIG_TEST_SOAK=1, which .ci/run sets under CI).
"""

from __future__ import annotations

import csv
import os
import time
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy", reason="needs the sourced workspace (./rig test)")
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402

from test.ros_peers.loop import NODES, STARTUP_CEILING_S, LoopProcesses  # noqa: E402

pytestmark = pytest.mark.soak

MINUTES = float(os.environ.get("RIG_SOAK_MINUTES", "30"))
SAMPLE_S = 10.0
WARM_S = 60.0
AFTER_WARMUP_MB = 5.0
SECOND_HALF_MB = 1.0
PERIOD_S = 0.001  # config/rig.yaml: every node at 1 kHz


def rss_kb(pid: int) -> int:
    """Resident set size of process ``pid`` in kB (VmRSS, /proc/PID/status, proc(5))."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise AssertionError(f"no VmRSS for pid {pid}")


class LoopDiagnostics:
    """The newest ``rig_sim: loop`` diagnostics values; /diagnostics only (1 Hz), so the
    test process adds no 1 kHz traffic of its own to the loop it measures."""

    def __init__(self) -> None:
        self.node = rclpy.create_node("soak_watch")
        self.values: dict[str, str] = {}
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, 10)

    def _on_diagnostics(self, message: DiagnosticArray) -> None:
        for status in message.status:
            if status.name == "rig_sim: loop":
                self.values = {kv.key: kv.value for kv in status.values}

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            rclpy.spin_once(self.node, timeout_sec=min(0.2, max(end - time.monotonic(), 0)))

    def nodes_up(self) -> set[str]:
        return {name for name, _ in self.node.get_node_names_and_namespaces()}


def fitted_rise_kb(times_s: np.ndarray, values_kb: np.ndarray) -> float:
    """Rise over ``times_s``'s span of the least-squares line through the samples."""
    slope = np.polyfit(times_s, values_kb, 1)[0]
    return float(slope * (times_s[-1] - times_s[0]))


def test_realtime_loop_memory_plateaus_over_a_long_run(tmp_path, ros_env):
    steps = int(round(MINUTES * 60 / PERIOD_S))
    loop = LoopProcesses(
        tmp_path, ros_env, mode="realtime", overrides={"rig_sim": {"max_steps": steps}}
    )
    csv_path = Path(os.environ.get("RIG_SOAK_CSV") or tmp_path / "soak_rss.csv")
    rclpy.init()
    watch = LoopDiagnostics()
    rows: list[tuple[float, float, int, int, int]] = []
    loop.start()
    try:
        # Ready: all three in the graph and rig_sim reporting forces accepted (loop closed).
        deadline = time.monotonic() + STARTUP_CEILING_S
        while not (
            set(NODES) <= watch.nodes_up() and int(watch.values.get("force_accepted", 0)) > 0
        ):
            loop.running(*NODES)
            assert time.monotonic() < deadline, f"loop not closed: {watch.values}"
            watch.spin_for(0.2)
        pids = {node: loop.processes[node].pid for node in NODES}
        start = time.monotonic()
        # a loaded machine skips periods, so simulated time trails the wall clock (seen: 0.6)
        ceiling = start + MINUTES * 60 * 3 + 600
        half: dict[str, str] = {}
        with csv_path.open("w", newline="") as handle:
            out = csv.writer(handle)
            out.writerow(["wall_s", "sim_s", *(f"{node}_rss_kb" for node in NODES)])
            while loop.processes["rig_sim"].poll() is None:
                loop.running("damper_ctrl", "current_driver")
                assert time.monotonic() < ceiling, f"rig_sim still running: {watch.values}"
                row = (
                    round(time.monotonic() - start, 1),
                    float(watch.values.get("sim_time_s", "nan")),
                    *(rss_kb(pids[node]) for node in NODES),
                )
                rows.append(row)
                out.writerow(row)
                handle.flush()
                if not half and row[1] >= MINUTES * 30:
                    half = dict(watch.values)
                watch.spin_for(SAMPLE_S)
        assert loop.processes["rig_sim"].wait(timeout=30) == 0
        last = dict(watch.values)
    finally:
        codes = loop.stop()
        watch.node.destroy_node()
        rclpy.try_shutdown()
    assert codes.get("damper_ctrl") == codes.get("current_driver") == 0, codes

    data = np.array(rows, dtype=float)
    wall, sim = data[:, 0], data[:, 1]
    report = [f"soak {MINUTES:g} min, RSS [MB] (CSV: {csv_path})"]
    for minute in sorted({m for m in (0, 5, 10, 20, 30) if m < MINUTES} | {MINUTES}):
        i = int(np.nanargmin(np.abs(sim - minute * 60)))  # the sample nearest that sim time
        cells = ", ".join(f"{n} {data[i, 2 + k] / 1024:.1f}" for k, n in enumerate(NODES))
        report.append(f"  t={wall[i] / 60:5.1f} min (sim {sim[i] / 60:5.1f}): {cells}")
    print("\n".join(report))
    (csv_path.with_suffix(".txt")).write_text("\n".join(report) + "\n")

    # the loop stayed closed: over the second half the driver answered most steps
    if half:
        answered = int(last["force_accepted"]) - int(half["force_accepted"])
        stepped = int(last["step_index"]) - int(half["step_index"])
        assert answered > 0.5 * stepped, f"forces {answered} for {stepped} steps"
    warm = int(np.searchsorted(wall, WARM_S))
    second = wall >= wall[-1] / 2
    for k, node in enumerate(NODES):
        rss = data[:, 2 + k]
        grown_mb = (rss[warm:].max() - rss[warm]) / 1024 if warm < len(rss) else 0.0
        assert grown_mb < AFTER_WARMUP_MB, f"{node}: RSS grew {grown_mb:.1f} MB after start-up"
        if second.sum() >= 3:
            rise_mb = fitted_rise_kb(wall[second], rss[second]) / 1024
            assert rise_mb < SECOND_HALF_MB, f"{node}: RSS rose {rise_mb:.2f} MB in 2nd half"
