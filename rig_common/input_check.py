"""Validation of the arrays that arrive over the wire, shared by the three node cores.

A message that fails is rejected whole, counted by reason, and never reaches the
physics. Duplicates of the step a station answered last are not errors: they are
answered again (a peer that lost our answer at start-up asks again).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


class RejectedInput(ValueError):
    """A message field that cannot be used, with the reason (counted as ``reason``)."""

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(detail)
        self.reason = reason


@dataclass
class InputCounters:
    """Counts of accepted and rejected messages by reason, reported on /diagnostics."""

    accepted: int = 0
    duplicates: int = 0
    rejected: dict[str, int] = field(
        default_factory=lambda: dict.fromkeys(
            ("non_finite", "wrong_length", "stale", "future", "foreign_run", "ahead"), 0
        )
    )
    last_rejection: str = ""

    def reject(self, error: RejectedInput) -> None:
        self.rejected[error.reason] = self.rejected.get(error.reason, 0) + 1
        self.last_rejection = str(error)

    @property
    def rejected_total(self) -> int:
        return sum(self.rejected.values())

    def as_dict(self) -> dict[str, int | str]:
        out: dict[str, int | str] = {"accepted": self.accepted, "duplicates": self.duplicates}
        out.update({f"rejected_{reason}": count for reason, count in self.rejected.items()})
        out["rejected_total"] = self.rejected_total
        out["last_rejection"] = self.last_rejection
        return out


def checked_array(name: str, values, expected_length: int) -> np.ndarray:
    """``values`` as a float64 array of ``expected_length`` finite numbers, or RejectedInput."""
    array = np.asarray(values, dtype=float)
    if array.shape != (expected_length,):
        raise RejectedInput(
            "wrong_length", f"{name} has {array.size} values, expected {expected_length}"
        )
    # A finite sum means every value is finite (NaN and inf propagate); an overflowing sum of
    # finite values falls through to the element-wise check. ~5x cheaper than np.isfinite.
    if not math.isfinite(float(array.sum())) and not np.all(np.isfinite(array)):
        bad = int(np.flatnonzero(~np.isfinite(array))[0])
        raise RejectedInput("non_finite", f"{name}[{bad}] = {array[bad]} is not finite")
    return array
