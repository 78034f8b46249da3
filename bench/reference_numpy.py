"""The pre-optimisation pure-numpy implementation, kept as the reference and the baseline.

This is the RK4 control period of ``rig_sim.core.simulator.RigSimulator`` and the large-scale
Bouc-Wen period of ``damper_ctrl.core.mr_damper.MRDamperBank`` exactly as they were before the
compiled kernels (commit 3822029 and earlier): dense BLAS products and numpy ufuncs on
arrays of a few dozen numbers. It runs on the same model matrices as the simulator
(``sim._mats``: dense ``Aa``, ``Wz``, ``Uz``, ``Eq``, ``Bg``), so the only difference to the
compiled path is the implementation. Used by ``test/unit/test_fast_path.py`` (reference
trajectories) and by ``bench/bench_perf.py`` (baseline timings). Not used by the product.
"""

from __future__ import annotations

import math

import numpy as np


class NumpyRK4:
    """Shadow of a RigSimulator (rk4, no excitation or its own) stepped by the old code."""

    def __init__(self, sim) -> None:
        self.sim = sim
        self.mats = sim._mats
        self.N, self.nw, self.n = sim._N, sim._nw, sim._n
        self.xa = np.zeros(self.N + 2 * self.nw)
        self.xa[: self.N] = sim.state_vector
        self.xta = np.zeros_like(self.xa)
        self.K = np.zeros((4, self.N))
        self.g_hold = np.zeros(self.n)
        self.Z = np.zeros(6 * self.nw)
        self.DT_neg = np.ascontiguousarray(-sim._D.T)
        self.nonlinear = sim.nonlinear_contact
        self.distance_m = 0.0

    @property
    def x(self) -> np.ndarray:
        return self.xa[: self.N]

    def _nonlinear_into(self, xa: np.ndarray, zexc: np.ndarray) -> None:
        nw, N = self.nw, self.N
        Z = self.Z
        np.dot(self.mats["Wz"], xa, out=Z)
        Z += zexc
        Zu, Zp, Zm = Z[: 2 * nw], Z[2 * nw : 3 * nw], Z[3 * nw : 4 * nw]
        Zfy, Zmz = Z[4 * nw : 5 * nw], Z[5 * nw :]
        sq = Zu * Zu
        u = np.sqrt(sq[:nw] + sq[nw:])
        uc = np.minimum(u, 3.0)
        um = np.maximum(u, 3.0)
        t = (uc - 9.0) * uc
        t += 27.0 / um
        t -= 9.0
        fa = np.maximum(Zp, 0.0) + np.minimum(Zm, 0.0)
        xa[N : N + nw] = t * Zfy - fa
        xa[N + nw :] = t * Zmz

    def _rhs(self, xa, cst, zexc, out):
        if self.nonlinear:
            self._nonlinear_into(xa, zexc)
        np.dot(self.mats["Aa"], xa, out=out)
        out += cst
        return out

    def step(self, F: np.ndarray, U: np.ndarray | None = None) -> None:
        """One control period; ``U``: excitation at the 2S+1 stage times (None: zero)."""
        mats = self.mats
        np.dot(self.DT_neg, F, out=self.g_hold)
        S, h, bias = mats["substeps"], mats["h"], mats["bias"]
        if U is None:
            c0 = mats["Bg"] @ self.g_hold
            cst = [c0] * (2 * S + 1)
            zx = [bias] * (2 * S + 1)
        else:
            cst = (self.g_hold[None, :] + U @ mats["Eq"].T) @ mats["Bg"].T
            zx = U @ mats["Uz"].T + bias
        K = self.K
        k1, k2, k3, k4 = K
        xa, xta = self.xa, self.xta
        x, xt = xa[: self.N], xta[: self.N]
        hh = 0.5 * h
        wts = mats["rk4_weights"]
        for k in range(S):
            a, mid, e = 2 * k, 2 * k + 1, 2 * k + 2
            self._rhs(xa, cst[a], zx[a], k1)
            np.multiply(k1, hh, out=xt)
            xt += x
            self._rhs(xta, cst[mid], zx[mid], k2)
            np.multiply(k2, hh, out=xt)
            xt += x
            self._rhs(xta, cst[mid], zx[mid], k3)
            np.multiply(k3, h, out=xt)
            xt += x
            self._rhs(xta, cst[e], zx[e], k4)
            x += np.dot(wts, K)
        if not math.isfinite(float(np.dot(x, x))):
            raise FloatingPointError("state became non-finite")


def _poly(coeffs, x):
    acc = 0.0 * x + coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * x + c
    return acc


class NumpyLargeScaleBank:
    """The old numpy MRDamperBank period for the large-scale model (seed 000 Eq. 6.1-6.3)."""

    def __init__(self, params, n_dampers: int, control_period_s: float = 1e-3) -> None:
        self.p = params
        self.c = params.coefficients
        self.m = params.default_substeps
        self.T = control_period_s
        self.h = control_period_s / self.m
        self.frac = np.arange(1, self.m + 1, dtype=float)[:, None] / self.m
        self.z = np.zeros(n_dampers)
        self.x_prev = None
        self.v_prev = np.zeros(n_dampers)
        self.zm = params.z_max

    def _decay(self, w, z, gamma, beta):
        if float(self.c.n) == 2.0:
            wz = w * z
            if gamma == beta:
                return (2.0 * gamma) * np.maximum(wz, 0.0)
            return gamma * np.abs(wz) + beta * wz
        n = self.c.n
        return np.abs(z) ** (n - 1.0) * (gamma * np.abs(w) + beta * w * np.sign(z))

    def step(self, x1, v1, cmd):
        c, h = self.c, self.h
        cmd = np.clip(np.asarray(cmd, float), 0.0, self.p.max_current_a)
        if self.x_prev is None:
            self.x_prev, self.v_prev = x1.copy(), v1.copy()
        v0 = self.v_prev
        xd_all = v0 + self.frac * (v1 - v0)
        hAxd = (h * c.A) * xd_all
        z = self.z
        for k in range(self.m):
            z = (z + hAxd[k]) / (1.0 + h * self._decay(xd_all[k], z, c.gamma, c.beta))
            z = np.clip(z, -self.zm, self.zm)
        self.z = z
        xdd = (v1 - v0) * (1.0 / self.T)
        alpha, a1, a2 = _poly(c.alpha_n, cmd), _poly(c.a1_ns_per_m, cmd), _poly(c.a2_s_per_m, cmd)
        c0 = a1 * np.exp(-((a2 * np.abs(v1)) ** c.p))
        self.x_prev, self.v_prev = x1.copy(), v1.copy()
        return alpha * z + c0 * v1 + c.k0_n_per_m * (x1 - c.x0_m) + c.m0_kg * xdd + c.f0_n
