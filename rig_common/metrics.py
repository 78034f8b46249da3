"""Stability, comfort and safety indices of REFERENCE.md §3 (pure numpy/scipy, no rclpy).

Accelerations in m/s², frequencies in Hz, distances in m, forces in N, masses in kg
(EN 14363's formula takes tonnes; the conversion is done here). Sources are cited per
function; docs/excitation_and_metrics.md states every convention and tolerance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import signal as sps

__all__ = [
    "G0_MPS2",
    "rms",
    "rms_bogie_lateral_accel",
    "dominant_frequency",
    "bandpass",
    "BANDPASS_ORDER",
    "en14363_limit_mps2",
    "EN14363Result",
    "en14363_simplified",
    "sliding_rms_by_distance",
    "sperling_weighting",
    "sperling_correction_factor",
    "sperling_single_frequency",
    "sperling_index",
    "sperling_rating",
    "UIC518Result",
    "uic518_carbody_accel",
    "nadal_limit",
    "nadal_y_over_q",
    "NadalResult",
    "nadal_check",
    "LimitCycle",
    "limit_cycle_amplitude",
    "nonlinear_critical_speed",
    "unstable_windows",
]

G0_MPS2 = 9.80665  # standard gravity, for results quoted in g (seed 000 Fig. 25)
BANDPASS_ORDER = 4  # Butterworth design order of each band edge (band-pass order 2·4 = 8)


# ------------------------------------------------------------------ validation


def _signal(name: str, x: np.ndarray, min_len: int = 2) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ValueError(f"{name} must be 1-D, got shape {a.shape}")
    if a.size < min_len:
        raise ValueError(f"{name} needs at least {min_len} samples, got {a.size}")
    bad = ~np.isfinite(a)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"{name} has a non-finite value {a[i]!r} at index {i}")
    return a


def _positive(name: str, v: float) -> float:
    try:
        f = float(v)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {v!r}") from None
    if not math.isfinite(f) or f <= 0.0:
        raise ValueError(f"{name} must be finite and > 0, got {v!r}")
    return f


# ------------------------------------------------------------------------- RMS


def rms(signal: np.ndarray) -> float:
    """Root mean square sqrt(mean(x²)) (no mean removal)."""
    x = _signal("signal", signal, min_len=1)
    return float(np.sqrt(np.mean(x * x)))


def rms_bogie_lateral_accel(
    accel_mps2: np.ndarray, sample_rate_hz: float, discard_initial_s: float = 0.0
) -> float:
    """RMS (m/s²) over a run of the bogie-frame lateral acceleration (seed 000 §7.3 Fig. 25).

    Seed 000 plots this quantity (quoted in g: 10–13 g) against damper current for each
    roller speed; divide by ``G0_MPS2`` for g. ``discard_initial_s`` drops the start-up
    transient before the RMS is taken. No filtering: the raw accelerometer signal.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = _signal("accel_mps2", accel_mps2, min_len=1)
    if discard_initial_s < 0 or not math.isfinite(discard_initial_s):
        raise ValueError(f"discard_initial_s must be finite and >= 0, got {discard_initial_s!r}")
    n0 = int(round(discard_initial_s * fs))
    if n0 >= x.size:
        raise ValueError(
            f"discard_initial_s={discard_initial_s!r} leaves no samples "
            f"(run is {x.size / fs:.3f} s long)"
        )
    return rms(x[n0:])


# --------------------------------------------------------- dominant frequency


def dominant_frequency(
    signal: np.ndarray, sample_rate_hz: float, f_min: float = 0.0, f_max: float | None = None
) -> float:
    """Frequency (Hz) of the largest spectral peak in [f_min, f_max].

    Whole-record periodogram (mean removed, Hann window, zero-padded to ≥ 4× the
    length), peak bin refined by a parabola through the log-power of the peak bin and
    its neighbours (Gaussian interpolation). Resolution well below one bin 1/T.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = _signal("signal", signal, min_len=8)
    nyq = fs / 2.0
    fmax = nyq if f_max is None else float(f_max)
    if not (0.0 <= f_min < fmax <= nyq):
        raise ValueError(
            f"need 0 <= f_min < f_max <= Nyquist ({nyq} Hz), got f_min={f_min!r}, f_max={f_max!r}"
        )
    x = x - x.mean()
    if not np.any(x):
        raise ValueError("signal is constant: no dominant frequency")
    nfft = 1 << int(math.ceil(math.log2(4 * x.size)))
    w = np.hanning(x.size)
    p = np.abs(np.fft.rfft(x * w, n=nfft)) ** 2
    f = np.fft.rfftfreq(nfft, d=1.0 / fs)
    band = np.flatnonzero((f >= f_min) & (f <= fmax))
    if band.size == 0:
        raise ValueError(f"no frequency bin in [{f_min}, {fmax}] Hz")
    i = int(band[np.argmax(p[band])])
    # refine only an interior peak: at a band edge the largest bin is the skirt of a peak
    # outside the band, and the parabola would move the estimate out of [f_min, f_max]
    if band[0] < i < band[-1] and p[i - 1] > 0 and p[i + 1] > 0:
        a, b, c = np.log(p[i - 1]), np.log(p[i]), np.log(p[i + 1])
        den = a - 2.0 * b + c
        delta = 0.5 * (a - c) / den if den < 0 else 0.0
        return float(np.clip(f[i] + delta * (f[1] - f[0]), f[band[0]], f[band[-1]]))
    return float(f[i])


# ------------------------------------------------------------------- band-pass


def bandpass(
    signal: np.ndarray,
    sample_rate_hz: float,
    f_low: float,
    f_high: float,
    order: int = BANDPASS_ORDER,
) -> np.ndarray:
    """Zero-phase Butterworth band-pass (scipy ``butter`` order ``order`` → band-pass of
    order 2·order, applied forward and backward by ``sosfiltfilt``).

    Forward-backward squares the magnitude: gain 1 at the geometric centre of the band,
    1/2 (−6 dB) at ``f_low`` and ``f_high``, no phase shift. Finite records ring at their
    ends for about 1/f_low (mirror padding keeps it to ~10 % of the amplitude).
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = _signal("signal", signal)
    nyq = fs / 2.0
    if not (0.0 < f_low < f_high < nyq):
        raise ValueError(
            f"need 0 < f_low < f_high < Nyquist ({nyq} Hz), got f_low={f_low!r}, f_high={f_high!r}"
        )
    if int(order) != order or order < 1:
        raise ValueError(f"order must be a positive integer, got {order!r}")
    sos = sps.butter(int(order), [f_low, f_high], btype="bandpass", fs=fs, output="sos")
    # even (mirror) padding over ~3 periods of f_low: an odd extension would add a DC
    # step of 2·x[0] that the high-pass edge rings on; the mirror keeps end transients
    # to ~10 % within ~1/f_low of each end (callers drop edges where that matters).
    padlen = min(x.size - 1, int(math.ceil(3.0 * fs / f_low)))
    return sps.sosfiltfilt(sos, x, padtype="even", padlen=padlen)


# ------------------------------------------------------- EN 14363 simplified


def en14363_limit_mps2(bogie_mass_kg: float) -> float:
    """ÿ⁺_lim = (12 − m_b/5)/2 m/s², m_b the bogie mass in tonnes (EN 14363:2016 via seed
    002 Eq. 2 / §2.2). Seed 002 quotes 5.32 m/s², which is m_b = 6.8 t: a whole bogie
    (frame, wheelsets, axle boxes, equipment), not Table A1's 2.2 t frame (→ 5.78) nor
    frame + two 1.52 t wheelsets (5.24 t → 5.476).
    """
    m_t = _positive("bogie_mass_kg", bogie_mass_kg) / 1000.0
    lim = 0.5 * (12.0 - m_t / 5.0)
    if lim <= 0.0:
        raise ValueError(f"bogie_mass_kg={bogie_mass_kg!r} gives a non-positive limit {lim}")
    return lim


@dataclass(frozen=True)
class EN14363Result:
    """Sliding-RMS stability assessment (EN 14363 simplified method, seed 002 §2.2)."""

    positions_m: np.ndarray  # centre of each 100 m window, from the start of the run
    rms_mps2: np.ndarray  # RMS of the band-passed acceleration in each window
    max_rms_mps2: float  # A_high of seed 002
    limit_mps2: float
    f0_hz: float
    passed: bool  # max_rms_mps2 <= limit_mps2
    window_m: float = 100.0
    step_m: float = 10.0


def _distance_from_speed(speed_mps: float | np.ndarray, n: int, fs: float) -> np.ndarray:
    v = np.asarray(speed_mps, dtype=float)
    if v.ndim == 0:
        _positive("speed_mps", float(v))
        return np.arange(n) * (float(v) / fs)
    v = _signal("speed_mps", v)
    if v.size != n:
        raise ValueError(f"speed_mps has {v.size} samples, accel has {n}")
    if np.any(v < 0):
        i = int(np.argmax(v < 0))
        raise ValueError(f"speed_mps must be >= 0, got {v[i]!r} at index {i}")
    x = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) / fs)])
    return x


def sliding_rms_by_distance(
    x: np.ndarray, distance_m: np.ndarray, window_m: float = 100.0, step_m: float = 10.0
) -> tuple[np.ndarray, np.ndarray]:
    """RMS of ``x`` over windows [s, s + window_m) of travelled distance, s = 0, step_m, …

    Windows are counted in distance, not samples, so any speed (or a varying one) gives
    the same windows along the track. Returns (window centres m, RMS values).
    """
    total = float(distance_m[-1] - distance_m[0])
    if total < window_m:
        raise ValueError(f"run covers {total:.1f} m, shorter than one {window_m} m window")
    starts = (
        distance_m[0] + np.arange(int(math.floor((total - window_m) / step_m + 1e-9)) + 1) * step_m
    )
    c = np.concatenate([[0.0], np.cumsum(x * x)])
    i0 = np.searchsorted(distance_m, starts, side="left")
    i1 = np.searchsorted(distance_m, starts + window_m, side="left")
    cnt = i1 - i0
    if np.any(cnt == 0):
        raise ValueError("a distance window holds no sample: sampling too coarse for the speed")
    r = np.sqrt((c[i1] - c[i0]) / cnt)
    return starts - distance_m[0] + window_m / 2.0, r


def en14363_simplified(
    accel: np.ndarray,
    sample_rate_hz: float,
    speed_mps: float | np.ndarray,
    bogie_mass_kg: float,
    f0_hz: float | None = None,
    f0_search_hz: tuple[float, float] = (3.0, 20.0),
    window_m: float = 100.0,
    step_m: float = 10.0,
) -> EN14363Result:
    """EN 14363:2016 simplified bogie stability check (seed 002 §2.2, REFERENCE §3).

    Lateral bogie-frame acceleration above the axle box (m/s²) → zero-phase Butterworth
    band-pass f0 ± 2 Hz (``bandpass``) around the dominant (hunting) frequency f0
    (``dominant_frequency`` in ``f0_search_hz`` unless given) → RMS over 100 m of
    travelled distance every 10 m (``speed_mps`` scalar or per sample) → max against
    (12 − m_b/5)/2.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    a = _signal("accel", accel)
    limit = en14363_limit_mps2(bogie_mass_kg)
    if f0_hz is None:
        lo, hi = f0_search_hz
        f0 = dominant_frequency(a, fs, lo, min(hi, fs / 2.0))
    else:
        f0 = _positive("f0_hz", f0_hz)
    if f0 <= 2.0:
        raise ValueError(f"f0_hz={f0!r} must exceed 2 Hz for the f0 ± 2 Hz band")
    if f0 + 2.0 >= fs / 2.0:
        raise ValueError(f"f0_hz + 2 ({f0 + 2.0} Hz) must stay below Nyquist ({fs / 2.0} Hz)")
    filtered = bandpass(a, fs, f0 - 2.0, f0 + 2.0)
    dist = _distance_from_speed(speed_mps, a.size, fs)
    pos, r = sliding_rms_by_distance(filtered, dist, window_m, step_m)
    mx = float(r.max())
    return EN14363Result(pos, r, mx, limit, float(f0), mx <= limit, window_m, step_m)


# --------------------------------------------------------------------- Sperling

_SPERLING_K = {"lateral": 0.737, "vertical": 0.588}


def _direction(direction: str) -> str:
    if direction not in _SPERLING_K:
        raise ValueError(f"direction must be 'lateral' or 'vertical', got {direction!r}")
    return direction


def sperling_weighting(frequency_hz: np.ndarray, direction: str = "lateral") -> np.ndarray:
    """Continuous Sperling weighting B(f) for acceleration in cm/s² (REFERENCE §3).

    B(f) = k·sqrt((1.911 f² + (0.25 f²)²) / ((1 − 0.277 f²)² + (1.563 f − 0.0368 f³)²)),
    k = 0.588 vertical, 0.737 lateral (≈ 1.25 × vertical), as in public implementations.
    B(f)³ approximates 0.896¹⁰·F(f)/f, i.e. Sperling's correction factor (see docs).
    """
    k = _SPERLING_K[_direction(direction)]
    f = np.asarray(frequency_hz, dtype=float)
    f2 = f * f
    num = 1.911 * f2 + (0.25 * f2) ** 2
    den = (1.0 - 0.277 * f2) ** 2 + (1.563 * f - 0.0368 * f2 * f) ** 2
    return k * np.sqrt(num / den)


def sperling_correction_factor(frequency_hz: np.ndarray, direction: str = "lateral") -> np.ndarray:
    """Sperling's piecewise frequency correction factor F(f) (seed 002 Eq. 1's F).

    vertical: 0.325 f² (0.5–5.9 Hz), 400/f² (5.9–20 Hz), 1 (> 20 Hz);
    lateral:  0.8 f² (0.5–5.4 Hz), 650/f² (5.4–26 Hz), 1 (> 26 Hz)
    (Sperling's tabulation as reproduced in the ride-quality literature, e.g. Garg &
    Dukkipati, Dynamics of Railway Vehicle Systems, 1984). Below 0.5 Hz the f² branch
    is continued.
    """
    f = np.asarray(frequency_hz, dtype=float)
    if _direction(direction) == "vertical":
        return np.where(f <= 5.9, 0.325 * f * f, np.where(f <= 20.0, 400.0 / (f * f), 1.0))
    return np.where(f <= 5.4, 0.8 * f * f, np.where(f <= 26.0, 650.0 / (f * f), 1.0))


def sperling_single_frequency(
    peak_accel_mps2: float, frequency_hz: float, direction: str | None = None
) -> float:
    """Wz = 0.896·(a³·F(f)/f)^0.1, a the peak acceleration in cm/s² (seed 001 Eq. 9).

    ``direction=None`` uses F = 1, which is Eq. 9 exactly as printed in seed 001 (and
    reproduces its 4.19 / 3.87 / 3.91 from its Table 8 peaks); 'lateral' or 'vertical'
    applies Sperling's F(f) as in seed 002 Eq. 1 (3.57·(A³F/f)^0.1 with A in m/s², the
    same formula since 0.896·100^0.3 = 3.57).
    """
    a = float(peak_accel_mps2)
    if not math.isfinite(a) or a < 0:
        raise ValueError(f"peak_accel_mps2 must be finite and >= 0, got {peak_accel_mps2!r}")
    f = _positive("frequency_hz", frequency_hz)
    corr = 1.0 if direction is None else float(sperling_correction_factor(f, direction))
    a_cm = 100.0 * a
    return float(0.896 * (a_cm**3 * corr / f) ** 0.1)


def sperling_index(
    accel_mps2: np.ndarray,
    sample_rate_hz: float,
    direction: str = "lateral",
    f_min_hz: float = 0.5,
    f_max_hz: float = 30.0,
    segment_s: float = 10.0,
) -> float:
    """Spectral Sperling ride index Wz = (∫ G(f)·B(f)² df)^0.15 (REFERENCE §3).

    G is the one-sided Welch PSD of the acceleration in (cm/s²)²/Hz (Hann window,
    ``segment_s`` segments, 50 % overlap, mean removed), B the continuous weighting
    ``sperling_weighting``, the integral a sum over bins in [f_min_hz, f_max_hz].
    For a sinusoid of peak a (cm/s²) at f this gives (a·B(f)/√2)^0.3: the single-
    frequency form with the RMS in place of the peak, i.e. 2^−0.15 ≈ 0.901 times
    (a·B(f))^0.3 (see docs/excitation_and_metrics.md).
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = _signal("accel_mps2", accel_mps2, min_len=16) * 100.0
    _direction(direction)
    if not (0.0 <= f_min_hz < f_max_hz <= fs / 2.0):
        raise ValueError(
            f"need 0 <= f_min_hz < f_max_hz <= Nyquist ({fs / 2.0}), got {f_min_hz!r}, {f_max_hz!r}"
        )
    nper = min(x.size, max(16, int(round(_positive("segment_s", segment_s) * fs))))
    f, g = sps.welch(x, fs=fs, window="hann", nperseg=nper, detrend="constant", scaling="density")
    m = (f >= f_min_hz) & (f <= f_max_hz)
    df = f[1] - f[0]
    total = float(np.sum(g[m] * sperling_weighting(f[m], direction) ** 2) * df)
    return total**0.15


_RATING_SCALES: dict[str, tuple[tuple[float, str], ...]] = {
    # seed 001 Table 8 (ride quality); label of the highest row not above Wz, as seed 001
    # reads it (3.87 "satisfactory", 4.19 "acceptable for running").
    "ride_quality": (
        (0.0, "very good"),
        (1.0, "very good"),
        (2.0, "good"),
        (3.0, "satisfactory"),
        (4.0, "acceptable for running"),
        (4.5, "not acceptable for running"),
        (5.0, "dangerous"),
    ),
    # seed 003 Table 3.5 (ride comfort, vibration sensitivity), same reading.
    "comfort": (
        (0.0, "just noticeable"),
        (1.0, "just noticeable"),
        (2.0, "clearly noticeable"),
        (2.5, "more pronounced but not unpleasant"),
        (3.0, "strong, irregular but still tolerable"),
        (3.25, "very irregular"),
        (3.5, "extremely irregular, unpleasant, annoying; prolonged exposure intolerable"),
        (4.0, "extremely unpleasant, prolonged exposure harmful"),
    ),
}
# seed 002 (GB 5599 style limits): Wz <= 2.5 excellent, <= 2.75 medium, <= 3.0 qualified.
_LIMIT_SCALE = ((2.5, "excellent"), (2.75, "medium"), (3.0, "qualified"))


def sperling_rating(wz: float, scale: str = "ride_quality") -> str:
    """Verbal rating of a Sperling index on a seed scale.

    'ride_quality' — seed 001 Table 8 (1 very good … 5 dangerous); 'comfort' — seed 003
    Table 3.5 (1 just noticeable … 4 harmful); both read as the highest row ≤ Wz, as
    seed 001 does. 'limits' — seed 002: ≤ 2.5 excellent, ≤ 2.75 medium, ≤ 3.0 qualified,
    above 'unqualified'.
    """
    w = float(wz)
    if not math.isfinite(w) or w < 0:
        raise ValueError(f"wz must be finite and >= 0, got {wz!r}")
    if scale == "limits":
        for lim, label in _LIMIT_SCALE:
            if w <= lim:
                return label
        return "unqualified"
    if scale not in _RATING_SCALES:
        raise ValueError(f"unknown scale {scale!r}; known: comfort, limits, ride_quality")
    label = _RATING_SCALES[scale][0][1]
    for threshold, name in _RATING_SCALES[scale]:
        if w >= threshold:
            label = name
    return label


# ---------------------------------------------------------------------- UIC 518


@dataclass(frozen=True)
class UIC518Result:
    """Carbody acceleration assessment against the UIC 518 limit (seed 003 §3.5.2)."""

    statistic_mps2: float  # max(|q_0.15 %|, |q_99.85 %|) of the 0.4–10 Hz band-passed signal
    peak_mps2: float  # max |filtered|, for reference
    limit_mps2: float
    passed: bool


def uic518_carbody_accel(
    accel_mps2: np.ndarray,
    sample_rate_hz: float,
    limit_mps2: float = 2.5,
    f_low_hz: float = 0.4,
    f_high_hz: float = 10.0,
    edge_s: float | None = None,
) -> UIC518Result:
    """Carbody acceleration check: band-pass 0.4–10 Hz, the 0.15 % / 99.85 % quantiles
    (UIC 518 / EN 14363 carbody ÿ*, z̈* processing, as tabulated by GENSYS
    gensys.se/course/UIC518_tests.html), larger magnitude against 2.5 m/s² (the limit
    seed 003 §3.5.2 takes from UIC 518 for lateral and vertical). ``edge_s`` (default
    2/f_low = 5 s) is dropped at both ends after filtering, where the filter rings.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = bandpass(accel_mps2, fs, f_low_hz, f_high_hz)
    edge = 2.0 / f_low_hz if edge_s is None else float(edge_s)
    if not math.isfinite(edge) or edge < 0:
        raise ValueError(f"edge_s must be finite and >= 0, got {edge_s!r}")
    ne = int(round(edge * fs))
    if x.size - 2 * ne < 16:
        raise ValueError(
            f"record of {x.size / fs:.2f} s is too short for edge_s={edge} s at each end"
        )
    x = x[ne : x.size - ne]
    lim = _positive("limit_mps2", limit_mps2)
    q_lo, q_hi = np.quantile(x, [0.0015, 0.9985])
    stat = float(max(abs(q_lo), abs(q_hi)))
    return UIC518Result(stat, float(np.max(np.abs(x))), lim, stat <= lim)


# ------------------------------------------------------------------------ Nadal


def nadal_limit(flange_angle_rad: float, friction_coefficient: float) -> float:
    """Nadal's flange-climb limit Y/Q = (tan β − μ)/(1 + μ·tan β) (= tan(β − arctan μ)).

    β the maximum flange contact angle, μ the wheel–rail friction coefficient.
    """
    b = float(flange_angle_rad)
    if not (0.0 < b < math.pi / 2):
        raise ValueError(f"flange_angle_rad must be in (0, pi/2), got {flange_angle_rad!r}")
    mu = float(friction_coefficient)
    if not math.isfinite(mu) or mu < 0:
        raise ValueError(
            f"friction_coefficient must be finite and >= 0, got {friction_coefficient!r}"
        )
    t = math.tan(b)
    return (t - mu) / (1.0 + mu * t)


def nadal_y_over_q(
    lateral_force_n: np.ndarray, static_wheel_load_n: float | np.ndarray
) -> np.ndarray:
    """Approximate derailment quotient |Y|/Q with Q the static wheel load (N).

    Approximate because the dynamic vertical load is not modelled by the lateral
    model: unloading raises the true Y/Q above this estimate. Limit 0.8 (seed 003
    §3.5.3, UIC 518).
    """
    y = np.asarray(lateral_force_n, dtype=float)
    q = np.asarray(static_wheel_load_n, dtype=float)
    if np.any(~np.isfinite(q)) or np.any(q <= 0):
        raise ValueError(f"static_wheel_load_n must be finite and > 0, got {static_wheel_load_n!r}")
    if np.any(~np.isfinite(y)):
        bad = y[~np.isfinite(y)].ravel()[0]
        raise ValueError(f"lateral_force_n has a non-finite value {bad!r}")
    return np.abs(y) / q


@dataclass(frozen=True)
class NadalResult:
    max_y_over_q: float
    limit: float
    passed: bool


def nadal_check(
    lateral_force_n: np.ndarray, static_wheel_load_n: float | np.ndarray, limit: float = 0.8
) -> NadalResult:
    """Max approximate |Y|/Q over all wheels and samples against ``limit`` (0.8, seed 003)."""
    r = nadal_y_over_q(lateral_force_n, static_wheel_load_n)
    if r.size == 0:
        raise ValueError("lateral_force_n is empty")
    lim = _positive("limit", limit)
    mx = float(np.max(r))
    return NadalResult(mx, lim, mx <= lim)


# ------------------------------------------------------------- limit cycles


@dataclass(frozen=True)
class LimitCycle:
    amplitude: float  # half the robust peak-to-peak over the tail (signal units)
    frequency_hz: float  # dominant frequency over the tail (nan if the tail is flat)
    mean: float  # mean over the tail (offset of the oscillation)
    growth_ratio: float  # amplitude of the tail's 2nd half / 1st half (≈1 on an attractor)


def _robust_half_p2p(x: np.ndarray) -> float:
    lo, hi = np.quantile(x, [0.001, 0.999])
    return float(0.5 * (hi - lo))


def limit_cycle_amplitude(signal: np.ndarray, sample_rate_hz: float, tail_s: float) -> LimitCycle:
    """Limit-cycle amplitude and frequency over the last ``tail_s`` seconds (seed 002 §4.2).

    Amplitude = half of (99.9 % − 0.1 % quantile) over the tail: the half peak-to-peak,
    robust to isolated spikes (for a sinusoid it is within 0.002 % of the amplitude).
    Use on the wheelset lateral displacement for the 0.5 mm brute-force criterion.
    """
    fs = _positive("sample_rate_hz", sample_rate_hz)
    x = _signal("signal", signal)
    n = int(round(_positive("tail_s", tail_s) * fs))
    if n > x.size:
        raise ValueError(f"tail_s={tail_s!r} is longer than the signal ({x.size / fs:.3f} s)")
    if n < 16:
        raise ValueError(f"tail_s={tail_s!r} holds only {n} samples (need >= 16)")
    t = x[-n:]
    amp = _robust_half_p2p(t)
    h = n // 2
    a1, a2 = _robust_half_p2p(t[:h]), _robust_half_p2p(t[h:])
    growth = a2 / a1 if a1 > 0 else (1.0 if a2 == 0 else math.inf)
    try:
        f = dominant_frequency(t, fs)
    except ValueError:
        f = math.nan
    return LimitCycle(amp, f, float(t.mean()), float(growth))


def unstable_windows(
    speeds: np.ndarray, amplitudes: np.ndarray, threshold_m: float = 0.5e-3
) -> list[tuple[float, float]]:
    """Speed intervals where the limit-cycle amplitude exceeds ``threshold_m`` (seed 002 §4.2).

    Each (low, high) edge is interpolated linearly between the neighbouring grid points;
    ``high`` is inf when the top speed is unstable, ``low`` -inf when the lowest is. Ascending
    by speed. A window below a stable top speed is an unstable window of a non-monotone
    (e.g. subcritical) diagram, and must not be read as "stable to the top speed".
    """
    v = _signal("speeds", speeds, min_len=2)
    a = _signal("amplitudes", amplitudes, min_len=2)
    if v.size != a.size:
        raise ValueError(f"speeds has {v.size} values, amplitudes {a.size}")
    thr = _positive("threshold_m", threshold_m)
    order = np.argsort(v, kind="stable")
    v, a = v[order], a[order]
    if np.any(np.diff(v) == 0):
        raise ValueError(f"speeds must be distinct, got duplicates in {v}")

    def edge(i: int) -> float:  # threshold crossing between grid points i and i+1
        return float(v[i] + (thr - a[i]) / (a[i + 1] - a[i]) * (v[i + 1] - v[i]))

    windows, low = [], (-math.inf if a[0] > thr else None)
    for i in range(v.size - 1):
        if a[i] <= thr < a[i + 1]:
            low = edge(i)
        elif a[i] > thr >= a[i + 1]:
            windows.append((low, edge(i)))
            low = None
    if low is not None:
        windows.append((low, math.inf))
    return windows


def nonlinear_critical_speed(
    speeds: np.ndarray, amplitudes: np.ndarray, threshold_m: float = 0.5e-3
) -> float | None:
    """Nonlinear critical speed of a brute-force sweep (seed 002 §4.2): the lowest speed
    at which the limit-cycle amplitude exceeds ``threshold_m``, i.e. the lower edge of the
    lowest :func:`unstable_windows` window, interpolated. None if no speed is unstable or
    the lowest speed already is (not bracketed). Speeds in any unit; the result is in it.
    """
    windows = unstable_windows(speeds, amplitudes, threshold_m)
    if not windows or math.isinf(windows[0][0]):
        return None
    return windows[0][0]
