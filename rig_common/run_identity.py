"""Run identity: which run of rig_sim a peer follows (docs/hil.md, "Run identity").

rig_sim picks a run id at start and stamps it on every reading; answers carry it back.
A peer (damper_ctrl, current_driver, a recorder, a substitute) follows one run:

- a reading of another run is rejected (``foreign_run``) while the followed run is
  alive: a second rig in the same domain, or a stray message, never takes over;
- a reading more than ``max_step_ahead`` steps past the newest accepted one is
  rejected (``ahead``): one message with step k+10^6 cannot make every real reading
  look stale;
- once the followed run has been silent (no reading accepted) for
  ``switch_silence_s`` of wall time, the next reading is adopted: a different run id
  is a new run (a restarted rig_sim) and the peer resets its core, so the new run is
  bit-identical to a fresh start; the same run id re-bases the window (``resyncs``).

Run id 0 means "no run" and is always rejected: it is what a default-constructed
message carries.
"""

from __future__ import annotations

import secrets
from enum import Enum

from rig_common.input_check import RejectedInput


class Verdict(Enum):
    SAME_RUN = "same_run"  # a reading of the followed run, inside the window
    NEW_RUN = "new_run"  # adopt it: reset the core first


def new_run_id() -> int:
    """A random non-zero run id that fits a ROS integer parameter (63 bits)."""
    return secrets.randbits(63) or 1


class RunFollower:
    """Decide, per reading, whether it belongs to the followed run (module docstring)."""

    def __init__(self, max_step_ahead: int = 1000, switch_silence_s: float = 1.0) -> None:
        self.max_step_ahead = max_step_ahead
        self.switch_silence_s = switch_silence_s
        self.run_id = 0  # 0: none followed yet
        self.newest_step = -1
        self.last_accept_s = float("-inf")
        self.runs_followed = 0
        self.resyncs = 0

    def classify(self, run_id: int, step_index: int, now_s: float) -> Verdict:
        """The verdict for a reading (nothing changes until :meth:`commit`), or RejectedInput
        with reason ``foreign_run`` or ``ahead``. ``now_s``: wall clock (monotonic)."""
        if run_id == 0:
            raise RejectedInput("foreign_run", "run_id 0: the message names no run")
        if self._silent(now_s):
            return Verdict.SAME_RUN if run_id == self.run_id else Verdict.NEW_RUN
        self._check_followed(run_id, step_index)
        return Verdict.SAME_RUN

    def check_answer(self, run_id: int, step_index: int) -> None:
        """RejectedInput unless an answer (a command) names the followed run and a step inside
        the window; answers never adopt a run."""
        self._check_followed(run_id, step_index)

    def _check_followed(self, run_id: int, step_index: int) -> None:
        if run_id == 0 or run_id != self.run_id:
            raise RejectedInput(
                "foreign_run", f"run {run_id} is not the run {self.run_id} this node follows"
            )
        if step_index > self.newest_step + self.max_step_ahead:
            raise RejectedInput(
                "ahead",
                f"step {step_index} is more than {self.max_step_ahead} steps past the newest "
                f"accepted reading {self.newest_step}",
            )

    def may_adopt(self, run_id: int, now_s: float) -> bool:
        """Would a reading of ``run_id`` be adopted now? (An answer of a run about to be
        adopted, e.g. a command overtaking step 0's reading, is kept for then.)"""
        return run_id != 0 and run_id != self.run_id and self._silent(now_s)

    def commit(self, run_id: int, step_index: int, now_s: float) -> None:
        """The reading was accepted by the core: it is now the newest of the followed run."""
        if run_id != self.run_id:
            self.run_id = run_id
            self.runs_followed += 1
            self.newest_step = step_index
        elif self._silent(now_s):
            self.resyncs += self.runs_followed > 0 and step_index != self.newest_step
            self.newest_step = step_index
        else:
            self.newest_step = max(self.newest_step, step_index)
        self.last_accept_s = now_s

    def _silent(self, now_s: float) -> bool:
        return now_s - self.last_accept_s > self.switch_silence_s

    def as_dict(self) -> dict[str, int]:
        return {"run_id": self.run_id, "runs_followed": self.runs_followed, "resyncs": self.resyncs}
