"""MR damper models: Spencer 1997 checks, integration convergence, railway set, validation."""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy.integrate import solve_ivp

from damper_ctrl.core.mr_damper import (
    ForceCurrentMap,
    MRDamperBank,
    equivalent_viscous_damping,
    harmonic_loops,
    load_damper,
    params_from_dict,
    quasi_static_force,
)
from rig_common.resources import resolve_config

VOLTAGES = [0.0, 0.5, 1.0, 1.5, 2.0, 2.25]


@pytest.fixture(scope="module")
def spencer():
    return load_damper("spencer1997")


@pytest.fixture(scope="module")
def railway():
    return load_damper("railway_secondary_lateral")


@pytest.fixture(scope="module")
def spencer_loops(spencer):
    return harmonic_loops(spencer, 0.015, 2.5, VOLTAGES)


def _raw(name: str) -> dict:
    with open(resolve_config("dampers", name), encoding="utf-8") as fh:
        return yaml.safe_load(fh)


# -- Spencer et al. 1997 at 2.5 Hz, ±15 mm, 0-2.25 V (issue 4) -----------------


def test_spencer_published_set_loaded(spencer):
    c = spencer.coefficients
    assert spencer.model == "spencer1997" and spencer.command_unit == "V"
    assert spencer.max_current_a == 2.25
    assert (c.c0a_ns_per_m, c.alpha_b_n_per_m_v, c.A, c.n, c.eta_per_s) == (
        2100.0,
        69500.0,
        301.0,
        2.0,
        190.0,
    )
    assert math.isclose(spencer.z_max, math.sqrt(301 / 7.26e6))


def test_spencer_peak_force_rises_with_voltage(spencer_loops):
    peaks = spencer_loops.peak_force_n
    assert np.all(np.diff(peaks) > 0.0), peaks
    # order of magnitude of the Spencer 1997 laboratory damper: 0.5-2 kN
    assert 400.0 < peaks[0] < 900.0 and 1200.0 < peaks[-1] < 2200.0


def test_spencer_loops_show_hysteresis_and_dissipate(spencer_loops):
    L = spencer_loops
    energy = L.energy_per_cycle_j
    assert np.all(energy > 0.0)
    # non-zero loop area: more than 20 % of the rectangle peak force x 4 X ...
    assert np.all(energy > 0.2 * L.peak_force_n * 4 * L.amplitude_m)
    # ... and a force-velocity loop that does not collapse onto a curve (Spencer 1997
    # Fig. 7: the F-v loop opens at low velocity): |closed integral F dv| > 3 % of the box
    v = L.stroke_rate_m_s
    fv_area = np.abs(np.sum(0.5 * (L.force_n[:, 1:] + L.force_n[:, :-1]) * np.diff(v), axis=1))
    assert np.all(fv_area > 0.03 * L.peak_force_n * 2 * v.max()), fv_area


@pytest.mark.parametrize("substeps", [2, 8])
def test_spencer_substep_halving_changes_peak_less_than_half_percent(spencer, substeps):
    a = harmonic_loops(spencer, 0.015, 2.5, VOLTAGES, substeps=substeps)
    b = harmonic_loops(spencer, 0.015, 2.5, VOLTAGES, substeps=2 * substeps)
    rel = np.abs(a.peak_force_n - b.peak_force_n) / b.peak_force_n
    assert np.all(rel < 0.005), rel
    rel_e = np.abs(a.energy_per_cycle_j - b.energy_per_cycle_j) / b.energy_per_cycle_j
    assert np.all(rel_e < 0.005), rel_e


def _spencer_reference(params, v_cmd: float, X: float, f: float, cycles: int = 3):
    """Independent stiff (Radau) integration of Spencer's Eq. with exact kinematics."""
    c = params.coefficients
    w = 2 * math.pi * f

    def rhs(t, s):
        y, z, u = s
        x, xd = X * math.sin(w * t), X * w * math.cos(w * t)
        alpha = c.alpha_a_n_per_m + c.alpha_b_n_per_m_v * u
        c0 = c.c0a_ns_per_m + c.c0b_ns_per_m_v * u
        c1 = c.c1a_ns_per_m + c.c1b_ns_per_m_v * u
        yd = (alpha * z + c0 * xd + c.k0_n_per_m * (x - y)) / (c0 + c1)
        r = xd - yd
        zd = -c.gamma_per_m2 * abs(r) * z * abs(z) - c.beta_per_m2 * r * z * z + c.A * r
        return [yd, zd, -c.eta_per_s * (u - v_cmd)]

    T = cycles / f
    t_eval = np.linspace((cycles - 1) / f, T, 4001)
    sol = solve_ivp(rhs, (0, T), [0, 0, 0], method="Radau", t_eval=t_eval, rtol=1e-9, atol=1e-12)
    y, z, u = sol.y
    x = X * np.sin(w * t_eval)
    xd = X * w * np.cos(w * t_eval)
    alpha = c.alpha_a_n_per_m + c.alpha_b_n_per_m_v * u
    c0 = c.c0a_ns_per_m + c.c0b_ns_per_m_v * u
    c1 = c.c1a_ns_per_m + c.c1b_ns_per_m_v * u
    yd = (alpha * z + c0 * xd + c.k0_n_per_m * (x - y)) / (c0 + c1)
    F = c1 * yd + c.k1_n_per_m * (x - c.x0_m)
    return x, F


@pytest.mark.parametrize("volts", [0.0, 2.25])
def test_spencer_matches_independent_stiff_solver(spencer, volts):
    x, F = _spencer_reference(spencer, volts, 0.015, 2.5)
    L = harmonic_loops(spencer, 0.015, 2.5, [volts])
    assert abs(L.peak_force_n[0] - np.max(np.abs(F))) < 0.005 * np.max(np.abs(F))
    e_ref = np.trapezoid(F, x)
    assert abs(L.energy_per_cycle_j[0] - e_ref) < 0.01 * e_ref


def test_state_is_carried_between_calls(spencer):
    """One 1 ms call with 8 sub-steps == two 0.5 ms calls with 4 (linear kinematics)."""
    a = MRDamperBank(spencer, 1, control_period_s=1e-3, substeps=8)
    b = MRDamperBank(spencer, 1, control_period_s=5e-4, substeps=4)
    cmd = np.array([1.2])
    for k in range(200):
        x1, v1 = np.array([1e-4 * (k + 1)]), np.array([0.1])
        xm = np.array([1e-4 * (k + 0.5)])
        fa = a.step(x1, v1, cmd)
        b.step(xm, v1, cmd)
        fb = b.step(x1, v1, cmd)
    assert fa[0] == pytest.approx(fb[0], rel=1e-6)
    assert np.allclose([a.z, a.y, a.u], [b.z, b.y, b.u], rtol=1e-6, atol=1e-12)


def test_bank_is_deterministic_and_vectorised(railway):
    rng = np.random.default_rng(1)
    xs = np.cumsum(rng.normal(0, 1e-4, (300, 4)), axis=0)
    vs = rng.normal(0, 0.1, (300, 4))
    cur = rng.uniform(0, 1.5, (300, 4))
    outs = []
    for _ in range(2):
        bank = MRDamperBank(railway, 4)
        outs.append(np.array([bank.step(x, v, i) for x, v, i in zip(xs, vs, cur, strict=True)]))
    assert np.array_equal(outs[0], outs[1])
    single = MRDamperBank(railway, 1)
    col = np.array(
        [single.step(x[2:3], v[2:3], i[2:3])[0] for x, v, i in zip(xs, vs, cur, strict=True)]
    )
    assert np.array_equal(col, outs[0][:, 2])


def test_bouc_wen_variable_stays_bounded(railway, spencer):
    rng = np.random.default_rng(7)
    for p in (railway, spencer):
        bank = MRDamperBank(p, 3)
        x = np.zeros(3)
        for _ in range(2000):
            v = rng.normal(0, 0.3, 3)
            x = x + v * 1e-3
            bank.step(x, v, rng.uniform(0, p.max_current_a, 3))
            assert np.all(np.abs(bank.z) <= p.z_max * (1 + 1e-9))


def test_bank_rejects_bad_inputs(railway):
    bank = MRDamperBank(railway, 2)
    with pytest.raises(ValueError, match="shape"):
        bank.step(np.zeros(3), np.zeros(3), np.zeros(3))
    with pytest.raises(ValueError, match="non-finite"):
        bank.step(np.array([0.0, np.nan]), np.zeros(2), np.zeros(2))
    with pytest.raises(ValueError, match="substeps"):
        MRDamperBank(railway, 2, substeps=0)


# -- seed 000 large-scale model, railway set ---------------------------------


def test_railway_sizing_targets():
    """The withdrawn set keeps its issue 4 targets (10-20 kN at 0.1 m/s at 1.5 A; off
    state ~ the 15 kN s/m passive); the grounded set: test_seed000_study.py."""
    railway = load_damper("railway_secondary_lateral_stiff")
    f_full = quasi_static_force(railway, 0.1, 1.5)
    assert 10e3 <= f_full <= 20e3
    f = 0.1 / (2 * math.pi * 0.015)  # ±15 mm, 0.1 m/s peak
    c_off = equivalent_viscous_damping(railway, 0.0, 0.015, f)
    assert c_off == pytest.approx(15e3, rel=0.05)  # seed 002 Table A1
    L = harmonic_loops(railway, 0.015, f, [0.0, 0.5, 1.0, 1.5])
    assert np.all(np.diff(L.peak_force_n) > 0)
    assert 10e3 <= L.peak_force_n[-1] <= 20e3


def test_large_scale_post_yield_closed_form(railway):
    """At peak velocity (x = 0, xdd = 0) z has saturated: F = alpha(I) z_max + c0(v) v."""
    f = 1.0
    X = 0.015
    L = harmonic_loops(railway, X, f, [0.0, 0.75, 1.5])
    k = np.argmin(np.abs(L.time_s - L.time_s[0]))  # t = whole cycles: x = 0, v = +max
    v = L.stroke_rate_m_s[k]
    expected = quasi_static_force(railway, v, L.currents)
    assert np.allclose(L.force_n[:, k], expected, rtol=2e-3)


def _large_dict(**overrides) -> dict:
    d = copy.deepcopy(_raw("railway_secondary_lateral"))
    d["parameters"].update(overrides)
    return d


def test_equivalent_damping_closed_forms():
    """Pure viscous -> c_eq = a1; pure (rigid-plastic) friction -> 4 F_y / (pi w X)."""
    visc = params_from_dict(
        _large_dict(
            alpha_n=[0.0], a1_ns_per_m=[12345.0], a2_s_per_m=[0.0], k0_n_per_m=0.0, m0_kg=0.0
        )
    )
    assert equivalent_viscous_damping(visc, 0.0, 0.01, 2.0) == pytest.approx(12345.0, rel=1e-3)
    fy, A = 2000.0, 1e5
    fric = params_from_dict(
        _large_dict(
            alpha_n=[fy],
            a1_ns_per_m=[0.0],
            a2_s_per_m=[0.0],
            k0_n_per_m=0.0,
            m0_kg=0.0,
            A=A,
            gamma=A / 2,
            beta=A / 2,
        )
    )
    X, f = 0.01, 1.0
    expected = 4 * fy / (math.pi * 2 * math.pi * f * X)
    assert equivalent_viscous_damping(fric, 0.0, X, f) == pytest.approx(expected, rel=0.01)


def test_friction_offset_and_accumulator_terms():
    p = params_from_dict(_large_dict(f0_n=123.0, k0_n_per_m=1000.0, x0_m=0.01))
    bank = MRDamperBank(p, 1)
    f = bank.step(np.array([0.02]), np.array([0.0]), np.array([0.0]))
    assert f[0] == pytest.approx(123.0 + 1000.0 * (0.02 - 0.01))


def test_force_current_map_is_monotone_inverse(railway, spencer):
    for p in (railway, spencer):
        fmap = ForceCurrentMap(p)
        rates = np.linspace(0.0, 0.6, 25)
        for r in rates:
            lo, hi = quasi_static_force(p, r, 0.0), quasi_static_force(p, r, p.max_current_a)
            forces = np.linspace(0.0, 1.2 * hi, 40)
            cur = fmap.current_for_force(forces, np.full(forces.size, r))
            assert np.all(np.diff(cur) >= -1e-12)
            assert np.all((cur >= 0) & (cur <= p.max_current_a))
            if r <= p.max_stroke_rate_m_s:
                assert np.all(cur[forces <= 0.99 * lo] == 0.0)
            inside = (forces > lo * 1.001) & (forces < hi * 0.999)
            if r <= p.max_stroke_rate_m_s and inside.any():
                back = quasi_static_force(p, r, cur[inside])
                assert np.allclose(back, forces[inside], rtol=5e-3)


# -- validation ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d["parameters"].update(c0a_ns_per_m=-1.0), "c0a_ns_per_m"),
        (lambda d: d["parameters"].update(A="x"), "parameters.A"),
        (lambda d: d["parameters"].pop("eta_per_s"), "eta_per_s"),
        (lambda d: d["parameters"].update(bogus=1.0), "bogus"),
        (lambda d: d.update(command={"unit": "A", "max": 2.25}), "command.unit"),
        (lambda d: d.update(command={"unit": "V", "max": 0.0}), "command.max"),
        (lambda d: d.update(model="bingham"), "model"),
        (lambda d: d["parameters"].update(gamma_per_m2=1.0), "gamma"),
    ],
)
def test_spencer_validation_names_key(tmp_path: Path, mutate, needle):
    d = _raw("spencer1997")
    mutate(d)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(d))
    with pytest.raises(ValueError, match=needle) as exc:
        load_damper(str(path))
    assert "bad.yaml" in str(exc.value)


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ({"alpha_n": [1000.0, -500.0]}, "alpha_n"),
        ({"a1_ns_per_m": [1000.0, -2000.0]}, "a1_ns_per_m"),
        ({"a2_s_per_m": [50.0]}, "a2_s_per_m"),
        ({"p": 0.0}, "parameters.p"),
        ({"n": 0.5}, "parameters.n"),
    ],
)
def test_large_scale_validation_names_key(override, needle):
    with pytest.raises(ValueError, match=needle):
        params_from_dict(_large_dict(**override), where="railway.yaml")


def test_unknown_name_lists_known_sets():
    with pytest.raises(FileNotFoundError, match="railway_secondary_lateral"):
        load_damper("no_such_damper")


def test_yaw_file_is_not_an_mr_damper():
    with pytest.raises(ValueError, match="model"):
        load_damper("yaw_fss")
