"""Online hunting alarm: EN 14363 simplified check on the latest 100 m of bogie-frame signal.

The rig node feeds every step's bogie-frame lateral accelerations (above the axle
boxes); ``check`` runs the same sliding-RMS assessment the campaign reports use
(rig_common.metrics.en14363_simplified, REFERENCE.md §3) on the newest history
and raises the alarm when any accelerometer's RMS exceeds (12 − m_b/5)/2 m/s².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rig_common.metrics import en14363_limit_mps2, en14363_simplified

WINDOW_M = 100.0


@dataclass(frozen=True)
class HuntingStatus:
    evaluated: bool  # False until 100 m of history are in
    alarm: bool
    worst_rms_mps2: float
    limit_mps2: float
    f0_hz: float
    location: str  # accelerometer with the worst RMS


class HuntingMonitor:
    """Ring buffer of bogie-frame accelerations and the EN 14363 simplified check on it."""

    def __init__(
        self,
        locations: tuple[str, ...],
        sample_rate_hz: float,
        bogie_mass_kg: float,
        history_s: float = 10.0,
    ) -> None:
        self.locations = locations
        self.sample_rate_hz = sample_rate_hz
        self.bogie_mass_kg = bogie_mass_kg
        self.limit_mps2 = en14363_limit_mps2(bogie_mass_kg)
        self._buffer = np.zeros((int(history_s * sample_rate_hz), len(locations)))
        self._count = 0

    def add(self, bogie_frame_lateral_accel: np.ndarray) -> None:
        self._buffer[self._count % len(self._buffer)] = bogie_frame_lateral_accel
        self._count += 1

    def _history(self, n: int) -> np.ndarray:
        end = self._count % len(self._buffer)
        return np.roll(self._buffer, -end, axis=0)[-n:]

    def check(self, speed_mps: float) -> HuntingStatus:
        """Assess the newest 100 m (plus a filter run-in of 20 %) at the current speed."""
        needed = int(np.ceil(1.2 * WINDOW_M / speed_mps * self.sample_rate_hz))
        if self._count < needed or needed > len(self._buffer) or not self.locations:
            return HuntingStatus(False, False, 0.0, self.limit_mps2, 0.0, "")
        history = self._history(needed)
        worst = HuntingStatus(True, False, -1.0, self.limit_mps2, 0.0, "")
        for column, location in enumerate(self.locations):
            signal = history[:, column]
            if np.ptp(signal) < 1e-6:  # at rest (< 1 µm/s²): nothing oscillates
                continue
            try:
                result = en14363_simplified(
                    signal, self.sample_rate_hz, speed_mps, self.bogie_mass_kg
                )
            except ValueError:  # no spectral peak in the hunting band: nothing to assess
                continue
            if result.max_rms_mps2 > worst.worst_rms_mps2:
                worst = HuntingStatus(
                    True,
                    not result.passed,
                    result.max_rms_mps2,
                    self.limit_mps2,
                    result.f0_hz,
                    location,
                )
        if worst.worst_rms_mps2 < 0.0:
            return HuntingStatus(True, False, 0.0, self.limit_mps2, 0.0, "")
        if worst.worst_rms_mps2 < 0.0:  # nothing oscillated anywhere
            return HuntingStatus(True, False, 0.0, self.limit_mps2, 0.0, "")
        return worst
