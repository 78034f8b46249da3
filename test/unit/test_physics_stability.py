"""Linear stability against closed forms (REFERENCE.md §2) and structural checks of the search."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_sim.core.stability import (
    critical_speeds,
    least_damping_ratio,
    least_damping_ratios,
    modes,
    routh_hurwitz_single_wheelset,
    sensitivity,
    sweep,
    track_modes,
)
from rig_sim.core.vehicle import build_model, load_vehicle

SINGLE = "single_wheelset_fixed_frame"


def _single(ky: float, kpsi: float, conicity: float, **extra: float):
    v = load_vehicle(SINGLE)
    d = v.get("primary.semi_lateral_spacing_m")
    over = {
        "primary.lateral_stiffness_n_per_m": ky / 2.0,  # two axle boxes
        "primary.longitudinal_stiffness_n_per_m": kpsi / (2.0 * d * d),  # k_psi = 2 kx d²
        "contact.conicity": conicity,
    }
    over.update(extra)
    return v.with_overrides(over)


def _closed_form(v, ky, kpsi, conicity):
    return routh_hurwitz_single_wheelset(
        v.get("wheelset.mass_kg"),
        v.get("wheelset.yaw_inertia_kgm2"),
        ky,
        kpsi,
        v.get("contact.longitudinal_creep_n"),
        v.get("contact.lateral_creep_n"),
        v.get("wheelset.semi_contact_distance_m"),
        v.get("wheelset.rolling_radius_m"),
        conicity,
    )


GRID = [
    (ky, kpsi, lam)
    for ky in (2e5, 2e6, 2e7)
    for kpsi in (1e5, 1e6, 1e7)
    for lam in (0.05, 0.15, 0.4)
]


def test_grid_contains_always_stable_cases():
    stable = [g for g in GRID if math.isinf(_closed_form(load_vehicle(SINGLE), *g))]
    assert len(stable) >= 3


@pytest.mark.parametrize(("ky", "kpsi", "lam"), GRID)
def test_single_wheelset_critical_speed_matches_routh_hurwitz(ky, kpsi, lam):
    v = _single(ky, kpsi, lam)
    expected = _closed_form(v, ky, kpsi, lam)
    res = critical_speeds(build_model(v), v_min=0.5, v_max=2000.0, n_grid=200)
    if math.isinf(expected):
        assert res.overall_mps is None, (
            f"closed form stable at all speeds, eig says {res.overall_mps}"
        )
    else:
        assert res.overall_mps is not None
        assert res.overall_mps == pytest.approx(expected, rel=1e-3)


def test_klingel_wavelength_free_wheelset_tangent_track():
    v = _single(0.0, 0.0, 0.15)
    model = build_model(v)
    r0, b, lam = 0.46, v.get("wheelset.semi_contact_distance_m"), 0.15
    L = 2 * math.pi * math.sqrt(r0 * b / lam)
    for V in (0.5, 1.0, 2.0):
        osc = [m for m in modes(model, V) if m.oscillatory]
        assert len(osc) == 1
        assert osc[0].frequency_hz == pytest.approx(V / L, rel=0.01)


def test_klingel_on_rollers_uses_corrected_conicity():
    R = 0.685
    v = _single(0.0, 0.0, 0.15, **{"contact.roller_radius_m": R})
    model = build_model(v)
    r0, b, lam = 0.46, v.get("wheelset.semi_contact_distance_m"), 0.15
    d0 = v.get("contact.nominal_contact_angle_rad")
    t = math.tan(d0)
    lam_x = lam + r0 / R * (lam - t * b / (b - t * r0))  # docs/physics.md §3.1
    L_rig = 2 * math.pi * math.sqrt(r0 * b / lam_x)
    osc = [m for m in modes(model, 1.0) if m.oscillatory]
    assert osc[0].frequency_hz == pytest.approx(1.0 / L_rig, rel=0.01)
    # and it differs from the tangent-track value by more than the tolerance
    assert abs(osc[0].frequency_hz * 2 * math.pi * math.sqrt(r0 * b / lam) - 1.0) > 0.1


def test_overall_root_is_a_zero_of_the_least_damping_ratio():
    model = build_model(load_vehicle("high_speed_train", {"contact.conicity": 0.52}))
    res = critical_speeds(model, 5.0, 250.0)
    Vc = res.overall_mps
    assert Vc is not None
    assert abs(least_damping_ratio(model, Vc)) < 1e-6
    assert least_damping_ratio(model, Vc * 0.99) > 0
    assert least_damping_ratio(model, Vc * 1.01) < 0
    assert res.limiting_mode in res.per_mode
    assert res.per_mode[res.limiting_mode] == pytest.approx(Vc, rel=1e-3)


def test_mode_labels_and_damping_ratio_definition():
    model = build_model(load_vehicle("sun2013_15dof"))
    ms = modes(model, 50.0)
    for m in ms:
        lam = m.eigenvalue
        assert m.damping_ratio == pytest.approx(-lam.real / abs(lam))
        assert sum(m.participation.values()) == pytest.approx(1.0, abs=1e-2)
    labels = {m.label for m in ms}
    assert "carbody lateral" in labels
    assert any("bogie frame yaw" in lab for lab in labels)


def test_tracking_is_continuous():
    model = build_model(load_vehicle("high_speed_train"))
    speeds = np.linspace(10, 150, 60)
    tr = track_modes(model, speeds)
    lam = tr.eigenvalues
    jump = np.abs(np.diff(lam, axis=0)) / np.maximum(np.abs(lam[:-1]), 1.0)
    assert np.median(jump) < 0.05
    assert len(set(tr.names)) == len(tr.names)


def test_sensitivity_matches_closed_form_derivative():
    ky, kpsi, lam = 2e6, 1e6, 0.15
    v = _single(ky, kpsi, lam)
    h = 1e-4
    cf = lambda x: _closed_form(v, ky, kpsi, x)  # noqa: E731
    exact = (cf(lam * (1 + h)) - cf(lam * (1 - h))) / (2 * h) / cf(lam)
    sens = sensitivity(v, "contact.conicity", rel_step=0.01, v_min=1.0, v_max=300.0)
    assert sens == pytest.approx(exact, rel=0.01)
    assert sens < 0  # more conicity, lower critical speed


def test_sweep_matches_closed_form():
    ky, kpsi = 2e6, 1e6
    v = _single(ky, kpsi, 0.15)
    lams = [0.05, 0.1, 0.2, 0.3]
    got = sweep(v, "contact.conicity", lams, v_min=1.0, v_max=300.0)
    want = [_closed_form(v, ky, kpsi, x) for x in lams]
    np.testing.assert_allclose(got, want, rtol=1e-3)


def test_roller_rig_lowers_critical_speed():
    track = build_model(
        load_vehicle(
            "high_speed_train", {"contact.roller_radius_m": math.inf, "contact.conicity": 0.52}
        )
    )
    rig = build_model(load_vehicle("high_speed_train", {"contact.conicity": 0.52}))
    vt = critical_speeds(track, 5, 300).overall_mps
    vr = critical_speeds(rig, 5, 300).overall_mps
    assert vr < vt


def test_mr_equivalent_damping_equals_passive():
    v = load_vehicle("high_speed_train")
    c = v.get("secondary.lateral_damping_ns_per_m")
    a = build_model(v).state_matrix(80.0)
    b = build_model(v, mr_equivalent_damping_ns_per_m=c).state_matrix(80.0)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize(
    "vehicle", ["high_speed_train", "sun2013_15dof", "commuter_17dof", "addis_ababa_lrv"]
)
def test_the_stacked_speed_scan_solves_the_same_eigenproblems_as_one_speed_at_a_time(vehicle):
    """The critical-speed scan builds A(V) for all speeds at once (creep damping as
    C(1 m/s)/V) and solves them in one stacked call (issue 18, item 1): the same matrices
    and the same least damping ratios, bit for bit, as state_matrix and
    least_damping_ratio speed by speed."""
    model = build_model(load_vehicle(vehicle))
    speeds = np.linspace(5.0, 600.0, 60)
    stack = model.state_matrices(speeds)
    for A, V in zip(stack, speeds, strict=True):
        assert np.array_equal(A, model.state_matrix(float(V)))
    one_by_one = [least_damping_ratio(model, float(V)) for V in speeds]
    assert np.array_equal(least_damping_ratios(model, speeds), one_by_one)
