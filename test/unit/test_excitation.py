"""Roller excitation: closed forms, spectra, file format, factory (rig_sim/core/excitation.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import integrate, signal

from rig_sim.core.excitation import (
    TRACK_SPECTRA,
    Excitation,
    MeasuredExcitation,
    NoExcitation,
    RandomTrackExcitation,
    SinusoidalExcitation,
    make_excitation,
    write_measured_csv,
)

CONFIG = Path(__file__).resolve().parents[2] / "config" / "excitation"


def _numeric_slope(exc: Excitation, s: np.ndarray, h: float = 1e-4) -> np.ndarray:
    return (exc.at_distance(s + h)[0] - exc.at_distance(s - h)[0]) / (2 * h)


# ------------------------------------------------------------------ none, sine


def test_no_excitation_is_zero_and_keeps_shape():
    s = np.linspace(0, 100, 12).reshape(3, 4)
    y, dy, th = NoExcitation().at_distance(s)
    assert y.shape == dy.shape == th.shape == (3, 4)
    assert not np.any(y) and not np.any(dy) and not np.any(th)
    assert isinstance(NoExcitation(), Excitation)


def test_sinusoid_hand_values():
    exc = SinusoidalExcitation(0.003, 20.0, cross_level_amplitude_rad=0.002)
    y, dy, th = exc.at_distance(np.array([0.0, 5.0, 10.0, 15.0]))
    np.testing.assert_allclose(y, [0.0, 0.003, 0.0, -0.003], atol=1e-15)
    # slope at the zero crossings: ±2πA/λ
    np.testing.assert_allclose(dy[[0, 2]], [2 * math.pi * 0.003 / 20, -2 * math.pi * 0.003 / 20])
    np.testing.assert_allclose(th, [0.0, 0.002, 0.0, -0.002], atol=1e-15)


def test_sinusoid_zero_before_start_and_phase():
    exc = SinusoidalExcitation(0.01, 40.0, phase_rad=math.pi / 2, start_distance_m=100.0)
    y, dy, _ = exc.at_distance(np.array([50.0, 99.999, 100.0, 110.0]))
    assert y[0] == 0 and y[1] == 0 and dy[0] == 0
    assert y[2] == pytest.approx(0.01)  # cos-shaped from the start: a step without taper
    assert y[3] == pytest.approx(0.0, abs=1e-15)


def test_sinusoid_from_frequency_is_seed001_time_signal():
    """Seed 001: 0.05 m at 1 rad/s. At speed V a wheelset at s = V·t sees 0.05·sin(t)."""
    v = 25.0
    exc = SinusoidalExcitation.from_frequency(0.05, 1.0 / (2 * math.pi), v)
    assert exc.wavelength_m == pytest.approx(2 * math.pi * v)
    assert exc.frequency_at_speed(v) == pytest.approx(1.0 / (2 * math.pi))
    t = np.linspace(0, 20, 201)
    np.testing.assert_allclose(exc.at_distance(v * t)[0], 0.05 * np.sin(t), atol=1e-14)


def test_leading_wheelset_sees_input_first():
    """Wheelset i queried at s + x_i: the trailing one (x = −a) repeats the leading one
    (x = +a) 2a/V later (DESIGN §6)."""
    exc = SinusoidalExcitation(0.002, 17.0, start_distance_m=30.0, taper_length_m=10.0)
    v, a = 40.0, 1.25
    t = np.linspace(0, 3, 301)
    lead = exc.at_distance(v * t + a)[0]
    trail_later = exc.at_distance(v * (t + 2 * a / v) - a)[0]
    np.testing.assert_allclose(trail_later, lead, atol=1e-15)
    # before the irregularity reaches the trailing wheelset it sees nothing
    t_first = (30.0 - a) / v
    assert np.all(exc.at_distance(v * t[t < t_first + 2 * a / v] - a)[0] == 0)


def test_sinusoid_taper_removes_steps_and_slope_is_derivative():
    exc = SinusoidalExcitation(0.004, 25.0, phase_rad=math.pi / 2, taper_length_m=30.0)
    y, dy, _ = exc.at_distance(np.array([0.0, 30.0, 55.0]))
    assert y[0] == 0.0 and dy[0] == 0.0  # no step in value or slope at the start
    assert y[1] == pytest.approx(0.004 * math.cos(2 * math.pi * 30 / 25))  # full amplitude
    s = np.linspace(0.5, 80, 400)
    np.testing.assert_allclose(exc.at_distance(s)[1], _numeric_slope(exc, s), atol=1e-9)


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"lateral_amplitude_m": 0.003, "wavelength_m": -20.0}, "-20.0"),
        ({"lateral_amplitude_m": 0.003, "wavelength_m": 0.0}, "wavelength_m"),
        ({"lateral_amplitude_m": float("nan"), "wavelength_m": 20.0}, "nan"),
        ({"lateral_amplitude_m": 0.003, "wavelength_m": 20.0, "taper_length_m": -1}, "-1"),
    ],
)
def test_sinusoid_bad_input_names_value(kwargs, word):
    with pytest.raises(ValueError, match=word):
        SinusoidalExcitation(**kwargs)


# ------------------------------------------------------------------- random


@pytest.fixture(scope="module")
def german_low() -> RandomTrackExcitation:
    return RandomTrackExcitation("german_low", seed=3, length_m=2000.0, taper_length_m=0.0)


def test_random_variance_equals_integral_of_psd(german_low):
    """Over the full length the variance is exactly Σ S ΔΩ, and that is ∫ S dΩ over the
    band within 3 % (rectangle rule at ΔΩ = 2π/2000 rad/m)."""
    exc = german_low
    va, vc = exc.target_variance()
    assert np.var(exc.untapered_alignment_m) == pytest.approx(va, rel=1e-9)
    assert np.var(exc.untapered_cross_level_rad) == pytest.approx(vc, rel=1e-9)
    lo, hi = 2 * math.pi / 150.0, 2 * math.pi / 1.0
    spec = TRACK_SPECTRA["german_low"]
    qa = integrate.quad(spec.alignment_psd, lo, hi, limit=400)[0]
    qc = integrate.quad(spec.cross_level_psd, lo, hi, limit=400)[0]
    assert va == pytest.approx(qa, rel=0.03)
    assert vc == pytest.approx(qc, rel=0.03)
    # order of magnitude of a good high-speed track: ~2 mm alignment, ~1 mrad cross-level
    assert 1e-3 < math.sqrt(qa) < 4e-3 and 0.5e-3 < math.sqrt(qc) < 2e-3


@pytest.fixture(scope="module")
def german_low_4km() -> RandomTrackExcitation:
    return RandomTrackExcitation("german_low", seed=3, length_m=4000.0, taper_length_m=0.0)


@pytest.mark.parametrize("which", ["alignment", "cross_level"])
def test_random_welch_psd_matches_target_in_octave_bands(german_low_4km, which):
    """Welch estimate (512 m Hann segments, converted from per cycle/m to per rad/m)
    within ±15 % of the target PSD averaged over each octave band holding ≥ 8 Welch
    bins inside the 1–150 m band (λ ≈ 1–37 m here). Over seeds 0–19 the worst band
    deviation seen was 10.5 %."""
    exc = german_low_4km
    spec = exc.spectrum
    x = exc.untapered_alignment_m if which == "alignment" else exc.untapered_cross_level_rad
    psd = spec.alignment_psd if which == "alignment" else spec.cross_level_psd
    fs = 1.0 / exc.grid_step_m  # samples per metre
    n, g = signal.welch(x, fs=fs, nperseg=8192)  # G(n), unit²/(cycle/m)
    s_est = g / (2 * math.pi)  # S(Ω) = G(n)/(2π) since dΩ = 2π dn
    om = 2 * math.pi * n
    edges = 2 * math.pi / 150.0 * 2.0 ** np.arange(0, 9)
    checked = 0
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        m = (om >= a) & (om < b)
        if m.sum() < 8 or b > 2 * math.pi / 1.0:
            continue
        ratio = s_est[m].sum() / psd(om[m]).sum()
        assert ratio == pytest.approx(1.0, abs=0.15), (which, a, b, ratio)
        checked += 1
    assert checked >= 4


@pytest.mark.parametrize("which", ["alignment", "cross_level"])
def test_random_periodogram_is_target_at_every_harmonic(german_low, which):
    """Whole-record periodogram on the synthesis harmonics Ω_k = 2πk/L: S(Ω_k) inside
    the band (all wavelengths, including the long ones Welch cannot resolve), nothing
    outside it."""
    exc = german_low
    x = exc.untapered_alignment_m if which == "alignment" else exc.untapered_cross_level_rad
    psd = exc.spectrum.alignment_psd if which == "alignment" else exc.spectrum.cross_level_psd
    n = x.size
    amp = 2.0 * np.abs(np.fft.rfft(x)) / n  # cosine amplitude per harmonic
    om = 2 * math.pi * np.arange(amp.size) / exc.length_m
    s_est = amp**2 / 2.0 / (2 * math.pi / exc.length_m)
    band = (om >= 2 * math.pi / 150.0) & (om <= 2 * math.pi / 1.0)
    np.testing.assert_allclose(s_est[band], psd(om[band]), rtol=1e-9)
    assert np.max(s_est[~band]) < 1e-20 * np.max(s_est[band]) + 1e-30


def test_random_is_deterministic_per_seed():
    a = RandomTrackExcitation("german_high", seed=11, length_m=300.0, max_wavelength_m=100.0)
    b = RandomTrackExcitation("german_high", seed=11, length_m=300.0, max_wavelength_m=100.0)
    c = RandomTrackExcitation("german_high", seed=12, length_m=300.0, max_wavelength_m=100.0)
    s = np.linspace(0, 300, 777)
    for u, v in zip(a.at_distance(s), b.at_distance(s), strict=True):
        np.testing.assert_array_equal(u, v)
    assert not np.allclose(a.at_distance(s)[0], c.at_distance(s)[0])


def test_random_high_is_rougher_than_low():
    lo = RandomTrackExcitation("german_low", seed=5, length_m=1000.0).target_variance()
    hi = RandomTrackExcitation("german_high", seed=5, length_m=1000.0).target_variance()
    assert hi[0] / lo[0] == pytest.approx(6.125 / 2.119, rel=1e-9)
    assert hi[1] / lo[1] == pytest.approx(10.80 / 4.032, rel=1e-9)


@pytest.mark.parametrize("interp", ["cubic", "linear"])
def test_random_slope_is_derivative_of_alignment(interp):
    exc = RandomTrackExcitation(
        "german_high",
        seed=2,
        length_m=400.0,
        min_wavelength_m=2.0,
        interpolation=interp,
        max_wavelength_m=100.0,
    )
    rng = np.random.default_rng(0)
    s = rng.uniform(1.0, 399.0, 300)
    if interp == "linear":  # away from the grid nodes, where the slope jumps
        frac = (s / exc.grid_step_m) % 1.0
        s = s[(frac > 0.05) & (frac < 0.95)]
        h = 1e-3 * exc.grid_step_m
    else:
        h = 1e-4
    y, dy, _ = exc.at_distance(s)
    scale = np.max(np.abs(dy))
    np.testing.assert_allclose(dy, _numeric_slope(exc, s, h), atol=1e-5 * scale)


def test_random_zero_beyond_track_and_tapered_ends():
    exc = RandomTrackExcitation(
        "german_high", seed=4, length_m=500.0, start_distance_m=50.0, taper_length_m=25.0
    )
    y, dy, th = exc.at_distance(np.array([0.0, 49.9, 50.0, 550.0, 550.1, 1e5]))
    np.testing.assert_allclose(y, 0.0, atol=1e-15)
    np.testing.assert_allclose(th, 0.0, atol=1e-15)
    # raised-cosine taper: the slope is continuous (≈ 0) at both ends too
    sc = np.max(np.abs(exc.at_distance(np.linspace(60, 540, 2000))[1]))
    assert abs(dy[2]) < 1e-3 * sc and abs(dy[3]) < 1e-3 * sc
    # ... and the middle is not tapered
    s_mid = np.linspace(100, 500, 50)
    assert np.std(exc.at_distance(s_mid)[0]) > 0


@pytest.mark.parametrize(
    "kwargs, word",
    [
        ({"spectrum": "fra_7", "seed": 1}, "fra_7"),
        ({"spectrum": "german_low", "seed": -1}, "-1"),
        ({"spectrum": "german_low", "seed": 1, "length_m": 100.0}, "150"),
        ({"spectrum": "german_low", "seed": 1, "min_wavelength_m": 5, "max_wavelength_m": 2}, "2"),
        ({"spectrum": "german_low", "seed": 1, "grid_step_m": 0.9}, "0.9"),
        ({"spectrum": "german_low", "seed": 1, "interpolation": "spline"}, "spline"),
    ],
)
def test_random_bad_input_names_value(kwargs, word):
    with pytest.raises(ValueError, match=word):
        RandomTrackExcitation(**kwargs)


# ------------------------------------------------------------------ measured


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "track.csv"
    p.write_text(text, encoding="utf-8")
    return p


def test_measured_linear_interpolation_hand_values(tmp_path):
    p = _write(
        tmp_path,
        "# a comment\ndistance_m,alignment_m,cross_level_rad\n"
        "10,0.000,0.000\n12,0.002,0.001\n16,-0.002,0.003\n",
    )
    exc = MeasuredExcitation(p, interpolation="linear")
    y, dy, th = exc.at_distance(np.array([9.0, 10.0, 11.0, 12.0, 14.0, 16.0, 17.0]))
    np.testing.assert_allclose(y, [0, 0, 0.001, 0.002, 0.0, -0.002, 0], atol=1e-15)
    np.testing.assert_allclose(dy[[2, 4]], [0.001, -0.001])
    np.testing.assert_allclose(th, [0, 0, 0.0005, 0.001, 0.002, 0.003, 0], atol=1e-15)
    assert dy[0] == 0 and dy[-1] == 0  # zero beyond the file's ends


def test_measured_roundtrip_and_cubic_reproduces_nodes(tmp_path):
    s = np.arange(0, 200.25, 0.25)
    y = 0.003 * np.sin(2 * np.pi * s / 37.0)
    t = 0.001 * np.cos(2 * np.pi * s / 53.0)
    p = tmp_path / "m.csv"
    write_measured_csv(p, s, y, t, comments=("synthetic",))
    exc = MeasuredExcitation(p)  # cubic
    yy, dy, tt = exc.at_distance(s)
    np.testing.assert_allclose(yy, y, atol=1e-9)
    np.testing.assert_allclose(tt, t, atol=1e-9)
    mid = s[10:-10] + 0.125
    np.testing.assert_allclose(
        exc.at_distance(mid)[1], 0.003 * 2 * np.pi / 37 * np.cos(2 * np.pi * mid / 37), atol=1e-7
    )


@pytest.mark.parametrize(
    "body, word",
    [
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n1,0,0\n1,0.1,0\n", r"track\.csv:4"),
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n2,0,0\n1,0,0\n", "after 2.0"),
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n1,nan,0\n", "alignment_m is not finite"),
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n1,x,0\n", "'x'"),
        ("distance_m,alignment_m\n0,0\n1,0\n", "header"),
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n1,0\n", "expected 3 values"),
        ("distance_m,alignment_m,cross_level_rad\n0,0,0\n", "at least 2"),
    ],
)
def test_measured_bad_file_names_row(tmp_path, body, word):
    with pytest.raises(ValueError, match=word):
        MeasuredExcitation(_write(tmp_path, body))


def test_measured_missing_file():
    with pytest.raises(ValueError, match="no_such_file"):
        MeasuredExcitation("/nonexistent/no_such_file.csv")


def test_measured_example_file_loads():
    exc = MeasuredExcitation(CONFIG / "measured_example.csv")
    assert exc.start_m == 0.0 and exc.end_m == 500.0
    y, dy, th = exc.at_distance(np.linspace(0, 500, 5001))
    assert 1e-3 < np.std(y) < 6e-3 and 0.3e-3 < np.std(th) < 4e-3
    assert abs(y[0]) < 1e-12 and abs(y[-1]) < 1e-12  # the generator tapered its ends


# ------------------------------------------------------------------- factory


def test_factory_builds_each_type(tmp_path):
    assert isinstance(make_excitation({"type": "none"}), NoExcitation)
    assert isinstance(make_excitation(None), NoExcitation)
    sin = make_excitation({"type": "sinusoidal", "lateral_amplitude_m": 0.003, "wavelength_m": 20})
    assert isinstance(sin, SinusoidalExcitation) and sin.wavelength_m == 20
    sin2 = make_excitation(
        {"type": "sinusoidal", "lateral_amplitude_m": 0.003, "frequency_hz": 2.0, "speed_mps": 50}
    )
    assert sin2.wavelength_m == pytest.approx(25.0)
    rnd = make_excitation({"type": "random", "spectrum": "german_low", "seed": 1, "length_m": 300})
    assert isinstance(rnd, RandomTrackExcitation)
    mea = make_excitation({"type": "measured", "file": "measured_example.csv"})
    assert isinstance(mea, MeasuredExcitation)


@pytest.mark.parametrize(
    "spec, word",
    [
        ({"type": "sinus"}, "sinus"),
        ({"type": "random", "spectrum": "german_low", "seed": 1, "colour": "red"}, "colour"),
        ({"type": "none", "seed": 1}, "seed"),
        ({"type": "random", "spectrum": "german_low"}, "seed"),
        ({"type": "sinusoidal", "lateral_amplitude_m": 0.003}, "wavelength_m"),
        ({"type": "measured", "file": "missing.csv"}, "missing.csv"),
        ({"lateral_amplitude_m": 0.003}, "type: missing"),
    ],
)
def test_factory_rejects_unknown_type_or_key(spec, word):
    with pytest.raises(ValueError, match=word):
        make_excitation(spec)


@pytest.mark.parametrize("path", sorted(CONFIG.glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_yaml_specs_build(path):
    exc = make_excitation(yaml.safe_load(path.read_text()))
    y, dy, th = exc.at_distance(np.linspace(0, 300, 31))
    assert np.all(np.isfinite(y)) and np.all(np.isfinite(dy)) and np.all(np.isfinite(th))
