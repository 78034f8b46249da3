"""The bench's per-child CPU (bench/child_cpu.py): a child's own CPU, not its siblings'."""

from __future__ import annotations

import subprocess
import sys
import threading

from bench.child_cpu import reap_with_cpu, run_with_cpu

BURN = "import time\nend = time.process_time() + {s}\nwhile time.process_time() < end: pass\n"


def test_a_sibling_reaped_meanwhile_is_not_credited():
    """A sibling that burned 0.6 s of CPU and is reaped while we wait for an idle child
    (a process pool's worker during a relay's wait, in ``rigctl bench``)."""
    sibling = subprocess.Popen([sys.executable, "-c", BURN.format(s=0.6)])
    idle = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(2.0)"])
    reaper = threading.Thread(target=sibling.wait)  # reaps it while we wait for the idle one
    reaper.start()
    idle_cpu_s = reap_with_cpu(idle, timeout_s=30)
    reaper.join()
    assert sibling.returncode == 0 and idle.returncode == 0
    assert idle_cpu_s < 0.3


def test_the_childs_own_cpu_output_and_exit_code():
    code = BURN.format(s=0.4) + "print('done'); raise SystemExit(3)\n"
    out, exit_code, cpu_s = run_with_cpu([sys.executable, "-c", code], timeout_s=30)
    assert out.strip() == "done" and exit_code == 3
    assert 0.35 <= cpu_s < 1.5


def test_a_child_past_its_timeout_is_killed():
    out, exit_code, _cpu = run_with_cpu([sys.executable, "-c", "import time; time.sleep(60)"], 0.5)
    assert exit_code == -9
