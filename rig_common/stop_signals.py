"""SIGINT and SIGTERM as a request to stop, not an exception (the node executables).

rclpy's own handler (``SignalHandlerOptions.ALL``) raises KeyboardInterrupt wherever the
main thread is. On rclpy's executor that is often inside a take, where pybind11 turns it
into ``RuntimeError: Unable to convert call argument`` (damper_ctrl exited 1 on Ctrl-C
under load); during start-up it can land inside an import or a C extension that swallows
it, and the node then ran on as if never signalled (killed 15 s later by the test).

So the executables install :data:`STOP_SIGNALS` first, before their heavy imports
(rig_cli.nodes): a signal only sets :attr:`StopSignals.requested` and, while a node
spins, wakes the executor; the spin loop ends between callbacks and the node shuts down
in order. A second signal before spinning starts raises KeyboardInterrupt (a user who
insists during a long start-up). Standard library only: importable before anything else.
"""

from __future__ import annotations

import signal
from collections.abc import Callable


class StopSignals:
    """The process's stop request; see the module docstring."""

    def __init__(self) -> None:
        self.requested = False
        self._wake: Callable[[], None] | None = None
        self._spun = False

    def install(self) -> None:
        """Handle SIGINT and SIGTERM here (main thread only, as Python requires)."""
        for number in (signal.SIGINT, signal.SIGTERM):
            signal.signal(number, self._on_signal)

    def _on_signal(self, *_) -> None:
        again = self.requested
        self.requested = True
        if self._wake is not None:
            self._wake()
        elif again and not self._spun:
            raise KeyboardInterrupt

    def spinning(self, wake: Callable[[], None] | None) -> None:
        """While spinning, a signal calls ``wake``; None when spinning is over (a signal
        is then only recorded, so a second Ctrl-C cannot cut a shutdown short)."""
        self._wake = wake if wake is not None else (lambda: None)
        self._spun = True


STOP_SIGNALS = StopSignals()
