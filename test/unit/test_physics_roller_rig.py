"""Roller-rig contact terms (docs/physics.md §3.1): geometry, limits and the closed form.

No published form of the first-order wheelset-on-rollers equations was reachable (see
docs/physics.md §3.1), so these tests check the derivation three independent ways: exact
circle geometry solved numerically (longitudinal creepage), the potential energy of a
yawed wheelset on rollers (gravitational yaw stiffness), and the Routh–Hurwitz critical
speed of REFERENCE.md §2 with the rig terms substituted, against the eigenvalue search.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq, fsolve, minimize

from rig_sim.core.model import ContactElement
from rig_sim.core.stability import critical_speeds, routh_hurwitz_single_wheelset
from rig_sim.core.vehicle import build_model, load_vehicle

SINGLE = "single_wheelset_fixed_frame"
R_DEMO = 0.685  # roller radius of the demo rig (assumed, config/vehicles/high_speed_train.yaml)


def _contact(conicity=0.15, delta0=0.025, R=R_DEMO, factor=1.0, W=113.8e3):
    return ContactElement(
        wheelset="ws",
        conicity=conicity,
        rolling_radius_m=0.46,
        semi_contact_distance_m=0.7465,
        longitudinal_creep_n=9.91e6,
        lateral_creep_n=9.15e6,
        spin_creep_nm=0.0,
        roller_radius_m=R,
        axle_load_n=W,
        gravitational_stiffness_factor=factor,
        nominal_contact_angle_rad=delta0,
    )


# ---------------------------------------------------------------- exact circle geometry


def _profiles(rho_w, rho_r, delta0, r0, R, b):
    """Left wheel tread circle (radius rho_w, inf: a cone) and left roller crown circle.

    Cross-section at x = 0, lateral coordinate s (left +): wheel radius r_w(a) at axial
    position a of the wheelset frame, roller radius h(s) about the roller axis; both equal
    r0 and R at the nominal contact s = a = b, where both have slope tan(delta0) (the wheel
    radius grows towards the flange, the roller radius towards the field side). Exact
    circles, no small-angle expansion. The right side is the mirror image.
    """
    sr, hc = b + rho_r * math.sin(delta0), R - rho_r * math.cos(delta0)

    def h(s):
        return hc + math.sqrt(rho_r**2 - (s - sr) ** 2)

    def dh(s):
        return -(s - sr) / math.sqrt(rho_r**2 - (s - sr) ** 2)

    if math.isinf(rho_w):
        t = math.tan(delta0)

        def r_w(a):
            return r0 - t * (a - b)

        def dr_w(a):
            return -t
    else:
        aw, rc = b + rho_w * math.sin(delta0), r0 + rho_w * math.cos(delta0)

        def r_w(a):
            return rc - math.sqrt(rho_w**2 - (a - aw) ** 2)

        def dr_w(a):
            return (a - aw) / math.sqrt(rho_w**2 - (a - aw) ** 2)

    return h, dh, r_w, dr_w


def _side(y, z, phi, sgn, prof, r0, R, b):
    """(vertical gap, axial position a, lateral position s) of one wheel's contact.

    Wheelset centre (y, z), roll phi (left up); the wheel's lowest points (a, -r_w(a)) in
    the wheelset frame; the roller axis at z = -r0 - R. The contact is where the vertical
    gap wheel - roller is stationary in a. sgn = +1 left, -1 right (mirror).
    """
    h, dh, r_w, dr_w = prof
    c, s_ = math.cos(phi), math.sin(phi)

    def wheel(a):
        r = r_w(sgn * a)
        return y + a * c + r * s_, z + a * s_ - r * c

    def stationary(a):
        dr = sgn * dr_w(sgn * a)
        dY, dZ = c + dr * s_, s_ - dr * c
        return dZ - sgn * dh(sgn * wheel(a)[0]) * dY

    a = brentq(stationary, sgn * b - 0.05, sgn * b + 0.05, xtol=1e-15)
    Y, Z = wheel(a)
    return Z - (-r0 - R + h(sgn * Y)), a, Y


def _wheelset_on_rollers(y, prof, r0, R, b):
    """Both wheels in contact: solve (z, phi); return left/right wheel and roller radii."""

    def gaps(v):
        return [_side(y, v[0], v[1], sg, prof, r0, R, b)[0] for sg in (1, -1)]

    # full_output: no warning when the solve stalls at round-off; the residual is checked
    (z, phi), info, _, _ = fsolve(gaps, [0.0, 0.0], xtol=1e-14, full_output=True)
    assert max(abs(g) for g in info["fvec"]) < 1e-14
    h, _, r_w, _ = prof
    _, aL, sL = _side(y, z, phi, 1, prof, r0, R, b)
    _, aR, sR = _side(y, z, phi, -1, prof, r0, R, b)
    return r_w(aL), h(sL), r_w(-aR), h(-sR), phi


@pytest.mark.parametrize(
    ("rho_w", "rho_r", "delta0"),
    [
        (0.50, 0.30, 0.025),
        (0.36, 0.30, 0.025),
        (1.5, 0.30, 0.05),
        (0.40, 0.08, 0.10),
        (math.inf, 0.30, 0.15),  # a pure cone on a crowned roller
    ],
)
def test_longitudinal_creepage_matches_exact_wheelset_roller_geometry(rho_w, rho_r, delta0):
    """xi_x of the left wheel (central difference in y) against lambda_e + (r0/R)lambda_R.

    lambda_e is the geometry's own equivalent conicity (half the rolling-radius
    difference per y); the wheelset rolls freely on its two rollers.
    """
    r0, R, b, y = 0.46, R_DEMO, 0.7465, 1e-5
    prof = _profiles(rho_w, rho_r, delta0, r0, R, b)
    p, m = _wheelset_on_rollers(y, prof, r0, R, b), _wheelset_on_rollers(-y, prof, r0, R, b)
    lam_e = ((p[0] - p[2]) - (m[0] - m[2])) / (4 * y)
    xi_per_y = ((p[0] - m[0]) / r0 - (p[1] - m[1]) / R) / (2 * y)
    t = math.tan(delta0)
    assert (p[4] - m[4]) / (2 * y) == pytest.approx(t / (b - t * r0), rel=1e-6)  # roll
    c = _contact(conicity=lam_e, delta0=delta0, R=R)
    assert c.effective_conicity / r0 == pytest.approx(xi_per_y, rel=1e-6)
    # the textbook lambda*(1 + r0/R), and the form without the roll, are off by more
    assert abs(lam_e * (1 + r0 / R) / r0 / xi_per_y - 1) > 1e-2
    no_roll = lam_e + r0 / R * (lam_e - t)
    assert abs(no_roll / r0 / xi_per_y - 1) > 1e-3


def test_limits_of_the_roller_term():
    lam, b, r0 = 0.15, 0.7465, 0.46
    # contact point fixed on the roller (knife edge): lambda_e = t b/(b - t r0), no term
    t = lam * b / (b + lam * r0)
    fixed = _contact(conicity=lam, delta0=math.atan(t))
    assert fixed.roller_conicity == pytest.approx(0.0, abs=1e-15)
    assert fixed.effective_conicity == pytest.approx(lam, rel=1e-12)
    # conformal limit tan(delta0) << lambda_e: the textbook lambda (1 + r0/R)
    conformal = _contact(conicity=lam, delta0=0.0)
    assert conformal.effective_conicity == pytest.approx(lam * (1 + r0 / R_DEMO))
    # circular arcs without roll (b -> inf): lambda_R / lambda_e = rho_r / rho_w
    rho_w, rho_r, d0 = 0.5, 0.3, 0.05
    lam_e = math.tan(d0) * rho_w / (rho_w - rho_r)
    c = ContactElement("ws", lam_e, r0, 1e9, 1.0, 1.0, 0.0, R_DEMO, 1.0, 1.0, d0)
    assert c.roller_conicity / c.conicity == pytest.approx(rho_r / rho_w, rel=1e-9)


def test_infinite_roller_radius_is_tangent_track():
    c_inf = _contact(R=math.inf)
    assert c_inf.effective_conicity == c_inf.conicity
    for R in (1e3, 1e6, 1e9):
        c = _contact(R=R)
        assert c.effective_conicity == pytest.approx(c_inf.effective_conicity, rel=2 / R)
        # converges like b / (R tan delta0): the b²/(R + r0) crest term dies slowest
        assert c.yaw_gravitational_stiffness_nm_per_rad == pytest.approx(
            c_inf.yaw_gravitational_stiffness_nm_per_rad, rel=50 / R
        )


def test_rig_model_tends_to_track_model_and_rig_is_slower():
    v = load_vehicle("high_speed_train")
    track = critical_speeds(
        build_model(v.with_overrides({"contact.roller_radius_m": math.inf})), 50.0, 400.0
    ).overall_mps
    far = critical_speeds(
        build_model(v.with_overrides({"contact.roller_radius_m": 1e7})), 50.0, 400.0
    ).overall_mps
    rig = critical_speeds(
        build_model(v.with_overrides({"contact.roller_radius_m": R_DEMO})), 50.0, 400.0
    ).overall_mps
    assert far == pytest.approx(track, rel=1e-5)
    assert rig < track


# ---------------------------------------------------------------- gravitational yaw term


def _yaw_potential(psi, W, b, r0, R):
    """Potential energy of a yawed wheelset of cylindrical wheels on two rollers.

    Each wheel (load W/2) moves by -/+ b*sin(psi) along the rollers' rolling direction;
    its centre stays at distance R + r0 from the roller axis, so it drops.
    """
    x = b * math.sin(psi)
    return 2 * 0.5 * W * math.sqrt((R + r0) ** 2 - x * x)


@pytest.mark.parametrize("R", [0.5, R_DEMO, 2.0])
def test_yaw_gravitational_stiffness_matches_potential_energy(R):
    W, b, r0, h = 113.8e3, 0.7465, 0.46, 1e-4
    k_energy = (
        _yaw_potential(h, W, b, r0, R)
        - 2 * _yaw_potential(0, W, b, r0, R)
        + _yaw_potential(-h, W, b, r0, R)
    ) / h**2
    c = _contact(conicity=0.0, delta0=0.0, R=R, W=W)
    assert c.yaw_gravitational_stiffness_nm_per_rad == pytest.approx(k_energy, rel=1e-5)
    assert c.yaw_gravitational_stiffness_nm_per_rad == pytest.approx(-W * b * b / (R + r0))


def _min_gap_yawed(psi, delta0, r0, R, b, rho_r, rho_w):
    """Least gap between the left wheel of a wheelset yawed by psi and its roller (3-D).

    Exact surfaces: roller of radius R at the nominal contact with a crown circle of
    radius rho_r (slope tan delta0 there), axis along y; wheel tread a circle of radius
    rho_w (inf: a pure cone) with rolling radius r0 and slope tan delta0 at the nominal
    contact; the wheel's points are (a, theta) = (axial position, angle about the axle).
    The right wheel is the image under a half turn about z, so it has the same gap.
    """
    ea = np.array([-math.sin(psi), math.cos(psi), 0.0])
    ef = np.array([math.cos(psi), math.sin(psi), 0.0])
    ez = np.array([0.0, 0.0, 1.0])
    sr, hc = b + rho_r * math.sin(delta0), R - rho_r * math.cos(delta0)
    if math.isinf(rho_w):

        def r_w(a):
            return r0 - math.tan(delta0) * (a - b)
    else:
        aw, rc = b + rho_w * math.sin(delta0), r0 + rho_w * math.cos(delta0)

        def r_w(a):
            return rc - math.sqrt(rho_w**2 - (a - aw) ** 2)

    def gap(p):
        a, th = p
        P = a * ea + r_w(a) * (math.sin(th) * ef - math.cos(th) * ez)
        return math.hypot(P[0], P[2] + r0 + R) - (hc + math.sqrt(rho_r**2 - (P[1] - sr) ** 2))

    opts = {"xatol": 1e-13, "fatol": 1e-17, "maxiter": 40000}
    return minimize(gap, x0=[b, 0.0], method="Nelder-Mead", options=opts).fun


@pytest.mark.parametrize(
    ("delta0", "R", "rho_w"),
    [(0.15, R_DEMO, math.inf), (0.3, 0.5, math.inf), (0.025, R_DEMO, 0.36), (0.1, 1.0, 0.5)],
)
def test_yaw_gravitational_stiffness_matches_3d_contact_geometry(delta0, R, rho_w):
    """k_gpsi = d²U/dpsi² with U = W z: the wheelset drops by the least gap (both wheels)."""
    W, b, r0, psi = 113.8e3, 0.7465, 0.46, 4e-3
    k_energy = -W * 2 * _min_gap_yawed(psi, delta0, r0, R, b, 0.30, rho_w) / psi**2
    c = _contact(conicity=0.15, delta0=delta0, R=R, W=W)
    assert c.yaw_gravitational_stiffness_nm_per_rad == pytest.approx(k_energy, rel=1e-4)
    crest_only = -W * b * b / (R + r0)  # the cylindrical-wheel term alone is not enough
    assert abs(crest_only / k_energy - 1) > 1e-3


def test_gravitational_factor_switches_the_yaw_term_off():
    assert _contact(factor=0.0).yaw_gravitational_stiffness_nm_per_rad == 0.0
    assert _contact(factor=0.0, R=math.inf).yaw_gravitational_stiffness_nm_per_rad == 0.0


# ---------------------------------------------------------------- closed form with rig terms


def _rig_terms(lam, delta0, r0, R, W, b):
    """lambda_x and k_gpsi written out here from docs/physics.md §3.1 (not from the model)."""
    t = math.tan(delta0)
    lam_x = lam + (r0 / R) * (lam - t * b / (b - t * r0))
    k_gpsi = -W * (b - t * r0) * (b + t * R) / (R + r0)
    return lam_x, k_gpsi


@pytest.mark.parametrize(
    ("ky", "kpsi", "lam", "R"),
    [
        (2e6, 1e6, 0.15, R_DEMO),
        (2e6, 1e6, 0.15, 0.5),
        (2e7, 1e7, 0.40, 1.0),
        (2e5, 3e5, 0.05, R_DEMO),
        (2e6, 1e6, 0.15, 5.0),
    ],
)
def test_single_wheelset_on_rollers_matches_routh_hurwitz(ky, kpsi, lam, R):
    base = load_vehicle(SINGLE)
    d = base.get("primary.semi_lateral_spacing_m")
    v = base.with_overrides(
        {
            "primary.lateral_stiffness_n_per_m": ky / 2.0,
            "primary.longitudinal_stiffness_n_per_m": kpsi / (2.0 * d * d),
            "contact.conicity": lam,
            "contact.roller_radius_m": R,
            "contact.gravitational_stiffness_factor": 1.0,
        }
    )
    W, b, r0 = v.get("contact.axle_load_n"), v.get("wheelset.semi_contact_distance_m"), 0.46
    delta0 = v.get("contact.nominal_contact_angle_rad")
    lam_x, k_gpsi = _rig_terms(lam, delta0, r0, R, W, b)
    expected = routh_hurwitz_single_wheelset(
        v.get("wheelset.mass_kg"),
        v.get("wheelset.yaw_inertia_kgm2"),
        ky + W * lam / b,  # + lateral gravitational stiffness k_gy = W lambda / b
        kpsi + k_gpsi,
        v.get("contact.longitudinal_creep_n"),
        v.get("contact.lateral_creep_n"),
        b,
        r0,
        lam_x,
    )
    res = critical_speeds(build_model(v), v_min=0.5, v_max=2000.0, n_grid=200)
    if math.isinf(expected):
        assert res.overall_mps is None
    else:
        assert res.overall_mps is not None
        assert res.overall_mps == pytest.approx(expected, rel=1e-3)


def test_klingel_wavelength_on_rollers():
    """Free wheelset on rollers: L = 2 pi sqrt(r0 b / lambda_x) (no gravitational terms)."""
    v = load_vehicle(SINGLE).with_overrides(
        {
            "primary.lateral_stiffness_n_per_m": 0.0,
            "primary.longitudinal_stiffness_n_per_m": 0.0,
            "contact.roller_radius_m": R_DEMO,
        }
    )
    from rig_sim.core.stability import modes

    b = v.get("wheelset.semi_contact_distance_m")
    lam_x, _ = _rig_terms(0.15, v.get("contact.nominal_contact_angle_rad"), 0.46, R_DEMO, 0, b)
    L = 2 * math.pi * math.sqrt(0.46 * b / lam_x)
    osc = [m for m in modes(build_model(v), 1.0) if m.oscillatory]
    assert len(osc) == 1
    assert osc[0].frequency_hz == pytest.approx(1.0 / L, rel=0.01)


def test_yaw_term_is_in_the_symmetric_stiffness():
    v = load_vehicle("high_speed_train")
    m = build_model(v)
    K = m.stiffness_matrix(50.0, include_creep=False)
    np.testing.assert_allclose(K, K.T, atol=1e-6 * np.abs(K).max())
    m0 = build_model(v.with_overrides({"contact.gravitational_stiffness_factor": 0.0}))
    dK = K - m0.stiffness_matrix(50.0, include_creep=False)
    ip = m.dof_names.index("wheelset_1.yaw")
    assert dK[ip, ip] == pytest.approx(m.contacts[0].yaw_gravitational_stiffness_nm_per_rad)
