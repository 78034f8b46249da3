"""CPU seconds of one child process, for the bench's CPU-per-step rows (issue 18, item 4).

``getrusage(RUSAGE_CHILDREN)`` deltas around a wait credit every child reaped meanwhile:
in ``rigctl bench`` a process-pool worker of the ensemble rows reaped during a relay's
wait once put 10 s of CPU on that relay (README row "-6249 µs per step"). ``os.wait4``
returns the rusage of exactly the child it reaps.
"""

from __future__ import annotations

import os
import subprocess
import time


def reap_with_cpu(process: subprocess.Popen, timeout_s: float) -> float:
    """Wait for ``process`` (SIGKILL after ``timeout_s``), reap it and return its own user +
    system CPU seconds (all its threads); ``process.returncode`` is set as Popen.wait would."""
    deadline = time.monotonic() + timeout_s
    while True:
        pid, status, usage = os.wait4(process.pid, os.WNOHANG)
        if pid:
            process.returncode = os.waitstatus_to_exitcode(status)
            return usage.ru_utime + usage.ru_stime
        if time.monotonic() >= deadline:
            process.kill()
            deadline = float("inf")
        time.sleep(0.005)


def run_with_cpu(args: list[str], timeout_s: float, **popen) -> tuple[str, int, float]:
    """Run ``args`` to the end; (stdout + stderr, exit code, its CPU seconds). The output
    goes through temporary files, so a chatty child cannot block on a full pipe."""
    import tempfile

    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        process = subprocess.Popen(args, stdout=out, stderr=err, text=True, **popen)
        cpu_s = reap_with_cpu(process, timeout_s)
        out.seek(0)
        err.seek(0)
        return out.read() + err.read(), process.returncode, cpu_s
