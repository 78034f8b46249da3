"""Sobol estimator (Ishigami, additive case), surrogates and the critical-speed indices."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rig_studies import global_sensitivity as gs
from rig_studies import surrogates as sg
from rig_studies.sensitivity import short_name as short

PI = math.pi
ISHIGAMI_TOL = 0.02  # absolute, at n = 4096 (5 seeds seen within 0.0025)


def _ishigami(X: np.ndarray) -> np.ndarray:
    return gs.ishigami(X.T)


def test_ishigami_exact_values():
    first, total = gs.ishigami_indices()
    np.testing.assert_allclose(first, [0.3139, 0.4424, 0.0], atol=1e-4)
    np.testing.assert_allclose(total, [0.5576, 0.4424, 0.2437], atol=1e-4)


@pytest.mark.parametrize("seed", [0, 1])
def test_sobol_recovers_ishigami_indices(seed):
    r = gs.sobol_indices_of(_ishigami, [(-PI, PI)] * 3, 4096, seed=seed, n_resamples=0)
    first, total = gs.ishigami_indices()
    np.testing.assert_allclose(r.first_order, first, atol=ISHIGAMI_TOL)
    np.testing.assert_allclose(r.total_order, total, atol=ISHIGAMI_TOL)
    assert r.n_evaluations == 4096 * 5
    assert r.ranking()[0] == "x1"


def test_ishigami_exact_inside_bootstrap_interval():
    r = gs.sobol_indices_of(_ishigami, [(-PI, PI)] * 3, 1024, seed=3, n_resamples=200)
    first, total = gs.ishigami_indices()
    assert np.all(r.first_ci[:, 0] <= first + 0.01) and np.all(first - 0.01 <= r.first_ci[:, 1])
    assert np.all(r.total_ci[:, 0] <= total + 0.01) and np.all(total - 0.01 <= r.total_ci[:, 1])


def test_additive_linear_function_indices():
    # y = 2 x1 + x2 on [0, 1]²: V1 = 4/12, V2 = 1/12 -> S1 = 0.8, S2 = 0.2, no interaction
    r = gs.sobol_indices_of(lambda X: 2 * X[:, 0] + X[:, 1], [(0, 1), (0, 1)], 2048, n_resamples=0)
    np.testing.assert_allclose(r.first_order, [0.8, 0.2], atol=0.01)
    np.testing.assert_allclose(r.total_order, [0.8, 0.2], atol=0.01)


def test_saltelli_points_structure():
    P = gs.saltelli_points(3, 8, seed=0)
    A, B, AB = P[:8], P[8:16], P[16:].reshape(3, 8, 3)
    for i in range(3):
        np.testing.assert_array_equal(AB[i][:, i], B[:, i])
        others = [j for j in range(3) if j != i]
        np.testing.assert_array_equal(AB[i][:, others], A[:, others])
    with pytest.raises(ValueError):
        gs.saltelli_points(3, 10)


def test_quadratic_surface_exact_and_gp_accurate():
    rng = np.random.default_rng(0)
    X = rng.random((40, 3))
    y = 1 + X[:, 0] - 2 * X[:, 1] ** 2 + 0.5 * X[:, 0] * X[:, 2]
    cvq = sg.cross_validate(sg.QuadraticSurface, X, y, folds=5)
    assert cvq.q2 > 0.999999
    y2 = np.sin(3 * X[:, 0]) + X[:, 1]
    cvg = sg.cross_validate(sg.GaussianProcess, X, y2, folds=5)
    assert cvg.q2 > 0.95
    cvq2 = sg.cross_validate(sg.QuadraticSurface, X, y2, folds=5)
    assert cvq2.q2 < cvg.q2  # sin(3x) is not quadratic: the GP must do better


def test_svr_fits_a_smooth_response():
    rng = np.random.default_rng(0)
    X = rng.random((80, 3))
    y = np.sin(3 * X[:, 0]) + X[:, 1]
    assert sg.cross_validate(sg.SupportVectorRegression, X, y, folds=5).q2 > 0.9


def test_learning_curve_rises_with_the_training_runs():
    rng = np.random.default_rng(2)
    X = rng.random((120, 3))
    y = np.sin(4 * X[:, 0]) * np.cos(2 * X[:, 1]) + 0.3 * X[:, 2]
    curve = sg.learning_curve(sg.GaussianProcess, X, y, (10, 30, 120), folds=5)
    assert [n for n, _ in curve] == [10, 30, 120]
    assert curve[0][1] < curve[-1][1] and curve[-1][1] > 0.95


def _study(q2: float) -> gs.SurrogateStudy:
    names = list(gs.TABLE2)
    total = np.array([0.1, 0.2, 0.05, 0.7, 0.0])
    sobol = gs.SobolResult(names, total * 0.8, total, np.zeros((5, 2)), np.zeros((5, 2)), 64,
                           448, "A_high (surrogate)")  # fmt: skip
    cv = {"gp": sg.CrossValidation("gp", 5, q2, 0.1, np.zeros(3))}
    return gs.SurrogateStudy("A_high", "en14363_rms_mps2", np.zeros((3, 5)), np.ones(3), cv,
                             "gp", sobol, {"speed_kmh": 400.0}, 1.0, [(50, q2)],
                             inert=["secondary.lateral_damping_ns_per_m"])  # fmt: skip


def test_report_withholds_indices_from_a_surrogate_below_q2_min():
    low = "\n".join(gs.surrogate_section(_study(sg.Q2_MIN - 0.01)))
    assert "Sobol indices withheld" in low and "S_Ti [95 % CI]" not in low
    high = "\n".join(gs.surrogate_section(_study(0.9)))
    assert "Sobol indices withheld" not in high
    assert "seed 002 Fig. 2a" in high and "| Kyd | 0.700" in high and "highly sensitive" in high
    assert "Csy (`secondary.lateral_damping_ns_per_m`) does not reach the loop" in high


@pytest.mark.slow
def test_time_domain_surrogates_earn_their_indices():
    """Seed 002 §2.3's design: 300 LHS runs over the full Table 2 ranges at seed 002's
    conicities, both responses above Q2_MIN; A_high led by K_yd as in seed 002 Fig. 2a;
    W_low's leading three are seed 002's sensitive set less C_sy, which the rig's MR
    dampers replace (found inert by the study itself)."""
    a = gs.time_domain_indices("A_high", log_output=True, max_workers=2)
    w = gs.time_domain_indices("W_low", max_workers=2)
    for st in (a, w):
        assert len(st.values) >= 300 and st.trusted, (st.output, st.cv[st.chosen].q2)
        assert st.inert == ["secondary.lateral_damping_ns_per_m"], (st.output, st.inert)
        assert st.learning_curve[-1][0] == 300
    assert a.sobol.ranking()[0] == "secondary.yaw_damper_series_stiffness_n_per_m"
    top3 = {short(k) for k in w.sobol.ranking()[:3]}
    assert top3 == {"Kpx", "Cyd", "Kyd"}


def test_cross_validation_detects_noise():
    rng = np.random.default_rng(1)
    X = rng.random((30, 2))
    cv = sg.cross_validate(sg.QuadraticSurface, X, rng.normal(size=30), folds=5)
    assert cv.q2 < 0.2


def test_critical_speed_indices_small():
    r = gs.critical_speed_indices("high_speed_train", n=4, max_workers=1)
    assert r.names == list(gs.TABLE2)
    assert r.first_order.shape == (5,) and np.isfinite(r.total_order).all()
    assert r.n_evaluations == 4 * 7
    assert any("censored" in n for n in r.notes)


@pytest.mark.slow
def test_critical_speed_indices_yaw_damper_stiffness_dominates():
    r = gs.critical_speed_indices("high_speed_train", n=128)
    assert r.ranking()[0] == "secondary.yaw_damper_series_stiffness_n_per_m"


@pytest.mark.slow
def test_time_domain_surrogate_runs():
    st = gs.time_domain_indices("A_high", n_train=16, n_sobol=256, duration_s=1.5, folds=4)
    assert set(st.cv) == {"gp", "svr", "quadratic"}
    assert st.sobol.first_order.shape == (5,)
    assert np.isfinite(st.values).sum() >= 10
