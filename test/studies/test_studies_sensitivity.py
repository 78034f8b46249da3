"""Local sensitivity (seed 000 Eq. 5.1) against the closed-form critical speed."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_sim.core.stability import routh_hurwitz_single_wheelset
from rig_sim.core.vehicle import load_vehicle
from rig_studies import sensitivity as ls

SINGLE = "single_wheelset_fixed_frame"
KX = "primary.longitudinal_stiffness_n_per_m"
KY = "primary.lateral_stiffness_n_per_m"


def _closed_form(v) -> float:
    """Routh–Hurwitz Vc (m/s) of the vehicle: two axle boxes, k_psi = 2·kx·d²."""
    d = v.get("primary.semi_lateral_spacing_m")
    return routh_hurwitz_single_wheelset(
        v.get("wheelset.mass_kg"),
        v.get("wheelset.yaw_inertia_kgm2"),
        2.0 * v.get(KY),
        2.0 * v.get(KX) * d * d,
        v.get("contact.longitudinal_creep_n"),
        v.get("contact.lateral_creep_n"),
        v.get("wheelset.semi_contact_distance_m"),
        v.get("wheelset.rolling_radius_m"),
        v.get("contact.conicity"),
    )


def _closed_form_s(v, key: str, h: float) -> float:
    x0 = v.get(key)
    vp = _closed_form(v.with_overrides({key: x0 * (1 + h)}))
    vm = _closed_form(v.with_overrides({key: x0 * (1 - h)}))
    return (vp - vm) / _closed_form(v) / (2 * h)


@pytest.mark.parametrize("key", [KX, KY, "contact.conicity"])
@pytest.mark.parametrize("h", [0.05, 0.01])
def test_local_sensitivity_equals_closed_form_finite_difference(key, h):
    v = load_vehicle(SINGLE)
    expected = _closed_form_s(v, key, h)
    got = ls.local_sensitivities(v, [key], rel_step=h, v_min=0.5, v_max=600.0)[key]
    assert abs(expected) > 1e-3  # the check is not vacuous
    assert got == pytest.approx(expected, rel=1e-4, abs=1e-6)


def test_sweep_sensitivity_equals_closed_form_log_derivative():
    v = load_vehicle(SINGLE)
    values = ls.sweep_values(v.get(KY), 1.0, 1.0, 9)
    vc, s = ls.sweep_sensitivity(v, KY, values, v_min=0.5, v_max=600.0)
    closed = np.array([_closed_form(v.with_overrides({KY: float(x)})) for x in values])
    assert np.isfinite(closed).all()
    np.testing.assert_allclose(vc, closed, rtol=1e-5)
    np.testing.assert_allclose(s, ls.log_sensitivity(values, closed), rtol=1e-3, atol=1e-4)


def test_suspension_keys_default_vehicle():
    v = load_vehicle("high_speed_train")
    keys = ls.suspension_keys(v)
    assert KX in keys and "secondary.lateral_damping_ns_per_m" in keys
    assert "primary.lateral_damping_ns_per_m" not in keys  # nominal 0: absent element
    assert "primary.lateral_damping_ns_per_m" in ls.suspension_keys(v, include_zero=True)
    assert all(k.startswith(("primary.", "secondary.")) for k in keys)


def test_sweep_values_spans_decades():
    x = ls.sweep_values(1e5, 2, 2, 5)
    np.testing.assert_allclose(x, [1e3, 1e4, 1e5, 1e6, 1e7])
    np.testing.assert_allclose(ls.sweep_values(0.0, points=3), [1e3, 1e5, 1e7])
    with pytest.raises(ValueError):
        ls.sweep_values(1.0, points=2)


def test_local_study_single_wheelset_report(tmp_path):
    v = load_vehicle(SINGLE)
    study = ls.run_local_study(v, [KX, KY], points=7, v_min=0.5, max_workers=1)
    assert study.nominal_critical_speed_mps == pytest.approx(_closed_form(v), rel=1e-5)
    for s in study.sweeps:
        assert s.local_sensitivity == pytest.approx(_closed_form_s(v, s.key, 0.05), rel=1e-4)
        assert math.isfinite(s.mean_abs_sensitivity)
    md = ls.report_markdown(study)
    assert "seed 000" in md and "Kpx" in md
    ls.plot_average_bar(study, tmp_path / "bar.png")
    ls.plot_sweeps(study, tmp_path / "vc.png")
    assert (tmp_path / "bar.png").stat().st_size > 1000


@pytest.mark.slow
def test_default_vehicle_primary_longitudinal_stiffness_among_dominant():
    study = ls.run_local_study("high_speed_train", points=13)
    top3 = [ls.short_name(k) for k in study.dominant(3, "average")]
    assert "Kpx" in top3
    assert abs(study.sweeps[0].local_sensitivity) < 5
