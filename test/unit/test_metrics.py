"""Stability, comfort and safety indices vs hand-computable signals (rig_common.metrics)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_common.metrics import (
    G0_MPS2,
    bandpass,
    dominant_frequency,
    en14363_limit_mps2,
    en14363_simplified,
    limit_cycle_amplitude,
    nadal_check,
    nadal_limit,
    nadal_y_over_q,
    nonlinear_critical_speed,
    rms,
    rms_bogie_lateral_accel,
    sperling_correction_factor,
    sperling_index,
    sperling_rating,
    sperling_single_frequency,
    sperling_weighting,
    uic518_carbody_accel,
    unstable_windows,
)

FS = 1000.0


def _sine(amp: float, f: float, dur: float, fs: float = FS, phase: float = 0.0) -> np.ndarray:
    t = np.arange(int(round(dur * fs))) / fs
    return amp * np.sin(2 * np.pi * f * t + phase)


# ------------------------------------------------------------------------ RMS


def test_rms_of_sinusoid_is_amplitude_over_sqrt2():
    x = _sine(3.0, 5.0, 2.0)  # whole number of periods
    assert rms(x) == pytest.approx(3.0 / math.sqrt(2), rel=1e-12)
    assert rms(np.full(10, -2.0)) == pytest.approx(2.0)
    assert rms(x + 4.0) == pytest.approx(math.sqrt(4.5 + 16.0), rel=1e-12)  # no mean removal


def test_rms_bogie_lateral_accel_discards_transient():
    x = np.concatenate([np.full(1000, 500.0), _sine(10 * G0_MPS2, 7.0, 3.0)])
    assert rms_bogie_lateral_accel(x, FS, discard_initial_s=1.0) / G0_MPS2 == pytest.approx(
        10 / math.sqrt(2), rel=1e-9
    )
    assert rms_bogie_lateral_accel(x, FS) > rms_bogie_lateral_accel(x, FS, 1.0)
    with pytest.raises(ValueError, match="5.0"):
        rms_bogie_lateral_accel(x, FS, discard_initial_s=5.0)


# --------------------------------------------------------- dominant frequency


def test_dominant_frequency_interpolates_between_bins():
    rng = np.random.default_rng(1)
    x = _sine(1.0, 7.37, 10.0) + 0.3 * rng.standard_normal(10000)  # bins are 0.1 Hz apart
    assert dominant_frequency(x, FS, 1.0, 30.0) == pytest.approx(7.37, abs=0.01)


def test_dominant_frequency_respects_the_band():
    x = _sine(5.0, 2.0, 8.0) + _sine(1.0, 11.3, 8.0)
    assert dominant_frequency(x, FS, 0.5, 5.0) == pytest.approx(2.0, abs=0.01)
    assert dominant_frequency(x, FS, 5.0, 30.0) == pytest.approx(11.3, abs=0.01)
    with pytest.raises(ValueError, match="f_max"):
        dominant_frequency(x, FS, 10.0, 5.0)


# ------------------------------------------------------------------ band-pass


def test_bandpass_gain_at_and_away_from_f0():
    f0 = 6.0
    dur = 20.0
    core = slice(int(5 * FS), int(15 * FS))  # away from the record ends
    gain = {}
    for f in (f0, f0 - 2.0, f0 + 2.0, f0 + 6.0, 0.5):
        y = bandpass(_sine(1.0, f, dur), FS, f0 - 2.0, f0 + 2.0)
        gain[f] = rms(y[core]) / (1 / math.sqrt(2))
    # zero-phase (forward-backward) Butterworth: |H|² — 1 in the band, 1/2 at the edges
    assert gain[f0] == pytest.approx(1.0, abs=0.01)
    assert gain[f0 - 2.0] == pytest.approx(0.5, abs=0.02)
    assert gain[f0 + 2.0] == pytest.approx(0.5, abs=0.02)
    assert gain[f0 + 6.0] < 0.01 and gain[0.5] < 1e-3


def test_bandpass_has_no_phase_shift():
    x = _sine(1.0, 6.0, 20.0)
    y = bandpass(x, FS, 4.0, 8.0)
    core = slice(5000, 15000)
    np.testing.assert_allclose(y[core], x[core], atol=0.01)


def test_bandpass_bad_band_names_value():
    with pytest.raises(ValueError, match="600"):
        bandpass(np.zeros(100), FS, 1.0, 600.0)


# ---------------------------------------------------------------- EN 14363


def test_en14363_limit_seed002_value_and_mass():
    """(12 − m/5)/2 = 5.32 m/s² ⇔ m = 6.8 t: seed 002's figure is for a whole bogie; its
    Table A1 frame alone (2.2 t) or frame + two wheelsets (5.24 t) would give other limits."""
    assert en14363_limit_mps2(6800.0) == pytest.approx(5.32, abs=1e-12)
    assert en14363_limit_mps2(2200.0) == pytest.approx(5.78, abs=1e-12)
    assert en14363_limit_mps2(2200.0 + 2 * 1520.0) == pytest.approx(5.476, abs=1e-12)
    with pytest.raises(ValueError, match="-1"):
        en14363_limit_mps2(-1.0)


def test_en14363_windows_count_distance_not_samples():
    """The same samples at two speeds: a 2 s burst is 100 m long at 50 m/s (one window
    covers it: RMS = a/√2) but 50 m at 25 m/s (half a window: RMS = a/√2·√½ = a/2)."""
    dur, a, f0 = 40.0, 4.0, 6.0
    x = np.zeros(int(dur * FS))
    t = np.arange(x.size) / FS
    burst = (t >= 10.0) & (t < 12.0)
    x[burst] = a * np.sin(2 * np.pi * f0 * (t[burst] - 10.0))
    fast = en14363_simplified(x, FS, 50.0, 6800.0, f0_hz=f0)
    slow = en14363_simplified(x, FS, 25.0, 6800.0, f0_hz=f0)
    length_fast, length_slow = (x.size - 1) / FS * 50.0, (x.size - 1) / FS * 25.0
    assert fast.positions_m.size == math.floor((length_fast - 100) / 10) + 1
    assert slow.positions_m.size == math.floor((length_slow - 100) / 10) + 1
    np.testing.assert_allclose(np.diff(fast.positions_m), 10.0)
    assert fast.positions_m[0] == pytest.approx(50.0)  # window centres
    assert fast.max_rms_mps2 == pytest.approx(a / math.sqrt(2), rel=0.03)
    assert slow.max_rms_mps2 == pytest.approx(a / 2, rel=0.03)
    # the loudest window sits on the burst, in metres: 500–600 m fast, 250–300 m slow
    assert fast.positions_m[np.argmax(fast.rms_mps2)] == pytest.approx(550.0, abs=10.0)
    assert 250.0 <= slow.positions_m[np.argmax(slow.rms_mps2)] <= 300.0


def test_en14363_variable_speed_uses_integrated_distance():
    """Speed ramp 20→60 m/s: distance = ∫V dt; the number of windows follows it."""
    n = int(30 * FS)
    v = np.linspace(20.0, 60.0, n)
    x = _sine(1.0, 7.0, 30.0)
    res = en14363_simplified(x, FS, v, 6800.0, f0_hz=7.0)
    total = 0.5 * (20.0 + 60.0) * (n - 1) / FS
    assert res.positions_m.size == math.floor((total - 100) / 10) + 1


def test_en14363_pass_fail_and_detected_f0():
    steady_bad = _sine(10.0, 6.5, 20.0)  # RMS 7.07 > 5.32
    steady_ok = _sine(5.0, 6.5, 20.0)  # RMS 3.54 < 5.32
    bad = en14363_simplified(steady_bad, FS, 80.0, 6800.0)
    ok = en14363_simplified(steady_ok, FS, 80.0, 6800.0)
    assert bad.f0_hz == pytest.approx(6.5, abs=0.01)
    assert bad.limit_mps2 == pytest.approx(5.32)
    assert not bad.passed and ok.passed
    assert ok.max_rms_mps2 == pytest.approx(5.0 / math.sqrt(2), rel=0.02)
    with pytest.raises(ValueError, match="shorter than one"):
        en14363_simplified(steady_ok[:1000], FS, 80.0, 6800.0, f0_hz=6.5)
    with pytest.raises(ValueError, match="1.5"):
        en14363_simplified(steady_ok, FS, 80.0, 6800.0, f0_hz=1.5)


# ------------------------------------------------------------------ Sperling


def test_sperling_single_frequency_reproduces_seed001():
    """Seed 001 Eq. 9 on the mean of its Table 8 peaks gives its reported indices
    (4.19, 3.87 at 8 Hz; 3.91, 3.22 at 12 Hz)."""
    table8 = {
        (8.0, "bench"): ([3.414, 3.516, 3.513, 3.293, 3.557, 3.257], 4.19),
        (8.0, "prop"): ([2.723, 2.688, 2.591, 2.469, 2.765, 2.541], 3.87),
        (12.0, "bench"): ([3.027, 2.905, 3.215, 3.239, 3.155, 3.127], 3.91),
        (12.0, "prop"): ([1.48, 1.298, 1.909, 1.874, 1.973, 1.367], 3.22),
    }
    for (f, _), (peaks, wz) in table8.items():
        assert sperling_single_frequency(float(np.mean(peaks)), f) == pytest.approx(wz, abs=0.02)


def test_sperling_single_frequency_closed_form_and_seed002_equivalence():
    # a = 1 m/s² = 100 cm/s² at 1 Hz, F = 1: 0.896·(10⁶)^0.1 = 0.896·10^0.6
    assert sperling_single_frequency(1.0, 1.0) == pytest.approx(0.896 * 10**0.6, rel=1e-12)
    # seed 002 Eq. 1: 3.57·(A³F/f)^0.1 with A in m/s² — the same formula
    for a, f in [(0.3, 1.2), (0.8, 4.0), (1.5, 9.0)]:
        F = float(sperling_correction_factor(f, "lateral"))
        assert sperling_single_frequency(a, f, "lateral") == pytest.approx(
            3.57 * (a**3 * F / f) ** 0.1, rel=1e-3
        )


def test_sperling_weighting_agrees_with_correction_factor():
    """Two published forms of the same weighting: (a·B(f))^0.3 against
    0.896·(a³F(f)/f)^0.1 agree within 5 % of Wz over 1–16 Hz (lateral and vertical;
    above ~18 Hz the vertical B(f) falls below Sperling's 400/f² branch by > 5 %)."""
    for direction in ("lateral", "vertical"):
        for f in np.linspace(1.0, 16.0, 31):
            wz_b = (100.0 * 1.0 * float(sperling_weighting(f, direction))) ** 0.3
            wz_f = sperling_single_frequency(1.0, f, direction)
            assert wz_b == pytest.approx(wz_f, rel=0.05), (direction, f)
    assert float(sperling_weighting(3.0, "lateral") / sperling_weighting(3.0, "vertical")) == (
        pytest.approx(0.737 / 0.588)
    )


@pytest.mark.parametrize("f, a", [(1.0, 0.5), (4.0, 0.3), (8.0, 1.2), (15.0, 2.0)])
def test_sperling_spectral_on_single_sinusoid(f, a):
    """Spectral form on a sinusoid of peak a at f: ∫G·B² df = (a_cm)²/2·B(f)², so
    Wz = (a_cm·B(f)/√2)^0.3 = 2^−0.15·(a_cm·B(f))^0.3 — within 1 %."""
    x = _sine(a, f, 60.0, fs=200.0)
    expected = (100.0 * a * float(sperling_weighting(f, "lateral")) / math.sqrt(2)) ** 0.3
    assert sperling_index(x, 200.0, "lateral") == pytest.approx(expected, rel=0.01)


def test_sperling_index_weights_frequencies():
    """Same amplitude, 5 Hz (near B's maximum) is rated worse than 25 Hz."""
    assert sperling_index(_sine(1.0, 5.0, 30.0, 200.0), 200.0) > sperling_index(
        _sine(1.0, 25.0, 30.0, 200.0), 200.0
    )


def test_sperling_rating_scales():
    assert sperling_rating(4.19) == "acceptable for running"  # as seed 001 reads it
    assert sperling_rating(3.87) == "satisfactory"
    assert sperling_rating(3.22) == "satisfactory"
    assert sperling_rating(0.7) == "very good"
    assert sperling_rating(5.2) == "dangerous"
    assert sperling_rating(2.0, "comfort") == "clearly noticeable"  # seed 003
    assert sperling_rating(2.52, "comfort") == "more pronounced but not unpleasant"
    assert [sperling_rating(w, "limits") for w in (2.4, 2.6, 2.9, 3.1)] == [
        "excellent",
        "medium",
        "qualified",
        "unqualified",
    ]
    with pytest.raises(ValueError, match="iso"):
        sperling_rating(2.0, "iso")
    with pytest.raises(ValueError, match="-1"):
        sperling_rating(-1.0)


# ----------------------------------------------------------------- UIC 518


def test_uic518_quantile_statistic_and_band():
    ok = uic518_carbody_accel(_sine(2.0, 2.0, 30.0), FS)
    # 99.85 % quantile of a sine of amplitude 2: 2·sin(π·0.4985) ≈ 2.0
    assert ok.statistic_mps2 == pytest.approx(2.0, rel=0.01) and ok.passed
    bad = uic518_carbody_accel(_sine(3.0, 2.0, 30.0), FS)
    assert not bad.passed and bad.limit_mps2 == 2.5
    out_of_band = uic518_carbody_accel(_sine(3.0, 40.0, 30.0), FS)  # above 10 Hz: filtered
    assert out_of_band.passed and out_of_band.statistic_mps2 < 0.1
    # one spike of 10 m/s² is ignored by the 0.15 % quantile, seen by the peak
    spiky = _sine(1.0, 2.0, 30.0)
    spiky[15000] += 10.0
    r = uic518_carbody_accel(spiky, FS)
    assert r.passed and r.peak_mps2 > r.statistic_mps2


# -------------------------------------------------------------------- Nadal


def test_nadal_limit_closed_forms():
    assert nadal_limit(math.pi / 4, 0.0) == pytest.approx(1.0)
    assert nadal_limit(math.pi / 4, 1.0) == pytest.approx(0.0, abs=1e-15)
    # tan(β − arctan μ) identity; 70°, μ 0.36 → 1.2003 by hand
    for b_deg, mu in [(60, 0.3), (70, 0.36), (75, 0.5)]:
        b = math.radians(b_deg)
        assert nadal_limit(b, mu) == pytest.approx(math.tan(b - math.atan(mu)), rel=1e-12)
    assert nadal_limit(math.radians(70), 0.36) == pytest.approx(1.2003, abs=1e-4)
    with pytest.raises(ValueError, match="2.0"):
        nadal_limit(2.0, 0.3)


def test_nadal_y_over_q_and_check():
    y = np.array([[10e3, -40e3], [30e3, 20e3]])
    np.testing.assert_allclose(nadal_y_over_q(y, 50e3), [[0.2, 0.8], [0.6, 0.4]])
    assert nadal_check(y, 50e3).passed  # 0.8 is on the limit
    r = nadal_check(np.array([45e3]), 50e3)
    assert r.max_y_over_q == pytest.approx(0.9) and not r.passed
    with pytest.raises(ValueError, match="0"):
        nadal_y_over_q(y, 0.0)


# ------------------------------------------------------------ limit cycles


def test_limit_cycle_amplitude_of_offset_sinusoid_with_spike():
    x = 0.2e-3 + _sine(3e-3, 4.2, 20.0)
    x[-3000] = 0.1  # one wild sample
    lc = limit_cycle_amplitude(x, FS, tail_s=10.0)
    assert lc.amplitude == pytest.approx(3e-3, rel=1e-3)
    assert lc.frequency_hz == pytest.approx(4.2, abs=0.01)
    assert lc.mean == pytest.approx(0.2e-3, abs=2e-5)
    assert lc.growth_ratio == pytest.approx(1.0, abs=0.01)


def test_limit_cycle_growth_ratio_detects_decay():
    t = np.arange(int(20 * FS)) / FS
    x = 2e-3 * np.exp(-0.2 * t) * np.sin(2 * np.pi * 3.0 * t)
    lc = limit_cycle_amplitude(x, FS, tail_s=10.0)
    assert lc.growth_ratio == pytest.approx(math.exp(-0.2 * 5.0), rel=0.05)
    with pytest.raises(ValueError, match="30"):
        limit_cycle_amplitude(x, FS, tail_s=30.0)


def test_nonlinear_critical_speed_interpolates_downward_sweep():
    speeds = np.array([400.0, 380.0, 360.0, 340.0, 320.0])  # km/h, downward sweep
    amps = np.array([4e-3, 3e-3, 1.5e-3, 0.1e-3, 0.0])
    # crossing of 0.5 mm between 360 (1.5 mm) and 340 (0.1 mm): 360 − 20·(1.0/1.4)
    assert nonlinear_critical_speed(speeds, amps) == pytest.approx(360 - 20 * 1.0 / 1.4)
    # order of the input does not matter
    assert nonlinear_critical_speed(speeds[::-1], amps[::-1]) == pytest.approx(360 - 20 / 1.4)
    assert nonlinear_critical_speed(speeds, np.zeros(5)) is None  # never unstable
    assert nonlinear_critical_speed(speeds, np.full(5, 1e-3)) is None  # never stable
    # the lowest unstable speed decides: a window below a stable point is not ignored
    # (unstable 340-360 and from 382.5 up: the lower window's edge 340 - 20*0.5/1.0 = 330)
    assert nonlinear_critical_speed(speeds, [4e-3, 0.0, 1e-3, 1e-3, 0.0]) == pytest.approx(330)
    with pytest.raises(ValueError, match="3"):
        nonlinear_critical_speed(speeds[:3], amps)


def test_unstable_window_below_a_stable_top_speed_is_reported():
    """Issue 14 defect: a stable top speed hid the 0.56-1.17 mm cycles lower down."""
    speeds = np.array([600.0, 500.0, 350.0, 250.0, 150.0, 100.0])
    amps = np.array([0.1e-3, 0.2e-3, 1.17e-3, 0.9e-3, 0.56e-3, 0.1e-3])
    windows = unstable_windows(speeds, amps)
    assert len(windows) == 1
    low, high = windows[0]
    assert low == pytest.approx(150 - 50 * (0.06 / 0.46))  # 0.5 mm between 100 and 150
    assert high == pytest.approx(350 + 150 * (0.67 / 0.97))  # between 350 and 500
    assert nonlinear_critical_speed(speeds, amps) == pytest.approx(low)
    assert unstable_windows(speeds, np.full(6, 1e-3)) == [(-math.inf, math.inf)]
    assert unstable_windows(speeds, np.zeros(6)) == []


def test_bad_signal_names_offending_value():
    x = np.ones(100)
    x[7] = np.nan
    with pytest.raises(ValueError, match="index 7"):
        rms(x)
    with pytest.raises(ValueError, match="-5"):
        en14363_simplified(np.ones(1000), -5.0, 10.0, 6800.0)


def test_dominant_frequency_stays_in_its_band_when_the_peak_is_outside():
    """A peak below f_min leaves only its skirt in the band: the answer is the band edge,
    never a parabola-refined value outside [f_min, f_max] (EN 14363 then rejected f0 < 2 Hz
    from a 3-20 Hz search and the rig_sim hunting monitor raised)."""
    from rig_common.metrics import dominant_frequency

    fs = 1000.0
    for duration in (1.5, 2.2, 3.0):
        t = np.arange(0.0, duration, 1.0 / fs)
        for f in (1.2, 1.6, 2.0, 2.4):
            got = dominant_frequency(np.sin(2 * np.pi * f * t), fs, 3.0, 20.0)
            assert 3.0 <= got <= 20.0, (duration, f, got)
