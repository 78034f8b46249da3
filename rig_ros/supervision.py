"""Supervision of the loop's child processes (rig_bringup --processes).

A child that dies is reported once (one line, its exit status and signal), then, by the
policy ``on_child_exit``:

- ``stop`` (default): the loop stops; the run failed.
- ``restart``: the child is started again after a back-off (1 s, doubled per restart of
  that child, at most 30 s), up to ``max_restarts`` times; then the loop stops. A
  restarted peer follows rig_sim's run again (docs/hil.md, "Run identity").

rig_sim ending with 0 (``max_steps`` reached) ends the loop normally. rig_sim ending
with a status of its own (1: lock-step timeout, divergence) is its verdict on the run and
is never restarted. The exit status is non-zero once any child failed, even one that was
restarted: the run the user asked for was not the run that happened.

Pure bookkeeping: the process calls (start, poll, signal) are injected, so the policy
is unit-tested without processes (test/integration/test_supervision.py); the real-process test
kills a child with SIGKILL.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field

POLICIES = ("stop", "restart")
FIRST_BACKOFF_S = 1.0
MAX_BACKOFF_S = 30.0


def describe_exit(code: int) -> str:
    """'exited with 1' / 'killed by SIGKILL (-9)': a negative Popen code is a signal."""
    if code < 0:
        try:
            name = signal.Signals(-code).name
        except ValueError:
            name = f"signal {-code}"
        return f"killed by {name} ({code})"
    return f"exited with {code}"


@dataclass
class _Child:
    process: object  # anything with poll(), send_signal(), wait(), kill(), returncode
    restarts: int = 0
    restart_at_s: float | None = None  # waiting for a restart since it died


@dataclass
class Supervisor:
    """Watch ``start(name)``-made children; call :meth:`poll` periodically (module docstring).

    ``report`` gets each line (one per event); ``clock`` is monotonic seconds."""

    start: Callable[[str], object]
    names: tuple[str, ...]
    on_child_exit: str = "stop"
    max_restarts: int = 5
    report: Callable[[str], None] = print
    clock: Callable[[], float] = time.monotonic
    children: dict[str, _Child] = field(default_factory=dict)
    failed: list[str] = field(default_factory=list)
    finished_code: int | None = None  # set when the loop is to end: the exit status

    def __post_init__(self) -> None:
        if self.on_child_exit not in POLICIES:
            raise ValueError(f"on_child_exit={self.on_child_exit!r}: one of {', '.join(POLICIES)}")
        for name in self.names:
            self.children[name] = _Child(self.start(name))

    def poll(self) -> int | None:
        """Look at every child once; returns the exit status once the loop is to end."""
        now = self.clock()
        for name, child in self.children.items():
            if self.finished_code is not None:
                break
            if child.restart_at_s is not None:
                if now >= child.restart_at_s:
                    child.restart_at_s = None
                    child.process = self.start(name)
                    self.report(f"rig_bringup: {name} restarted (restart {child.restarts})")
                continue
            code = child.process.poll()
            if code is None:
                continue
            self._on_exit(name, child, code, now)
        return self.finished_code

    def _on_exit(self, name: str, child: _Child, code: int, now: float) -> None:
        if name == "rig_sim" and code in (0, -signal.SIGINT):
            self.report(f"rig_bringup: rig_sim finished ({describe_exit(code)})")
            self._finish(0)
            return
        self.failed.append(name)
        what = f"rig_bringup: {name} {describe_exit(code)}"
        own_verdict = name == "rig_sim" and code > 0
        if self.on_child_exit == "restart" and not own_verdict:
            if child.restarts < self.max_restarts:
                child.restarts += 1
                delay = min(FIRST_BACKOFF_S * 2 ** (child.restarts - 1), MAX_BACKOFF_S)
                child.restart_at_s = now + delay
                self.report(
                    f"{what}; restarting in {delay:.0f} s "
                    f"(restart {child.restarts} of {self.max_restarts})"
                )
                return
            self.report(f"{what}; {self.max_restarts} restarts used up: stopping the loop")
        elif own_verdict:
            self.report(f"{what} (its own verdict on the run, not restarted): stopping the loop")
        else:
            self.report(f"{what}; stopping the loop (--on-child-exit stop)")
        self._finish(code if own_verdict else 1)

    def _finish(self, code: int) -> None:
        self.finished_code = 1 if self.failed and code == 0 else code

    def interrupted(self) -> int:
        """Ctrl-C / SIGTERM: the loop ends; non-zero if a child had failed meanwhile."""
        if self.finished_code is None:
            self._finish(0)
        return self.finished_code

    def stop_all(self, timeout_s: float = 10.0) -> None:
        """SIGINT every running child, wait, kill what does not stop."""
        running = [c.process for c in self.children.values() if c.restart_at_s is None]
        for process in running:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
        for process in running:
            try:
                process.wait(timeout=timeout_s)
            except Exception:  # noqa: BLE001 - subprocess.TimeoutExpired
                process.kill()
                process.wait()
