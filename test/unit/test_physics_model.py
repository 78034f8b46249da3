"""Structure of the assembled matrices, kinematics, DOF sets of the seeds, damper geometry."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_sim.core.vehicle import build_model, load_vehicle

VEHICLES = [
    "high_speed_train",
    "sun2013_15dof",
    "commuter_17dof",
    "addis_ababa_lrv",
    "manchester_benchmark_1",
    "single_wheelset_fixed_frame",
]


@pytest.mark.parametrize("name", VEHICLES)
def test_mass_matrix_symmetric_positive_definite(name):
    M = build_model(load_vehicle(name)).mass_matrix()
    np.testing.assert_array_equal(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0


@pytest.mark.parametrize("name", VEHICLES)
def test_stiffness_symmetric_at_standstill_without_creep(name):
    model = build_model(load_vehicle(name))
    K = model.stiffness_matrix(1.0, include_creep=False)
    np.testing.assert_allclose(K, K.T, rtol=0, atol=1e-9 * np.abs(K).max())
    # with creep it is not (conicity and yaw-lateral creep coupling)
    Kc = model.stiffness_matrix(1.0, include_creep=True)
    assert np.abs(Kc - Kc.T).max() > 1e3


@pytest.mark.parametrize("name", VEHICLES)
def test_passive_damping_positive_semidefinite(name):
    C = build_model(load_vehicle(name)).suspension_damping()
    np.testing.assert_allclose(C, C.T, atol=1e-9 * max(np.abs(C).max(), 1.0))
    assert np.linalg.eigvalsh(C).min() > -1e-9 * max(np.abs(C).max(), 1.0)


def _dof_set(model):
    return {(model.body(n.split(".")[0]).label, n.split(".")[1]) for n in model.dof_names}


def test_sun2013_has_seed000_table1_dofs():
    # seed 000 Table 1: wheelsets y, psi; truck frames y, psi; carbody y, roll (theta), psi
    want = set()
    for ws in (
        "front bogie leading",
        "front bogie trailing",
        "rear bogie leading",
        "rear bogie trailing",
    ):
        want |= {(f"{ws} wheelset", "lateral"), (f"{ws} wheelset", "yaw")}
    for b in ("front bogie frame", "rear bogie frame"):
        want |= {(b, "lateral"), (b, "yaw")}
    want |= {("carbody", "lateral"), ("carbody", "roll"), ("carbody", "yaw")}
    model = build_model(load_vehicle("sun2013_15dof"))
    assert model.n_dof == 15
    assert _dof_set(model) == want


def test_commuter_has_seed001_table1_dofs():
    # seed 001 Table 1: wheel-sets y, psi; bogies y, psi, roll; car-body y, psi, roll
    want = set()
    for ws in (
        "front bogie leading",
        "front bogie trailing",
        "rear bogie leading",
        "rear bogie trailing",
    ):
        want |= {(f"{ws} wheelset", "lateral"), (f"{ws} wheelset", "yaw")}
    for b in ("front bogie frame", "rear bogie frame", "carbody"):
        want |= {(b, "lateral"), (b, "yaw"), (b, "roll")}
    model = build_model(load_vehicle("commuter_17dof"))
    assert model.n_dof == 17
    assert _dof_set(model) == want


def test_point_kinematics_against_rotation_matrices():
    model = build_model(load_vehicle("high_speed_train"))
    body = model.body("front_bogie")
    point = (body.x_m + 1.1, 0.9, body.z_m - 0.3)
    q = np.zeros(model.n_dof)
    psi, phi, y = 1e-6, 2e-6, 3e-6
    q[model.dof_index["front_bogie.yaw"]] = psi
    q[model.dof_index["front_bogie.roll"]] = phi
    q[model.dof_index["front_bogie.lateral"]] = y
    r = np.array(point) - np.array([body.x_m, 0.0, body.z_m])
    Rz = np.array(
        [[math.cos(psi), -math.sin(psi), 0], [math.sin(psi), math.cos(psi), 0], [0, 0, 1]]
    )
    Rx = np.array(
        [[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]]
    )
    moved = Rz @ Rx @ r + np.array([0, y, 0])
    for k, d in enumerate("xyz"):
        got = model.point_jacobian("front_bogie", point, d) @ q
        assert got == pytest.approx(moved[k] - r[k], abs=1e-11)


def test_damper_stroke_matrix_geometry_and_sign():
    v = load_vehicle("high_speed_train")
    model = build_model(v, mr_dampers=True)
    assert model.damper_names == (
        "front_bogie_left",
        "front_bogie_right",
        "rear_bogie_left",
        "rear_bogie_right",
    )
    D = model.damper_stroke_matrix()
    idx = model.dof_index
    lb = v.get("bogie.semi_spacing_m")
    zd = v.get("secondary.lateral_damper_height_m")
    q = np.zeros(model.n_dof)
    q[idx["carbody.yaw"]] = 1e-3
    np.testing.assert_allclose(D @ q, [lb * 1e-3] * 2 + [-lb * 1e-3] * 2)
    q[:] = 0
    q[idx["carbody.roll"]] = 1e-3
    np.testing.assert_allclose(D @ q, [-(zd - v.get("carbody.cog_height_m")) * 1e-3] * 4)
    q[:] = 0
    q[idx["rear_bogie.lateral"]] = 1e-3
    np.testing.assert_allclose(D @ q, [0, 0, -1e-3, -1e-3])
    # passive dampers = c D^T D; MR model has no passive lateral damper
    c = v.get("secondary.lateral_damping_ns_per_m")
    diff = build_model(v).suspension_damping() - model.suspension_damping()
    np.testing.assert_allclose(diff, c * D.T @ D, atol=1e-6)
    # the input matrix applies -D^T F
    B = model.damper_input_matrix()
    F = np.array([1.0, 2.0, 3.0, 4.0])
    n = model.n_dof
    np.testing.assert_allclose(B[n : 2 * n] @ F, (-D.T @ F) / np.diag(model.mass_matrix()))


def test_no_bogies_means_no_dampers():
    model = build_model(load_vehicle("single_wheelset_fixed_frame"), mr_dampers=True)
    assert model.damper_names == ()
    assert model.damper_stroke_matrix().shape == (0, model.n_dof)


def test_stiff_maxwell_element_tends_to_viscous_damper():
    base = load_vehicle("high_speed_train")
    stiff = build_model(
        base.with_overrides({"secondary.yaw_damper_series_stiffness_n_per_m": 1e12})
    )
    visc = build_model(
        base.with_overrides({"secondary.yaw_damper_series_stiffness_n_per_m": math.inf})
    )
    assert stiff.n_internal == 4 and visc.n_internal == 0
    w_s = np.linalg.eigvals(stiff.state_matrix(60.0))
    w_v = np.linalg.eigvals(visc.state_matrix(60.0))
    w_s = w_s[np.abs(w_s) < 1e4]  # drop the fast internal relaxation poles (~ks/c)
    osc_s = np.sort_complex(w_s[w_s.imag > 1e-6])
    osc_v = np.sort_complex(w_v[w_v.imag > 1e-6])
    np.testing.assert_allclose(osc_s, osc_v, rtol=1e-3)


def test_effective_conicity_roller_correction():
    v = load_vehicle("high_speed_train")
    c = build_model(v).contacts[0]
    # lambda_e + (r0/R)(lambda_e - t b/(b - t r0)), t = tan(delta0) (docs/physics.md §3.1)
    t, b = math.tan(0.025), v.get("wheelset.semi_contact_distance_m")
    assert c.effective_conicity == pytest.approx(
        0.15 + 0.46 / 0.685 * (0.15 - t * b / (b - t * 0.46))
    )
    c_t = build_model(v.with_overrides({"contact.roller_radius_m": math.inf})).contacts[0]
    assert c_t.effective_conicity == 0.15


def test_state_matrix_structure():
    model = build_model(load_vehicle("high_speed_train"))
    A = model.state_matrix(70.0)
    n = model.n_dof
    np.testing.assert_array_equal(A[:n, n : 2 * n], np.eye(n))
    assert A.shape == (model.n_state, model.n_state)
    E = model.excitation_input_matrix(70.0)
    assert E.shape == (model.n_state, 3 * len(model.contacts))
    with pytest.raises(ValueError, match="speed_mps"):
        model.state_matrix(0.0)
