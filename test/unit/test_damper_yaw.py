"""Maxwell yaw dampers and the seed 002 Eq. 11-12 harmonic test."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from damper_ctrl.core.yaw_damper import (
    MaxwellDamperBank,
    dynamic_characteristics,
    load_yaw_damper,
    maxwell_bilinear,
)

REF = load_yaw_damper("yaw_maxwell_reference")
FSS = load_yaw_damper("yaw_fss")


def test_linear_maxwell_closed_form():
    """A linear Maxwell element: Eq. 11-12 return exactly k_s and c at every frequency."""
    k, c = 1e7, 3e5
    lin = maxwell_bilinear(k, c, 1.0, c)
    f = np.array([0.1, 1.0, 5.0, 10.0, 30.0])
    r = dynamic_characteristics(lin, 1e-3, f, cycles=20)
    assert np.allclose(r.stiffness_n_per_m, k, rtol=2e-3)
    assert np.allclose(r.damping_ns_per_m, c, rtol=2e-3)
    # phase of a Maxwell element: tan(phi) = k / (w c)
    assert np.allclose(np.tan(r.phase_rad), k / (2 * np.pi * f * c), rtol=2e-3)


def test_reference_set_values():
    assert REF.initial_stiffness_n_per_m == 1e7
    assert REF.initial_damping_ns_per_m == pytest.approx(3e5)
    assert REF.dashpot_final_damping_ns_per_m == 2e4


def test_high_frequency_tends_to_series_stiffness():
    """Above blow-off and at high frequency the dashpot barely moves: K -> k_s, phi -> 0."""
    f = np.array([20.0, 100.0, 300.0])
    r = dynamic_characteristics(REF, 1e-3, f, cycles=40, samples_per_cycle=500)
    err = np.abs(r.stiffness_n_per_m - 1e7) / 1e7
    assert err[-1] < 0.01 and np.all(np.diff(err) < 0)
    assert np.all(np.diff(r.phase_rad) < 0) and r.phase_rad[-1] < math.radians(10)


def test_low_frequency_follows_the_dashpot():
    """At 0.05 Hz, 1 mm (below blow-off) the force is the dashpot's D(xdot)."""
    d0, f = 1e-3, 0.05
    r = dynamic_characteristics(REF, d0, [f], cycles=3)
    w = 2 * math.pi * f
    t = np.linspace(0, 1 / f, r.force_n.shape[1])
    f_dashpot = REF.dashpot_force(d0 * w * np.cos(w * t))
    peak = np.max(np.abs(f_dashpot))
    assert np.max(np.abs(r.force_n[0] - f_dashpot)) < 0.01 * peak
    assert r.damping_ns_per_m[0] == pytest.approx(3e5, rel=0.01)


def test_blowoff_lowers_dynamic_damping():
    r = dynamic_characteristics(REF, 2e-3, [0.5, 2.0, 8.0])
    assert np.all(np.diff(r.damping_ns_per_m) < 0)
    assert r.damping_ns_per_m[-1] < 0.5 * 3e5


def test_fss_is_frequency_selective():
    """Seed 002 §3.1: the FSS damper's K rises with frequency (R_K = 4.49 at 1 mm,
    2.18 at 2 mm, against 2.37/2.19 and 1.79/1.23 for conventional dampers)."""
    f = np.arange(1.0, 11.0)
    r1 = dynamic_characteristics(FSS, 1e-3, f)
    r2 = dynamic_characteristics(FSS, 2e-3, f)
    assert r1.ratio() == pytest.approx(4.49, rel=0.1)
    assert r2.ratio() == pytest.approx(2.18, rel=0.1)
    assert r1.ratio() > dynamic_characteristics(REF, 1e-3, [1.0, 10.0]).ratio()
    # K spans the 3-20 kN/mm range of seed 002 Table 2
    assert np.all((r1.stiffness_n_per_m > 2.5e6) & (r1.stiffness_n_per_m < 20e6))


def test_harmonic_test_converges_with_step():
    a = dynamic_characteristics(FSS, 1e-3, [1.0, 5.0, 10.0], samples_per_cycle=1000)
    b = dynamic_characteristics(FSS, 1e-3, [1.0, 5.0, 10.0], samples_per_cycle=2000)
    assert np.allclose(a.stiffness_n_per_m, b.stiffness_n_per_m, rtol=5e-3)
    assert np.allclose(a.damping_ns_per_m, b.damping_ns_per_m, rtol=5e-3)


def test_bank_period_step_matches_increment_steps():
    bank_a = MaxwellDamperBank(FSS, 2)
    bank_b = MaxwellDamperBank(FSS, 2)
    x = np.zeros(2)
    for k in range(1, 500):
        x_new = 1e-3 * np.array([math.sin(0.05 * k), math.cos(0.03 * k)])
        fa = bank_a.step(x_new, period_s=1e-3, substeps=4)
        for _ in range(4):
            fb = bank_b.step_increment((x_new - x) / 4, 2.5e-4)
        x = x_new
    assert np.allclose(fa, fb, rtol=1e-9, atol=1e-6)


def test_invalid_yaw_file_names_key(tmp_path: Path):
    text = (Path(__file__).parents[2] / "config/dampers/yaw_fss.yaml").read_text()
    bad = tmp_path / "bad_yaw.yaml"
    bad.write_text(text.replace("force_n: [0.0, 250.0]", "force_n: [0.0, -250.0]"))
    with pytest.raises(
        ValueError, match=r"spring\.force_n = \[0\.0, -250\.0\]: must strictly increase"
    ) as exc:
        load_yaw_damper(str(bad))
    assert "bad_yaw.yaml" in str(exc.value)
    with pytest.raises(ValueError, match="model"):
        load_yaw_damper("railway_secondary_lateral")
