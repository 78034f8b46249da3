"""Ensembles of independent direct-mode runs (Monte Carlo, sweeps), in one process or on all
cores.

Each run is built exactly as :class:`rig_loop.direct.DirectLoop` builds it (the same
builders, the same parameter files and overrides), then advanced by :func:`fused_run`: the
hardware loop of direct mode (sensors -> controller -> driver -> dampers -> rig) as one
compiled loop over the steps, calling the very same compiled kernels the station objects
call (:mod:`rig_sim.core.kernels`, :mod:`damper_ctrl.core.kernels`) in the same order. So a fused
run reproduces ``DirectLoop.run`` to the last bit (test/unit/test_ensemble.py checks it) while
skipping the per-step Python of the stations (input checks, answer objects, recording
lists), which is what limits a single direct run.

Scope of the fused loop: lock-step direct mode at constant speed, any strategy/variant,
both MR damper models, with or without excitation (evaluated for the whole run up front).
Station book-keeping (counters, last answers) is not updated: the loop objects of an
ensemble run are throw-away.
"""

from __future__ import annotations

import contextlib
import copy
import math
import os
import time
from collections.abc import Iterator, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import yaml
from numba import njit

from damper_ctrl.core import kernels as dk
from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop, Recording
from rig_sim.core import kernels as rk
from rig_sim.core import native
from rig_sim.core.native import rk4_period_runs, sensor_values_runs

BATCH_RUNS = 16  # runs per batch: enough SIMD lanes to amortise the loops, all in cache

SIGNALS = (
    "positions",
    "velocities",
    "bogie_frame_lateral_accel",
    "carbody_lateral_accel",
    "damper_force",
    "coil_current",
    "lateral_contact_force",
)


@njit(cache=True, error_model="numpy")
def _damper_side(dmp, law, acc, stroke, rate, force, accel, vel, demand):
    """Controller -> driver -> dampers of every run of a batch for one period, in the
    stations' order: sensor map, velocity estimator, law (ControllerStation ->
    SemiActiveController), the driver's accept (clip to [0, I_max]) and coil period, then
    the MR dampers' period.

    Run r owns rows r of the (R, ·) arrays. The runs of a batch share the estimator,
    driver and damper parameters (:func:`_batch_key`), so those kernels run once over all
    runs' dampers: element by element, what they compute for each damper alone. The law
    has per-run gains and runs per run.
    """
    Mb, Mc, s1, s2, coil, cmd, z, y, u, x_prev, v_prev, first = dmp[0]
    b0, b1, b2, a1, a2, gain, max_step, imax_drv, imax_dmp = dmp[1]
    (inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj) = dmp[2]
    cp, alpha_c, a1_c, a2_c, eh = dmp[3]
    m, model = dmp[4]
    hybrid, on_off, cap, gains = law
    R, nd = force.shape
    nb = Mb.shape[1]
    dk.sensor_map_rows(acc[:, :nb], acc[:, nb:], Mb, Mc, accel)
    dk.biquad(accel.ravel(), s1.ravel(), s2.ravel(), b0, b1, b2, a1, a2, vel.ravel())
    for r in range(R):
        if not hybrid[r]:
            for i in range(nd):
                cmd[r, i] = gains[r, 4]  # a fixed-current strategy
    dk.hybrid_current_rows(vel, rate, hybrid, gains, on_off, cap, inv_dv, nv, f_lo, d_lo, span,
                           d_span, nf, inv, dj, demand, cmd)  # fmt: skip
    flat_cmd = cmd.ravel()
    for i in range(flat_cmd.size):
        flat_cmd[i] = min(max(flat_cmd[i], 0.0), imax_drv)
    dk.driver_period(coil.ravel(), flat_cmd, gain, max_step, imax_drv)
    if first[0]:  # the first call starts the interpolation at the present kinematics
        x_prev[:] = stroke
        v_prev[:] = rate
        first[0] = False
    if model == 0:
        dk.large_scale_period(z.ravel(), x_prev.ravel(), v_prev.ravel(), stroke.ravel(),
                              rate.ravel(), coil.ravel(), imax_dmp, m, cp, alpha_c, a1_c, a2_c,
                              force.ravel())  # fmt: skip
    else:
        dk.spencer_period(z.ravel(), y.ravel(), u.ravel(), x_prev.ravel(), v_prev.ravel(),
                          stroke.ravel(), rate.ravel(), coil.ravel(), imax_dmp, m, cp, eh,
                          force.ravel())  # fmt: skip


@njit(cache=True, error_model="numpy")
def _record(rec, row, r, xa, n, acc, force, coil, contact, u):
    """Row ``row`` of run r's recording: the state, sensors, held force, coil currents and
    lateral contact forces at the start of the step (as :class:`rig_loop.direct.Recording`
    and ``RigSimulator.state``). ``xa`` holds [x, g_nl(x)] as the sensors left it."""
    rec_pos, rec_vel, rec_acc, rec_force, rec_cur, rec_lat = rec
    Wr, Ur, kgy, W, nw, N = contact
    rk.contact_force(xa[:N], u, Wr, Ur, xa[N : N + nw], kgy, W, nw, rec_lat[r, row])
    for i in range(n):
        rec_pos[r, row, i] = xa[i]
        rec_vel[r, row, i] = xa[n + i]
    for i in range(acc.size):
        rec_acc[r, row, i] = acc[i]
    for i in range(force.size):
        rec_force[r, row, i] = force[i]
        rec_cur[r, row, i] = coil[i]


@njit(cache=True, error_model="numpy", nogil=True)
def _loop(k0, n_steps, every, rig, dmp, law, contact, U_chunk, rec, status):
    """Steps k0 .. k0 + n_steps - 1 of a batch of R >= 1 runs: the damper side of all runs,
    one batched RK4 period and the sensors of all runs (see module docstring).

    ``rig`` = (xa, force, g_hold, u_now, acc, sr, ops, bias, rk_scratch, sens_scratch, ss,
    (nw, N, n, S), h, w, nonlinear), run axis last, ops packed for the C kernels
    (:func:`rig_sim.core.native.pack_operators`); ``U_chunk`` (n_steps or 1, K, 3nw, R).
    ``status`` = [steps done, run that became non-finite or -1].
    """
    (xa, force, g_hold, u_now, acc, sr, ops, bias, rk_scratch, sens_scratch, ss) = rig[:11]
    nw, N, n, S = rig[11]
    h, w, nonlinear = rig[12], rig[13], rig[14]
    R = xa.shape[1]
    nd = force.shape[0]
    n_acc = acc.shape[0]
    coil = dmp[0][4]
    acc_r = np.empty((R, n_acc))
    stroke, rate, force_r = np.empty((R, nd)), np.empty((R, nd)), np.empty((R, nd))
    accel, vel, demand = np.empty((R, 2 * nd)), np.empty((R, 2 * nd)), np.empty((R, nd))
    xa_r = np.empty(xa.shape[0])
    u_r = np.empty(u_now.shape[0])
    exc = U_chunk.shape[0] > 1
    sensor_values_runs(xa, g_hold, u_now, ops, bias, nw, N, nonlinear, sens_scratch, acc, sr)
    for k in range(n_steps):
        kk = k0 + k
        for r in range(R):
            for i in range(nd):
                stroke[r, i] = sr[i, r]
                rate[r, i] = sr[nd + i, r]
                force_r[r, i] = force[i, r]
            for i in range(n_acc):
                acc_r[r, i] = acc[i, r]
        if kk % every == 0:
            Wr, Ur, kgy, W = contact
            for r in range(R):
                for i in range(xa_r.size):
                    xa_r[i] = xa[i, r]
                for i in range(u_r.size):
                    u_r[i] = u_now[i, r]
                _record(rec, kk // every, r, xa_r, n, acc_r[r], force_r[r], coil[r],
                        (Wr[r], Ur[r], kgy[r], W[r], nw, N), u_r)  # fmt: skip
        _damper_side(dmp, law, acc_r, stroke, rate, force_r, accel, vel, demand)
        for r in range(R):
            for i in range(nd):
                force[i, r] = force_r[r, i]
        U = U_chunk[k] if exc else U_chunk[0]
        rk4_period_runs(xa, force, U, ops, bias, g_hold, rk_scratch, nw, N, S, h, w, nonlinear, ss)
        for r in range(R):
            if not math.isfinite(ss[r]):
                status[0] = kk
                status[1] = r
                return
        last = U[U.shape[0] - 1]
        for i in range(u_now.shape[0]):
            for r in range(R):
                u_now[i, r] = last[i, r]
        sensor_values_runs(xa, g_hold, u_now, ops, bias, nw, N, nonlinear, sens_scratch, acc, sr)
    status[0] = k0 + n_steps


@njit(cache=True, error_model="numpy", nogil=True)
def _loop_one(k0, n_steps, every, rig, dmp, law, contact, U_chunk, rec, status):
    """:func:`_loop` for a single run with the simulator's own numba kernels, for when the
    C kernels are not available (with them, a run alone is a batch of one: the C RK4
    period is faster than the numba one even at one lane, docs/performance.md)."""
    (xa, xta, force, DTn, g_hold, Eq, Uz, bias, Bg, Sacc, Sg, Dqv, Z, work, w, u_now) = rig[0]
    (ap, ai, av, zp, zi, zv) = rig[1]
    nw, N, n, S = rig[2]
    h, nonlinear = rig[3], rig[4]
    nd = force.size
    coil = dmp[0][4]
    acc = np.empty((1, Sacc.shape[0]))
    sr = np.empty(2 * nd)
    stroke, rate = np.empty((1, nd)), np.empty((1, nd))
    accel, vel, demand = np.empty((1, 2 * nd)), np.empty((1, 2 * nd)), np.empty((1, nd))
    force2 = force.reshape((1, nd))
    exc = U_chunk.shape[0] > 1
    # the sensors of the step about to be taken (the state between calls is in the arrays)
    rk.sensor_values(xa, g_hold, u_now, Eq, Uz, bias, zp, zi, zv, nw, N, n, nonlinear, Sacc,
                     Sg, Dqv, Z, acc[0], sr)  # fmt: skip
    for k in range(n_steps):
        kk = k0 + k
        for i in range(nd):
            stroke[0, i] = sr[i]
            rate[0, i] = sr[nd + i]
        if kk % every == 0:
            Wr, Ur, kgy, W = contact
            _record(rec, kk // every, 0, xa, n, acc[0], force, coil[0],
                    (Wr[0], Ur[0], kgy[0], W[0], nw, N), u_now)  # fmt: skip
        _damper_side(dmp, law, acc, stroke, rate, force2, accel, vel, demand)
        U = U_chunk[k, :, :, 0] if exc else U_chunk[0, :, :, 0]
        ss = rk.rk4_period(xa, xta, force, DTn, g_hold, U, Eq, Uz, bias, Bg, ap, ai, av, zp,
                           zi, zv, nw, N, S, h, w, nonlinear, work)  # fmt: skip
        if not math.isfinite(ss):
            status[0] = kk
            status[1] = 0
            return
        for i in range(u_now.size):
            u_now[i] = U[U.shape[0] - 1, i]
        rk.sensor_values(xa, g_hold, u_now, Eq, Uz, bias, zp, zi, zv, nw, N, n, nonlinear,
                         Sacc, Sg, Dqv, Z, acc[0], sr)  # fmt: skip
    status[0] = k0 + n_steps


@dataclass
class RunResult:
    """One run of an ensemble: its parameters, recorded signals (row j = step j·every,
    taken before that step, as :class:`rig_loop.direct.Recording`), final state."""

    parameters: dict[str, dict[str, Any]]
    n_steps: int
    period_s: float
    record_every: int
    dof_names: tuple[str, ...]
    signals: dict[str, np.ndarray]
    final_state: np.ndarray
    damper_names: tuple[str, ...] = ()
    speed_mps: float = 0.0
    wall_s: float = 0.0
    summary: dict[str, float] = field(default_factory=dict)

    def recording(self) -> Recording:
        """The run as the :class:`rig_loop.direct.Recording` that ``DirectLoop.run``
        returns (with ``record_every`` > 1: every ``record_every``-th step)."""
        rec = Recording(self.period_s * self.record_every, self.dof_names, self.damper_names)
        for key in SIGNALS:
            setattr(rec, key, list(self.signals[key]))
        rec.speed_mps = [self.speed_mps] * len(rec.positions)
        return rec


def run_direct(loop: DirectLoop, n_steps: int) -> Recording:
    """``loop.run(n_steps)`` of a freshly built loop, with the same Recording (bit for bit),
    through the fused compiled loop when it covers the run (lock-step, RK4), which is
    several times faster; else through ``DirectLoop.run`` itself."""
    return run_direct_many([loop], [n_steps])[0][0]


def _check_fresh(loop: DirectLoop) -> None:
    sim = loop.rig.simulator
    if sim.integrator != "rk4":
        raise ValueError("fused_run supports the rk4 integrator (the default) only")
    if not loop.rig.lockstep or not loop.driver.lockstep:
        raise ValueError("fused_run runs lock-step direct mode only")
    if sim.step_index != 0 or loop.driver.driver._last_command_time is not None:
        raise ValueError("fused_run needs a freshly built DirectLoop")


def _shared_damper_side(loop: DirectLoop) -> tuple:
    """The damper-side parameters a batch shares: sensor map, estimator filter, driver,
    force-to-current tables and MR damper model (see :func:`_damper_side`)."""
    ctrl, drv, bank = loop.controller.controller, loop.driver.driver, loop.driver.dampers
    est = ctrl.estimator
    inv_dv, nv, f_lo, d_lo, span, d_span, nf, inv, dj = ctrl._tables
    if bank._spencer:
        dmp_f = (bank._cp, np.zeros(1), np.zeros(1), np.zeros(1), bank._eh_flat)
    else:
        dmp_f = (bank._cp, bank._alpha_c, bank._a1_c, bank._a2_c, np.zeros(1))
    return (
        (ctrl.layout.bogie_matrix, ctrl.layout.carbody_matrix),
        tuple(float(v) for v in (est._b0, est._b1, est._b2, est._a1, est._a2, drv._gain,
                                 drv._max_step, drv.max_current_a, bank._imax)),
        (float(inv_dv), int(nv), f_lo, d_lo, span, d_span, int(nf), inv, dj),
        dmp_f,
        (int(bank.substeps), int(bank._spencer)),
    )  # fmt: skip


def _fingerprint(value, seen: dict[int, tuple]) -> tuple | float | int:
    """A hashable, content-equal key of nested tuples of arrays and numbers. ``seen`` keeps
    each array's key, with the array so that its id is not reused (the runs share their
    force-current tables, ~1 MB: their bytes are copied once)."""
    if isinstance(value, np.ndarray):
        if id(value) not in seen:
            seen[id(value)] = (value, (value.shape, value.dtype.str, value.tobytes()))
        return seen[id(value)][1]
    if isinstance(value, tuple):
        return tuple(_fingerprint(v, seen) for v in value)
    return value


def _batch_key(loop: DirectLoop, seen: dict[int, tuple]) -> tuple:
    """Runs with equal keys share one batch: same state layout, sub-steps, excitation on or
    off, and the same damper-side parameters (the laws' gains may differ)."""
    sim = loop.rig.simulator
    m = sim._mats
    layout = (sim._N, sim._nw, sim._n, int(m["substeps"]), float(m["h"]), m["Sacc"].shape)
    return (*layout, sim.nonlinear_contact, bool(sim._exc_active),
            _fingerprint(_shared_damper_side(loop), seen))  # fmt: skip


def _law(loops: Sequence[DirectLoop]) -> tuple:
    """Per-run law: hybrid (else a fixed current), on-off variant, current cap, (alpha,
    skyhook and groundhook gains, law's max current, fixed current)."""
    hybrid, on_off, cap, gains = [], [], [], []
    for loop in loops:
        ctrl = loop.controller.controller
        fixed = {"passive_off": 0.0, "passive_on": ctrl.passive_on_current_a,
                 "constant": ctrl.constant_current_a}  # fmt: skip
        hybrid.append(ctrl.strategy not in fixed)  # skyhook, groundhook: hybrid at alpha 1, 0
        on_off.append(ctrl.variant == "on_off")
        cap.append(bool(ctrl._cap_current))
        gains.append((ctrl.effective_alpha(), ctrl.skyhook_damping_ns_per_m,
                      ctrl.groundhook_damping_ns_per_m, ctrl.max_current_a,
                      fixed.get(ctrl.strategy, 0.0)))  # fmt: skip
    return (np.array(hybrid, dtype=np.bool_), np.array(on_off, dtype=np.bool_),
            np.array(cap, dtype=np.bool_), np.array(gains, dtype=float))  # fmt: skip


def _damper_state(loops: Sequence[DirectLoop]) -> tuple:
    """The damper side's state, one row per run: estimator, coil currents, command buffer,
    damper internal states and last kinematics (copies, written back afterwards)."""
    ests = [loop.controller.controller.estimator for loop in loops]
    banks = [loop.driver.dampers for loop in loops]
    nd = len(banks[0].z)

    def rows(values) -> np.ndarray:
        return np.ascontiguousarray(np.stack([np.asarray(v, dtype=float) for v in values]))

    x_prev = rows([np.zeros(nd) if b._x_prev is None else b._x_prev for b in banks])
    return (
        rows([e._s1 for e in ests]), rows([e._s2 for e in ests]),
        rows([loop.driver.driver.current_a for loop in loops]), np.zeros((len(loops), nd)),
        rows([b.z for b in banks]), rows([b.y for b in banks]), rows([b.u for b in banks]),
        x_prev, rows([b._v_prev for b in banks]), np.array([banks[0]._x_prev is None]),
    )  # fmt: skip


@njit(cache=True)
def _distance_track(d0: float, step: float, out: np.ndarray) -> float:
    """out[k] = roller distance before step k, accumulated one step at a time as the
    simulator does it (so the same bits); returns the distance after the last step."""
    d = d0
    for k in range(out.size):
        out[k] = d
        d += step
    return d


def _distances(sim, n_steps: int) -> np.ndarray:
    """Roller distance before each of the next ``n_steps`` steps."""
    dist = np.empty(n_steps)
    _distance_track(sim.distance_m, sim.speed_mps * sim.control_period_s, dist)
    return dist


def fused_runs(loops: Sequence[DirectLoop], n_steps: int, record_every: int = 1,
               chunk_steps: int = 2000) -> list[RunResult]:  # fmt: skip
    """Advance freshly built :class:`DirectLoop` s by ``n_steps`` each, batched.

    Runs with the same layout and damper side (:func:`_batch_key`) advance together, up to
    ``BATCH_RUNS`` at a time, through one compiled loop whose RK4 runs across them in SIMD
    lanes. Each gives the numbers of its ``loop.run(n_steps)`` bit for bit, and each loop's
    simulator state, step index, time and distance, estimator, coil currents and damper
    states are left as that run would leave them. Excitation is evaluated ``chunk_steps``
    steps at a time.
    """
    if n_steps < 0 or record_every < 1:
        raise ValueError(f"n_steps={n_steps!r} must be >= 0, record_every={record_every!r} >= 1")
    for loop in loops:
        _check_fresh(loop)
    groups: dict[tuple, list[int]] = {}
    seen: dict[int, tuple] = {}
    for i, loop in enumerate(loops):
        groups.setdefault(_batch_key(loop, seen), []).append(i)
    results: list[RunResult | None] = [None] * len(loops)
    size = BATCH_RUNS if native.AVAILABLE else 1  # without the C kernels: one run at a time
    for members in groups.values():
        for b in range(0, len(members), size):
            part = members[b : b + size]
            batch = [loops[i] for i in part]
            for i, res in zip(part, _fused_batch(batch, n_steps, record_every, chunk_steps),
                              strict=True):  # fmt: skip
                results[i] = res
    return results  # type: ignore[return-value]


def _fused_batch(loops: Sequence[DirectLoop], n_steps: int, record_every: int,
                 chunk_steps: int) -> list[RunResult]:  # fmt: skip
    sims = [loop.rig.simulator for loop in loops]
    s0, R = sims[0], len(loops)
    mats = [sim._mats for sim in sims]
    S, h = int(mats[0]["substeps"]), float(mats[0]["h"])
    N, nw, n = s0._N, s0._nw, s0._n
    nd, n_acc = len(s0.damper_names), mats[0]["Sacc"].shape[0]
    exc = bool(s0._exc_active)
    K = 2 * S + 1 if exc else 1
    shared = _shared_damper_side(loops[0])
    state = _damper_state(loops)
    dmp = ((*shared[0], *state), *shared[1:])
    law = _law(loops)
    n_rec = -(-n_steps // record_every)
    rec = tuple(np.zeros((R, n_rec, k)) for k in (n, n, n_acc, nd, nd, nw))
    contact = tuple(
        np.ascontiguousarray(np.stack(a))
        for a in zip(
            *((m["Wr"], m["Ur"], sim._kgy, sim._W) for sim, m in zip(sims, mats, strict=True)),
            strict=True,
        )
    )
    status = np.array([0, -1], dtype=np.int64)
    if R == 1 and not native.AVAILABLE:
        m = mats[0]
        u_now = np.array(np.ravel(s0._u_now), dtype=float)
        rig1 = (
            (s0._xa, s0._xta, s0._force, s0._DT_neg, s0._g_hold, m["Eq"], m["Uz"], m["bias"],
             m["Bg"], m["Sacc"], s0._Sg, s0._Dqv, s0._Z, s0._work_for(S), m["rk4_weights"],
             u_now),
            (*m["Aa_csr"], *m["Wz_csr"]), (nw, N, n, S), h, bool(s0.nonlinear_contact),
        )  # fmt: skip

        def advance(k0: int, steps: int, U: np.ndarray) -> None:
            _loop_one(k0, steps, record_every, rig1, dmp, law, contact, U, rec, status)

        def final(r: int) -> tuple:
            return s0._xa, s0._force, s0._g_hold, u_now
    else:
        ops = native.pack_operators([sim.operator_matrices() for sim in sims])

        def cols(arrays) -> np.ndarray:  # run axis last, aligned for the C kernels
            return native.aligned(np.stack([np.asarray(a, dtype=float) for a in arrays], -1))

        xa = cols([sim._xa for sim in sims])
        force = cols([sim._force for sim in sims])
        g_hold = cols([sim._g_hold for sim in sims])  # -D^T F, written by each RK4 period
        u_now_b = cols([np.ravel(sim._u_now) for sim in sims])
        rk_scratch = native.aligned_zeros(native.rk4_scratch_size(N, nw, n, K, R))
        sens_scratch = native.aligned_zeros(native.sensor_scratch_size(nw, n, n_acc, R))
        rig = (xa, force, g_hold, u_now_b, native.aligned_zeros((n_acc, R)),
               native.aligned_zeros((2 * nd, R)), ops, cols([m["bias"] for m in mats]),
               rk_scratch, sens_scratch, np.zeros(R),
               (nw, N, n, S), h, mats[0]["rk4_weights"], bool(s0.nonlinear_contact))  # fmt: skip

        def advance(k0: int, steps: int, U: np.ndarray) -> None:
            _loop(k0, steps, record_every, rig, dmp, law, contact, U, rec, status)

        def final(r: int) -> tuple:
            return xa[:, r], force[:, r], g_hold[:, r], u_now_b[:, r]

    dists = [_distances(sim, n_steps) for sim in sims] if exc else None
    tau = np.arange(2 * S + 1) * (0.5 * h)
    t0 = time.perf_counter()
    for k0 in range(0, n_steps, chunk_steps):
        steps = min(chunk_steps, n_steps - k0)
        if exc:
            U_chunk = native.aligned_zeros((steps, K, 3 * nw, R))
            for r, sim in enumerate(sims):
                U_chunk[..., r] = sim.excitation_inputs(dists[r][k0 : k0 + steps], tau)
        else:
            U_chunk = native.aligned_zeros((1, 1, 3 * nw, R))
        advance(k0, steps, U_chunk)
        if status[1] >= 0:
            break
    wall = (time.perf_counter() - t0) / R
    done = int(status[0])
    out = []
    for r, (loop, sim) in enumerate(zip(loops, sims, strict=True)):
        _write_back(loop, r, state, done, *final(r))
        if status[1] == r:
            raise FloatingPointError(f"state became non-finite at step {done + 1} "
                                     f"(parameters {loop.parameters!r})")  # fmt: skip
        nb = sim._Sb.shape[0]
        signals = {"positions": rec[0][r], "velocities": rec[1][r],
                   "bogie_frame_lateral_accel": rec[2][r][:, :nb],
                   "carbody_lateral_accel": rec[2][r][:, nb:],
                   "damper_force": rec[3][r], "coil_current": rec[4][r],
                   "lateral_contact_force": rec[5][r]}  # fmt: skip
        out.append(
            RunResult(
                parameters=loop.parameters,
                n_steps=n_steps,
                period_s=sim.control_period_s,
                record_every=record_every,
                dof_names=tuple(sim.dof_names),
                signals=signals,
                final_state=sim.state_vector,
                damper_names=tuple(sim.damper_names),
                speed_mps=sim.speed_mps,
                wall_s=wall,
                summary=_summary(signals),
            )
        )
    if status[1] >= 0:  # a later member failed: the earlier ones were written back
        raise FloatingPointError(f"state became non-finite at step {done + 1}")
    return out


def _write_back(loop: DirectLoop, r: int, state: tuple, done: int, xa, force, g_hold,
                u_now) -> None:  # fmt: skip
    """Leave run r's cores as ``loop.run(done)`` would."""
    sim, bank, drv = loop.rig.simulator, loop.driver.dampers, loop.driver.driver
    est = loop.controller.controller.estimator
    s1, s2, coil, _, z, y, u, x_prev, v_prev, _ = state
    sim._xa[:] = xa
    sim._force[:] = force
    sim._g_hold[:] = g_hold
    sim.step_index += done
    sim.time_s = sim.step_index * sim.control_period_s
    sim.distance_m = _distance_track(sim.distance_m, sim.speed_mps * sim.control_period_s,
                                     np.empty(done))  # fmt: skip
    if done:
        if sim._exc_active:
            sim._u_now = np.array(u_now)
        est._s1[:], est._s2[:] = s1[r], s2[r]
        bank.z, bank.y, bank.u = z[r].copy(), y[r].copy(), u[r].copy()
        bank._x_prev, bank._v_prev = x_prev[r].copy(), v_prev[r].copy()
        drv.current_a = coil[r].copy()
        loop.rig.reading = sim.sensors()


def run_direct_many(
    loops: Sequence[DirectLoop], n_steps: Sequence[int]
) -> list[tuple[Recording, float]]:
    """:func:`run_direct` of several freshly built loops (run i for ``n_steps[i]``): the
    ones the fused loop covers advance in batches (:func:`fused_runs`), with the same
    Recordings. Returns (Recording, that run's share of the wall time in s) per loop."""
    out: list[tuple[Recording, float] | None] = [None] * len(loops)
    fused: dict[int, list[int]] = {}
    for i, (loop, n) in enumerate(zip(loops, n_steps, strict=True)):
        try:
            _check_fresh(loop)
        except ValueError:
            t0 = time.perf_counter()
            out[i] = (loop.run(int(n)), time.perf_counter() - t0)
            continue
        fused.setdefault(int(n), []).append(i)
    for n, members in fused.items():
        for i, res in zip(members, fused_runs([loops[i] for i in members], n), strict=True):
            out[i] = (res.recording(), res.wall_s)
    return out  # type: ignore[return-value]


def fused_run(loop: DirectLoop, n_steps: int, record_every: int = 1) -> RunResult:
    """Advance a freshly built :class:`DirectLoop` by ``n_steps`` in one compiled loop (a
    batch of one, :func:`fused_runs`): the same numbers as ``loop.run(n_steps)``, bit for
    bit, with the loop's cores left as that run would leave them."""
    return fused_runs([loop], n_steps, record_every)[0]


def _summary(signals: dict[str, np.ndarray]) -> dict[str, float]:
    def rms(a: np.ndarray) -> float:
        return float(np.sqrt(np.mean(a**2))) if a.size else 0.0

    def peak(a: np.ndarray) -> float:
        return float(np.abs(a).max(initial=0.0))

    return {
        "carbody_accel_rms_m_s2": rms(signals["carbody_lateral_accel"]),
        "bogie_accel_max_m_s2": peak(signals["bogie_frame_lateral_accel"]),
        "damper_force_rms_n": rms(signals["damper_force"]),
        "coil_current_rms_a": rms(signals["coil_current"]),
    }


_PARSED: dict[str, Any] = {}


def _copy_parsed(value: Any) -> Any:
    """A deep copy of parsed YAML: mappings and lists are rebuilt, immutable scalars shared
    (5x faster than copy.deepcopy, which is kept for any other type)."""
    if isinstance(value, dict):
        return {k: _copy_parsed(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy_parsed(v) for v in value]
    if value is None or isinstance(value, (str, int, float)):
        return value
    return copy.deepcopy(value)


@contextlib.contextmanager
def parsed_once() -> Iterator[None]:
    """While building ensemble runs, parse each YAML text once per process.

    Building a DirectLoop reads rig.yaml three times and the damper and vehicle files;
    PyYAML's pure-Python parser made that ~80 % of building a run. Inside this block
    ``yaml.safe_load`` returns a deep copy of the earlier result for the same text (the
    same data the parser would return), so runs are built exactly as DirectLoop builds them.
    """
    original = yaml.safe_load

    def safe_load(stream):
        text = stream if isinstance(stream, str) else stream.read()
        if text not in _PARSED:
            _PARSED[text] = original(text)
        return _copy_parsed(_PARSED[text])

    yaml.safe_load = safe_load
    try:
        yield
    finally:
        yaml.safe_load = original


def _build_loops(sets, parameter_file: str | None) -> list[DirectLoop]:
    """Fresh DirectLoops, one per override set, each YAML text parsed once (parsed_once)."""
    with parsed_once():
        return [DirectLoop(loop_parameters(parameter_file, s)) for s in sets]


def run_one(overrides: Mapping[str, Mapping[str, Any]] | None, n_steps: int,
            record_every: int = 1, parameter_file: str | None = None) -> RunResult:  # fmt: skip
    """Build one direct run from ``loop_parameters(parameter_file, overrides)`` and run it."""
    return fused_run(_build_loops([overrides], parameter_file)[0], n_steps, record_every)


def run_ensemble(
    parameter_sets: Sequence[Mapping[str, Mapping[str, Any]] | None],
    n_steps: int,
    *,
    workers: int | None = None,
    record_every: int = 10,
    parameter_file: str | None = None,
) -> list[RunResult]:
    """Run independent direct runs, one per override set, and return their results in order.

    ``workers=1``: in this thread; ``None``: one worker thread per core (``os.cpu_count()``).
    The runs go in chunks of up to ``BATCH_RUNS``: this thread builds a chunk (Python,
    under the GIL) while the workers advance the earlier ones in the compiled loop, which
    releases the GIL; the results stay in this process, so nothing is pickled. Each run is
    deterministic, so results do not depend on ``workers``.
    """
    sets = list(parameter_sets)
    n_workers = (os.cpu_count() or 1) if workers is None else int(workers)
    if n_workers < 1:
        raise ValueError(f"workers={workers!r}: must be >= 1")
    if n_workers == 1 or len(sets) <= 1:
        return fused_runs(_build_loops(sets, parameter_file), n_steps, record_every)
    size = max(1, min(BATCH_RUNS, math.ceil(len(sets) / n_workers)))
    with ThreadPoolExecutor(max_workers=n_workers) as pool:
        try:
            futures = []
            for a in range(0, len(sets), size):  # (only this thread parses YAML)
                loops = _build_loops(sets[a : a + size], parameter_file)
                futures.append(pool.submit(fused_runs, loops, n_steps, record_every))
            return [res for future in futures for res in future.result()]
        except BaseException:  # a bad set, a blown-up run, Ctrl-C: drop the queued chunks
            pool.shutdown(wait=True, cancel_futures=True)
            raise


def monte_carlo_sets(n: int, seed: int = 0) -> list[dict[str, dict[str, Any]]]:
    """``n`` random parameter sets around the defaults (a Monte Carlo of the loop): speed
    150-300 km/h, hybrid weight alpha 0-1, skyhook/groundhook gains +-50 %, initial wheelset
    disturbance 0-3 mm. Deterministic for a seed."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        out.append(
            {
                "rig_sim": {
                    "speed_kmh": float(rng.uniform(150.0, 300.0)),
                    "initial_wheelset_lateral_m": float(rng.uniform(0.0, 0.003)),
                },
                "damper_ctrl": {
                    "alpha": float(rng.uniform(0.0, 1.0)),
                    "skyhook_damping_ns_per_m": float(150e3 * rng.uniform(0.5, 1.5)),
                    "groundhook_damping_ns_per_m": float(150e3 * rng.uniform(0.5, 1.5)),
                },
            }
        )
    return out
