"""Absolute velocity from accelerometer signals by band-limited integration.

The controller has no velocity sensor (DESIGN §7): it integrates the measured lateral
accelerations. A pure integrator drifts with any accelerometer bias, so the integrator is
followed by a second-order Butterworth high-pass of cut-off ``f_c``:

    H(s) = V(s)/A(s) = (1/s) s^2 / (s^2 + sqrt(2) w_c s + w_c^2)
         = s / (s^2 + sqrt(2) w_c s + w_c^2)

``H(0) = 0``: a constant bias gives a decaying transient, never a drift. Above the cut-off
the estimator is an integrator with a phase *lead* ``atan(sqrt(2) r / (r^2 - 1))``,
``r = f / f_c``, and gain ``r^2 / sqrt((r^2 - 1)^2 + 2 r^2)``: for ``f >= 10 f_c`` the gain
error is below 0.01 % (Butterworth: maximally flat) and the phase lead below 8.2 deg; for
``f >= 20 f_c`` below 4.1 deg. Default ``f_c = 0.1 Hz``: 8.2 deg at the 1 Hz carbody
sway, <= 1.6 deg at bogie hunting frequencies (5-9 Hz, seed 002 §4).

Discretisation: bilinear (Tustin) transform with pre-warping at ``f_c``, run as a biquad in
transposed direct form II, vectorised over channels. Deterministic.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from damper_ctrl.core import kernels

DEFAULT_CUTOFF_HZ = 0.1


def analog_response(frequency_hz: np.ndarray | float, cutoff_hz: float) -> np.ndarray:
    """Continuous-time ``H(j w)`` (m/s per m/s^2) of the band-limited integrator."""
    s = 2j * math.pi * np.asarray(frequency_hz, dtype=float)
    wc = 2.0 * math.pi * cutoff_hz
    return s / (s * s + math.sqrt(2.0) * wc * s + wc * wc)


def tustin_coefficients(cutoff_hz: float, period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Biquad ``(b, a)`` (a[0] = 1) of H(s) by the pre-warped bilinear transform."""
    if not (cutoff_hz > 0 and period_s > 0 and math.isfinite(cutoff_hz)):
        raise ValueError(f"cutoff_hz={cutoff_hz!r}, period_s={period_s!r}: must be > 0")
    if cutoff_hz >= 0.25 / period_s:
        raise ValueError(
            f"cutoff_hz={cutoff_hz!r}: must be well below the Nyquist frequency {0.5 / period_s} Hz"
        )
    wc = 2.0 * math.pi * cutoff_hz
    K = wc / math.tan(wc * period_s / 2.0)  # pre-warped s = K (1 - z^-1)/(1 + z^-1)
    q = math.sqrt(2.0) * wc
    # H = s / (s^2 + q s + wc^2); substitute s = K (1 - z^-1)/(1 + z^-1), times (1 + z^-1)^2
    b = np.array([K, 0.0, -K])
    a = np.array([K * K + q * K + wc * wc, 2.0 * (wc * wc - K * K), K * K - q * K + wc * wc])
    return b / a[0], a / a[0]


class BiquadCoefficients(NamedTuple):
    """y = b0 x + s1; s1 <- b1 x - a1 y + s2; s2 <- b2 x - a2 y (kernels.biquad)."""

    b0: float
    b1: float
    b2: float
    a1: float
    a2: float


class VelocityEstimator:
    """Band-limited integrator for ``n_channels`` acceleration signals (m/s^2 -> m/s)."""

    def __init__(
        self, n_channels: int, period_s: float = 1e-3, cutoff_hz: float = DEFAULT_CUTOFF_HZ
    ) -> None:
        if n_channels < 1:
            raise ValueError(f"n_channels={n_channels!r}: must be >= 1")
        self.n_channels = int(n_channels)
        self.period_s = float(period_s)
        self.cutoff_hz = float(cutoff_hz)
        b, a = tustin_coefficients(cutoff_hz, period_s)
        self._b0, self._b1, self._b2 = (float(v) for v in b)
        self._a1, self._a2 = float(a[1]), float(a[2])
        self.reset()

    def reset(self) -> None:
        """Zero the filter state."""
        self._s1 = np.zeros(self.n_channels)
        self._s2 = np.zeros(self.n_channels)

    def filter_coefficients(self) -> BiquadCoefficients:
        """The biquad as kernels.biquad takes it."""
        return BiquadCoefficients(self._b0, self._b1, self._b2, self._a1, self._a2)

    def filter_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The live filter state (s1, s2), one entry per channel (views)."""
        return self._s1, self._s2

    def update(self, accel_m_s2: np.ndarray) -> np.ndarray:
        """Feed one sample of each channel (m/s^2); return the velocity estimates (m/s)."""
        x = np.asarray(accel_m_s2, dtype=float)
        if x.shape != self._s1.shape:  # broadcast as the numpy expressions would
            x = np.ascontiguousarray(np.broadcast_to(x, self._s1.shape))
        y = np.empty(self.n_channels)
        # y = b0 x + s1; s1 <- b1 x - a1 y + s2; s2 <- b2 x - a2 y (compiled, in place)
        kernels.biquad(x, self._s1, self._s2, self._b0, self._b1, self._b2, self._a1, self._a2, y)
        return y
