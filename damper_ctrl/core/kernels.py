"""Compiled (numba) kernels of the damper side: MR damper bank, current driver, velocity
estimator and the semi-active law with its force-to-current inverse.

The public classes (:class:`~damper_ctrl.core.mr_damper.MRDamperBank`,
:class:`~damper_ctrl.core.driver.CurrentDriver`,
:class:`~damper_ctrl.core.velocity_estimator.VelocityEstimator`,
:class:`~damper_ctrl.core.control_laws.SemiActiveController`) keep their validation and
book-keeping in Python and call these for the arithmetic, one call per control period;
:mod:`rig_loop.ensemble` calls the same functions from its compiled loop, so the two
paths are bit-identical. Scalar loops over dampers, fixed operation order, no fast-math.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# layout of the large-scale coefficient vector (see MRDamperBank._pack)
LS_H, LS_A, LS_GAMMA, LS_BETA, LS_N, LS_ZMAX, LS_P, LS_K0, LS_X0, LS_M0, LS_F0, LS_INV_T = range(12)
# Spencer coefficient vector
(
    SP_H, SP_A, SP_GAMMA, SP_BETA, SP_N, SP_ZMAX, SP_AA, SP_AB, SP_C0A, SP_C0B, SP_C1A, SP_C1B,
    SP_K0, SP_K1, SP_X0,
) = range(15)  # fmt: skip


@njit(cache=True, error_model="numpy")
def poly(coeffs, x):
    """Horner evaluation of an ascending-power polynomial at a scalar."""
    acc = 0.0 * x + coeffs[coeffs.size - 1]
    for j in range(coeffs.size - 2, -1, -1):
        acc = acc * x + coeffs[j]
    return acc


@njit(cache=True, error_model="numpy")
def decay(w, z, gamma, beta, n, n2):
    """Bouc-Wen rate D >= 0 with dz/dt = A w - D z (Wen 1976)."""
    if n2:
        wz = w * z
        if gamma == beta:
            return (2.0 * gamma) * max(wz, 0.0)
        return gamma * abs(wz) + beta * wz
    sz = 0.0 if z == 0.0 else (1.0 if z > 0.0 else -1.0)
    return abs(z) ** (n - 1.0) * (gamma * abs(w) + beta * w * sz)


@njit(cache=True, error_model="numpy")
def all_finite3(a, b, c):
    s = 0.0
    for i in range(a.size):
        s += a[i] + b[i] + c[i]
    return math.isfinite(s)


@njit(cache=True, error_model="numpy")
def large_scale_period(z, x_prev, v_prev, x1, v1, cmd_in, imax, m, cp, alpha_c, a1_c, a2_c, force):
    """One control period of the large-scale model (seed 000 Eq. 6.1-6.3) for all dampers.

    Updates z, x_prev, v_prev in place, writes force; the command is clipped to [0, imax].
    Linearly implicit sub-steps in z (see MRDamperBank), velocity interpolated linearly.
    The sub-step loop is outside the damper loop, so the dampers' divisions run side by
    side in SIMD lanes (an ensemble passes all its runs' dampers at once). The shear
    exponent p = 0.5 takes sqrt, the correctly rounded x^0.5, at a fraction of pow's cost.
    """
    h = cp[LS_H]
    hA = h * cp[LS_A]
    gamma, beta, n = cp[LS_GAMMA], cp[LS_BETA], cp[LS_N]
    n2 = n == 2.0
    zm = cp[LS_ZMAX]
    p = cp[LS_P]
    for k in range(1, m + 1):
        fr = k / m
        for d in range(z.size):
            xd = v_prev[d] + fr * (v1[d] - v_prev[d])
            zd = (z[d] + hA * xd) / (1.0 + h * decay(xd, z[d], gamma, beta, n, n2))
            z[d] = min(max(zd, -zm), zm)
    for d in range(z.size):
        c = min(max(cmd_in[d], 0.0), imax)
        xdd = (v1[d] - v_prev[d]) * cp[LS_INV_T]
        alpha = poly(alpha_c, c)
        a1 = poly(a1_c, c)
        a2 = poly(a2_c, c)
        q = a2 * abs(v1[d])
        c0 = a1 * math.exp(-(math.sqrt(q) if p == 0.5 else q**p))
        zd = z[d]
        force[d] = (
            alpha * zd + c0 * v1[d] + cp[LS_K0] * (x1[d] - cp[LS_X0]) + cp[LS_M0] * xdd + cp[LS_F0]
        )
        x_prev[d] = x1[d]
        v_prev[d] = v1[d]


@njit(cache=True, error_model="numpy")
def spencer_period(z, y, u, x_prev, v_prev, x1, v1, cmd_in, imax, m, cp, eh_pow, force):
    """One control period of the modified Bouc-Wen model (Spencer et al. 1997)."""
    h = cp[SP_H]
    hA = h * cp[SP_A]
    gamma, beta, n = cp[SP_GAMMA], cp[SP_BETA], cp[SP_N]
    n2 = n == 2.0
    zm = cp[SP_ZMAX]
    k0 = cp[SP_K0]
    c1h = cp[SP_C1A] + k0 * h
    for d in range(z.size):
        c = min(max(cmd_in[d], 0.0), imax)
        x0, v0 = x_prev[d], v_prev[d]
        dx, dv = x1[d] - x0, v1[d] - v0
        zd, yd, ud = z[d], y[d], u[d]
        q = zd
        uk = ud
        for k in range(1, m + 1):
            fr = k / m
            xd = v0 + fr * dv
            xk = x0 + fr * dx
            uk = c + (ud - c) * eh_pow[k - 1]
            alpha = cp[SP_AA] + cp[SP_AB] * uk
            c0 = cp[SP_C0A] + cp[SP_C0B] * uk
            inv_den = 1.0 / (c0 + c1h + cp[SP_C1B] * uk)
            a_den = alpha * inv_den
            Pd = (c0 * xd + k0 * (xk - yd)) * inv_den
            w_old = xd - a_den * zd - Pd
            D = decay(w_old, zd, gamma, beta, n, n2)
            zd = (zd + hA * xd - hA * Pd) / ((1.0 + hA * a_den) + h * D)
            zd = min(max(zd, -zm), zm)
            q = a_den * zd + Pd
            yd = yd + h * q
        z[d], y[d], u[d] = zd, yd, uk
        c1 = cp[SP_C1A] + cp[SP_C1B] * uk
        force[d] = c1 * q + cp[SP_K1] * (x1[d] - cp[SP_X0])
        x_prev[d] = x1[d]
        v_prev[d] = v1[d]


@njit(cache=True, error_model="numpy")
def start_interpolation(first, x_prev, v_prev, x1, v1):
    """A bank's first period interpolates from the present kinematics (no earlier call):
    x_prev, v_prev = x1, v1 once, while ``first[0]``. The station (MRDamperBank.step)
    and the fused ensemble loop both call it."""
    if first[0]:
        x_prev[:] = x1
        v_prev[:] = v1
        first[0] = False


@njit(cache=True, error_model="numpy")
def fixed_current_rows(fixed, fixed_current_a, out):
    """out[r, :] = fixed_current_a[r] for the rows r whose law is a fixed current
    (passive_off, passive_on, constant): SemiActiveController.update and the fused
    ensemble loop both call it."""
    for r in range(out.shape[0]):
        if fixed[r]:
            for i in range(out.shape[1]):
                out[r, i] = fixed_current_a[r]


@njit(cache=True, error_model="numpy")
def driver_period(current, target, gain, max_step, imax):
    """Coil currents one period on: exact first-order lag, slew limit, saturation."""
    limited = max_step != math.inf
    for i in range(current.size):
        delta = (target[i] - current[i]) * gain
        if limited:
            delta = min(max(delta, -max_step), max_step)
        current[i] = min(max(current[i] + delta, 0.0), imax)


@njit(cache=True, error_model="numpy")
def biquad(x, s1, s2, b0, b1, b2, a1, a2, y):
    """Transposed direct form II biquad per channel (velocity estimator)."""
    for i in range(x.size):
        yi = b0 * x[i] + s1[i]
        s1[i] = b1 * x[i] - a1 * yi + s2[i]
        s2[i] = b2 * x[i] - a2 * yi
        y[i] = yi


@njit(cache=True, error_model="numpy")
def current_for_one(force, rate, inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj):
    """Bilinear inverse of the quasi-static force map (ForceCurrentMap.current_for_force)
    for one damper: the current (A) that gives ``force`` (N) at stroke rate ``rate``."""
    nf1 = nf - 1
    fv = min(abs(rate) * inv_dv, nv - 1 - 1e-9)
    iv = int(fv)
    t = fv - iv
    lo = f_lo[iv] + t * d_lo[iv]
    sp = span[iv] + t * d_span[iv]
    s = min(max((abs(force) - lo) / sp, 0.0), 1.0) * nf1
    js = min(int(s), nf1 - 1)
    uu = s - js
    base = iv * nf + js
    i0 = inv[base] + uu * dj[base]
    base = base + nf
    i1 = inv[base] + uu * dj[base]
    return i0 + t * (i1 - i0)


@njit(cache=True, error_model="numpy")
def current_for_force(force, rate, inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj, out):
    """:func:`current_for_one` for every damper."""
    for i in range(force.size):
        out[i] = current_for_one(force[i], rate[i], inv_dv, nv, f_lo, d_lo, span, d_span, nf,
                                 inv, dj)  # fmt: skip


@njit(cache=True, error_model="numpy")
def hybrid_demand(vc, vb, rate, alpha, c_sky, c_ground):
    """Hybrid skyhook-groundhook force demand (N) of one damper (seed 000 Eq. 6.6), clipped
    to zero where the damper cannot produce it (demand and stroke rate of opposite sign)."""
    f = alpha * c_sky * vc - (1.0 - alpha) * c_ground * vb
    return f if f * rate > 0.0 else 0.0


@njit(cache=True, error_model="numpy")
def demand_current(demand, rate, on_off, imax, cap, cap_current, inv_dv, nv, f_lo, d_lo, span,
                   d_span, nf, inv, dj):  # fmt: skip
    """The current (A) for one damper's clipped demand: on-off (imax for any demand) or the
    continuous inverse, capped at cap_current if ``cap``."""
    if on_off:
        return imax if demand != 0.0 else 0.0
    c = current_for_one(demand, rate, inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj)
    return min(c, cap_current) if cap else c


@njit(cache=True, error_model="numpy")
def hybrid_current(
    vc, vb, rate, alpha, c_sky, c_ground, on_off, imax, cap, cap_current,
    inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj, demand, out
):  # fmt: skip
    """Clipped hybrid demand (seed 000 Eq. 6.6) and its current (on-off or continuous)."""
    for i in range(vc.size):
        demand[i] = hybrid_demand(vc[i], vb[i], rate[i], alpha, c_sky, c_ground)
        out[i] = demand_current(demand[i], rate[i], on_off, imax, cap, cap_current, inv_dv, nv,
                                f_lo, d_lo, span, d_span, nf, inv, dj)  # fmt: skip


@njit(cache=True, error_model="numpy")
def hybrid_current_rows(
    vel, rate, active, gains, on_off, cap, inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj,
    demand, out
):  # fmt: skip
    """:func:`hybrid_current` for the rows r with ``active[r]`` of a batch of controllers
    (ensembles): vel (R, 2 nd) = [carbody, bogie velocities], rate/demand/out (R, nd),
    gains[r] = (alpha, skyhook, groundhook damping, max current, -); the law's current cap
    is its max current. Same operations per damper as :func:`hybrid_current`."""
    R, nd = rate.shape
    for r in range(R):
        if not active[r]:
            continue
        alpha, c_sky, c_ground, imax = gains[r, 0], gains[r, 1], gains[r, 2], gains[r, 3]
        for i in range(nd):
            d = hybrid_demand(vel[r, i], vel[r, nd + i], rate[r, i], alpha, c_sky, c_ground)
            demand[r, i] = d
            out[r, i] = demand_current(d, rate[r, i], on_off[r], imax, cap[r], imax, inv_dv, nv,
                                       f_lo, d_lo, span, d_span, nf, inv, dj)  # fmt: skip


@njit(cache=True, error_model="numpy")
def sensor_map_rows(bogie, carbody, Mb, Mc, accel):
    """accel[r] = [Mc carbody[r], Mb bogie[r]] (per-damper carbody and bogie accelerations)
    for each row r: one row per controller (a controller alone passes one, an ensemble its
    batch). Returns False if any value is non-finite (the sample is then rejected)."""
    nd = Mb.shape[0]
    s = 0.0
    for row in range(bogie.shape[0]):
        for r in range(nd):
            acc = 0.0
            for c in range(carbody.shape[1]):
                acc += Mc[r, c] * carbody[row, c]
            accel[row, r] = acc
            s += acc
        for r in range(nd):
            acc = 0.0
            for c in range(bogie.shape[1]):
                acc += Mb[r, c] * bogie[row, c]
            accel[row, nd + r] = acc
            s += acc
    return math.isfinite(s)


@njit(cache=True, error_model="numpy")
def clip_count(values, lo, hi, out):
    """out = clip(values, lo, hi); the number of values clipped, or -1 if any is not finite."""
    for i in range(values.size):
        if not math.isfinite(values[i]):
            return -1
    n = 0
    for i in range(values.size):
        v = min(max(values[i], lo), hi)
        if v != values[i]:
            n += 1
        out[i] = v
    return n


_WARM = [False]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) every kernel of this module once per process,
    with the argument types the classes use. Called when the classes are constructed, so a
    node's first control period does not wait for the JIT."""
    if _WARM[0]:
        return
    a, b, c, d, e, f = (np.zeros(2) for _ in range(6))
    one = np.ones(1)
    cp = np.ones(15)
    all_finite3(a, b, c)
    large_scale_period(a, b, c, d, e, f, 1.0, 2, cp, one, one, one, np.zeros(2))
    spencer_period(a, b, c, d, e, f, a.copy(), b.copy(), 1.0, 2, cp, np.ones(2), np.zeros(2))
    driver_period(a, b, 0.5, 1.0, 1.0)
    clip_count(a, 0.0, 1.0, b)
    start_interpolation(np.ones(1, dtype=np.bool_), a.copy(), b.copy(), c, d)
    fixed_current_rows(np.ones(1, dtype=np.bool_), np.ones(1), np.zeros((1, 2)))
    biquad(a, b, c, 1.0, 0.0, -1.0, 0.1, 0.1, d)
    tab = (1.0, 2, np.ones(3), np.zeros(3), np.ones(3), np.zeros(3), 2, np.ones(6), np.zeros(6))
    current_for_force(a, b, *tab, c)
    hybrid_current(a, b, c, 0.2, 1.0, 1.0, False, 1.0, True, 1.0, *tab, d, e)
    two = np.zeros((1, 2))
    hybrid_current_rows(np.zeros((1, 4)), two, np.ones(1, dtype=np.bool_), np.zeros((1, 5)),
                        np.zeros(1, dtype=np.bool_), np.ones(1, dtype=np.bool_), *tab,
                        two.copy(), two.copy())  # fmt: skip
    sensor_map_rows(np.zeros((1, 4)), np.zeros((1, 3)), np.zeros((2, 4)), np.zeros((2, 3)),
                    np.zeros((1, 4)))  # fmt: skip
    _WARM[0] = True


warm_up()  # at import: in a ROS node, before rclpy.init (see rig_sim.core.kernels.warm_up)
