"""Band-limited integration of accelerometer signals (absolute velocity estimator).

Stated tolerance (damper_ctrl/core/velocity_estimator.py): for f >= 10 f_c the gain error is
< 0.5 % and the phase lead < 8.2 deg; the discrete filter matches the analogue H(jw) to
0.1 %.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from damper_ctrl.core.velocity_estimator import VelocityEstimator, analog_response

T = 1e-3


def _fit(sig: np.ndarray, t: np.ndarray, w: float) -> complex:
    """Least-squares phasor of sig ~ Re(P e^{jwt})."""
    M = np.column_stack([np.cos(w * t), -np.sin(w * t)])
    a, b = np.linalg.lstsq(M, sig, rcond=None)[0]
    return complex(a, b)


@pytest.mark.parametrize("f_hz", [1.0, 2.0, 5.0, 8.0])
def test_sinusoid_in_band_amplitude_and_phase(f_hz):
    fc = 0.1
    est = VelocityEstimator(1, T, fc)
    w = 2 * math.pi * f_hz
    n = int(30.0 / T)  # 30 s: the transient (time constant ~2.3 s) has died out
    t = np.arange(n) * T
    acc = 2.0 * np.sin(w * t)
    v = np.array([est.update(np.array([a]))[0] for a in acc])
    last = slice(n - int(5.0 / T), n)
    v_true = -2.0 / w * np.cos(w * t)  # zero-mean integral of the acceleration
    P_est = _fit(v[last], t[last], w)
    P_true = _fit(v_true[last], t[last], w)
    gain = abs(P_est) / abs(P_true)
    lead_deg = math.degrees(np.angle(P_est / P_true))
    assert abs(gain - 1.0) < 0.005
    assert 0.0 <= lead_deg < 8.2
    # against the analogue design (closed form): H(jw) * jw is the gain/phase vs the true v
    ref = analog_response(f_hz, fc) * 1j * w
    assert gain == pytest.approx(abs(ref), rel=1e-3)
    assert lead_deg == pytest.approx(math.degrees(np.angle(ref)), abs=0.1)


def test_constant_bias_does_not_drift():
    bias = 0.05  # m/s^2 accelerometer offset
    est = VelocityEstimator(2, T, 0.1)
    out = np.array([est.update(np.array([bias, -bias])) for _ in range(int(60.0 / T))])
    assert np.all(np.abs(out[-1]) < 1e-4)  # a pure integrator would read 3 m/s by now
    assert np.max(np.abs(out)) < bias / (2 * math.pi * 0.1)  # bounded transient
    # and bias + sinusoid: the oscillation is kept, the offset is not
    est.reset()
    w = 2 * math.pi * 2.0
    t = np.arange(int(40.0 / T)) * T
    v = np.array([est.update(np.array([bias + np.sin(w * x), 0.0]))[0] for x in t])
    tail = v[-int(5.0 / T) :]
    assert abs(np.mean(tail)) < 1e-3
    assert np.ptp(tail) == pytest.approx(2 / w, rel=0.01)


def test_invalid_cutoff_rejected():
    with pytest.raises(ValueError, match="cutoff_hz"):
        VelocityEstimator(1, T, 0.0)
    with pytest.raises(ValueError, match="cutoff_hz"):
        VelocityEstimator(1, T, 400.0)
