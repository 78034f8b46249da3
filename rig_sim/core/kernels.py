"""Compiled (numba) kernels of the rig simulator: the one implementation of its step.

:class:`rig_sim.core.simulator.RigSimulator` calls these for every step, sensor reading and
state snapshot, and :mod:`rig_loop.ensemble` calls the very same functions from its
compiled loop, so both paths give bit-identical results.

Why it is fast: the augmented state matrix ``[A | B_g,nl]`` of the vehicle and the
nonlinear kernel rows ``W_z`` are sparse (high-speed train: 146 of 1748 entries, 40 of
1104), so they are stored in compressed-row form (CSR) and every right-hand side costs a
few hundred multiply-adds; a whole control period (RK4, all sub-steps) is one call, so
the per-call overhead of numpy on arrays of a few dozen numbers disappears.

Determinism: no fast-math, sums in a fixed order (row by row, columns ascending), no
threads, so results are bit-identical for identical inputs. Compared with the previous
numpy implementation (BLAS dot products) only the summation order of the matrix-vector
products differs (test/unit/test_fast_path.py bounds the difference).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


def to_csr(matrix: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indptr, indices, values) of a dense matrix, row-major, columns ascending."""
    indptr, indices, values = union_csr([matrix])
    return indptr, indices, np.ascontiguousarray(values[:, 0])


@njit(cache=True, error_model="numpy")
def csr_matvec(ptr, idx, val, x, out):
    """out = M x for M in CSR form."""
    for r in range(ptr.size - 1):
        acc = 0.0
        for j in range(ptr[r], ptr[r + 1]):
            acc += val[j] * x[idx[j]]
        out[r] = acc


@njit(cache=True, error_model="numpy")
def dense_matvec_add(M, x, out, add):
    """out = M x (+ out if add)."""
    for r in range(M.shape[0]):
        acc = 0.0
        for c in range(M.shape[1]):
            acc += M[r, c] * x[c]
        out[r] = out[r] + acc if add else acc


@njit(cache=True, error_model="numpy")
def nonlinear_tail(xa, zexc, z_ptr, z_idx, z_val, nw, N, Z):
    """Nonlinear contact correction g_nl(x) written into the tail of ``xa``.

    Creep saturation (Shen-Hedrick-Elkins) and the flange dead band; see the
    simulator's ``_nonlinear_into`` docstring for the algebra. ``Z`` is scratch (6 nw).
    """
    csr_matvec(z_ptr, z_idx, z_val, xa, Z)
    for i in range(6 * nw):
        Z[i] += zexc[i]
    for i in range(nw):
        ua = Z[i]
        ub = Z[nw + i]
        u = math.sqrt(ua * ua + ub * ub)
        uc = min(u, 3.0)
        um = max(u, 3.0)
        t = (uc - 9.0) * uc
        t += 27.0 / um
        t -= 9.0
        fa = max(Z[2 * nw + i], 0.0) + min(Z[3 * nw + i], 0.0)
        xa[N + i] = t * Z[4 * nw + i] - fa
        xa[N + nw + i] = t * Z[5 * nw + i]


@njit(cache=True, error_model="numpy")
def stage_inputs(g_hold, U, Eq, Uz, bias, Bg, cst, zx):
    """Per stage time j: cst[j] = B_g (g_hold + Eq u_j), zx[j] = Uz u_j + bias."""
    n = g_hold.size
    g = np.empty(n)
    for j in range(U.shape[0]):
        for r in range(n):
            acc = 0.0
            for c in range(U.shape[1]):
                acc += Eq[r, c] * U[j, c]
            g[r] = g_hold[r] + acc
        for r in range(Bg.shape[0]):
            acc = 0.0
            for c in range(n):
                acc += Bg[r, c] * g[c]
            cst[j, r] = acc
        for r in range(Uz.shape[0]):
            acc = 0.0
            for c in range(U.shape[1]):
                acc += Uz[r, c] * U[j, c]
            zx[j, r] = acc + bias[r]


@njit(cache=True, error_model="numpy")
def rhs(xa, cst, zexc, a_ptr, a_idx, a_val, z_ptr, z_idx, z_val, nw, N, nonlinear, Z, out):
    """x' = [A | B_g,nl] [x, g_nl(x)] + cst: the single physics right-hand side."""
    if nonlinear:
        nonlinear_tail(xa, zexc, z_ptr, z_idx, z_val, nw, N, Z)
    csr_matvec(a_ptr, a_idx, a_val, xa, out)
    for i in range(N):
        out[i] += cst[i]


@njit(cache=True, error_model="numpy")
def rk4_period(
    xa, xta, F, DTn, g_hold, U, Eq, Uz, bias, Bg, a_ptr, a_idx, a_val,
    z_ptr, z_idx, z_val, nw, N, S, h, w, nonlinear, work
):  # fmt: skip
    """One control period of classic RK4 with S sub-steps and the damper forces held.

    ``U``: excitation u at the 2S+1 stage times (or one row, used for all, when there
    is no excitation). Writes g_hold = -D^T F. Returns x·x (non-finite = blown up).
    ``work``: scratch of at least (2S+1)(N + 6nw) + 5N + 6nw floats.
    """
    for r in range(g_hold.size):
        acc = 0.0
        for c in range(F.size):
            acc += DTn[r, c] * F[c]
        g_hold[r] = acc
    K = U.shape[0]
    nz = 6 * nw
    cst = work[: K * N].reshape((K, N))
    zx = work[K * N : K * (N + nz)].reshape((K, nz))
    o = K * (N + nz)
    k1 = work[o : o + N]
    k2 = work[o + N : o + 2 * N]
    k3 = work[o + 2 * N : o + 3 * N]
    k4 = work[o + 3 * N : o + 4 * N]
    Z = work[o + 4 * N : o + 4 * N + nz]
    stage_inputs(g_hold, U, Eq, Uz, bias, Bg, cst, zx)
    hh = 0.5 * h
    w0, w1, w2, w3 = w[0], w[1], w[2], w[3]
    for k in range(S):
        a = 2 * k if K > 1 else 0
        m = 2 * k + 1 if K > 1 else 0
        e = 2 * k + 2 if K > 1 else 0
        rhs(xa, cst[a], zx[a], a_ptr, a_idx, a_val, z_ptr, z_idx, z_val, nw, N, nonlinear, Z, k1)
        for i in range(N):
            xta[i] = k1[i] * hh + xa[i]
        rhs(xta, cst[m], zx[m], a_ptr, a_idx, a_val, z_ptr, z_idx, z_val, nw, N, nonlinear, Z, k2)
        for i in range(N):
            xta[i] = k2[i] * hh + xa[i]
        rhs(xta, cst[m], zx[m], a_ptr, a_idx, a_val, z_ptr, z_idx, z_val, nw, N, nonlinear, Z, k3)
        for i in range(N):
            xta[i] = k3[i] * h + xa[i]
        rhs(xta, cst[e], zx[e], a_ptr, a_idx, a_val, z_ptr, z_idx, z_val, nw, N, nonlinear, Z, k4)
        for i in range(N):
            xa[i] += w0 * k1[i] + w1 * k2[i] + w2 * k3[i] + w3 * k4[i]
    ss = 0.0
    for i in range(N):
        ss += xa[i] * xa[i]
    return ss


@njit(cache=True, error_model="numpy")
def sensor_values(
    xa, g_hold, u, Eq, Uz, bias, z_ptr, z_idx, z_val, nw, N, n, nonlinear,
    Sacc, Sg, Dqv, Z, acc, sr
):  # fmt: skip
    """Accelerometers acc = Sacc [x, g_nl] + Sg (g_hold + Eq u); strokes and rates sr."""
    nz = 6 * nw
    zexc = np.empty(nz)
    for r in range(nz):
        s = 0.0
        for c in range(u.size):
            s += Uz[r, c] * u[c]
        zexc[r] = s + bias[r]
    if nonlinear:
        nonlinear_tail(xa, zexc, z_ptr, z_idx, z_val, nw, N, Z)
    g = np.empty(n)
    for r in range(n):
        s = 0.0
        for c in range(u.size):
            s += Eq[r, c] * u[c]
        g[r] = g_hold[r] + s
    for r in range(acc.size):
        s1 = 0.0
        for c in range(Sacc.shape[1]):
            s1 += Sacc[r, c] * xa[c]
        s2 = 0.0
        for c in range(n):
            s2 += Sg[r, c] * g[c]
        acc[r] = s1 + s2
    for r in range(sr.size):
        s = 0.0
        for c in range(2 * n):
            s += Dqv[r, c] * xa[c]
        sr[r] = s


@njit(cache=True, error_model="numpy")
def contact_force(x, u, Wr, Ur, nl_y, kgy, W, nw, out):
    """Total lateral wheel-roller force per wheelset (state snapshot): linear creep row
    Fy_lin + nonlinear correction - gravitational stiffness·y_rel - W·cross-level."""
    for i in range(nw):
        rel = 0.0
        fy = 0.0
        r_rel, r_fy = 2 * nw + i, 3 * nw + i
        for c in range(x.size):
            rel += Wr[r_rel, c] * x[c]
            fy += Wr[r_fy, c] * x[c]
        rel_u = 0.0
        fy_u = 0.0
        for c in range(u.size):
            rel_u += Ur[r_rel, c] * u[c]
            fy_u += Ur[r_fy, c] * u[c]
        out[i] = (fy + fy_u) + nl_y[i] - kgy[i] * (rel + rel_u) - W[i] * u[2 * nw + i]


def warm_up() -> None:
    """Compile (or load from the on-disk cache) the simulator kernels with the argument
    types the simulator uses. Runs once, when this module is imported: in a ROS node that
    is before ``rclpy.init``, so neither a lock-step exchange nor a SIGINT during node
    construction ever meets the JIT."""
    N, nw, n, S = 4, 1, 2, 1
    i64 = np.zeros(N + 1, dtype=np.int64)
    ix = np.zeros(0, dtype=np.int64)
    v0 = np.zeros(0)
    xa, xta = np.zeros(N + 2 * nw), np.zeros(N + 2 * nw)
    z6 = np.zeros(6 * nw)
    zp = np.zeros(6 * nw + 1, dtype=np.int64)
    g = np.zeros(n)
    U = np.zeros((1, 3 * nw))
    Eq, Uz, Bg = np.zeros((n, 3 * nw)), np.zeros((6 * nw, 3 * nw)), np.zeros((N, n))
    work = np.zeros((2 * S + 1) * (N + 6 * nw) + 5 * N + 6 * nw)
    w = np.zeros(4)
    DTn, F = np.zeros((n, 0)), np.zeros(0)
    rk4_period(
        xa, xta, F, DTn, g, U, Eq, Uz, z6, Bg, i64, ix, v0, zp, ix, v0, nw, N, S, 1e-3, w,
        True, work,
    )  # fmt: skip
    sensor_values(
        xa, g, U[0], Eq, Uz, z6, zp, ix, v0, nw, N, n, True, np.zeros((0, N + 2 * nw)),
        np.zeros((0, n)), np.zeros((0, 2 * n)), np.zeros(6 * nw), np.zeros(0), np.zeros(0),
    )  # fmt: skip
    rhs(xa, np.zeros(N), z6, i64, ix, v0, zp, ix, v0, nw, N, True, np.zeros(6 * nw), np.zeros(N))
    contact_force(xa[:N], U[0], np.zeros((5 * nw, N)), np.zeros((5 * nw, 3 * nw)), xa[N:],
                  np.zeros(nw), np.zeros(nw), nw, np.zeros(nw))  # fmt: skip
    dense_matvec_add(Uz, U[0], np.zeros(6 * nw), False)


warm_up()


# Batches of runs (ensembles): the same period for R runs at once is in C
# (batch_kernels.c, loaded by rig_sim.core.native), on CSR operators of the union pattern of
# the runs. Per run it does these kernels' floating-point operations in their order, so a
# run of a batch is bit-identical to the same run alone (test/unit/test_fast_path.py).


def union_csr(matrices: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """CSR of same-shape matrices on the union of their patterns: (indptr, indices,
    values (nnz, n_matrices)), rows in order, columns ascending (as :func:`to_csr`)."""
    stack = np.stack([np.asarray(a, dtype=float) for a in matrices])
    rows, cols = np.nonzero(np.any(stack != 0.0, axis=0))
    indptr = np.zeros(stack.shape[1] + 1, dtype=np.int64)
    np.add.at(indptr, rows + 1, 1)
    np.cumsum(indptr, out=indptr)
    return indptr, cols.astype(np.int64), np.ascontiguousarray(stack[:, rows, cols].T)
