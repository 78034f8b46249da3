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
from typing import Any, NamedTuple

import numpy as np
import yaml
from numba import njit

from damper_ctrl.core import kernels as dk
from damper_ctrl.core.mr_damper import DamperKernelParameters, ForceCurrentTables
from damper_ctrl.core.velocity_estimator import BiquadCoefficients
from rig_loop.composition import loop_parameters
from rig_loop.direct import DirectLoop, Recording
from rig_sim.core import kernels as rk
from rig_sim.core import native
from rig_sim.core.native import rk4_period_runs, sensor_values_runs
from rig_sim.core.simulator import KernelLayout, KernelState, RunOperators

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


class DamperSideShared(NamedTuple):
    """What the runs of a batch share on the damper side (:func:`_batch_key`)."""

    bogie_map: np.ndarray  # per-damper bogie acceleration from the sensors (SensorLayout)
    carbody_map: np.ndarray
    estimator: BiquadCoefficients
    coil_step_gain: float
    max_current_step_a: float
    driver_max_current_a: float
    inverse: ForceCurrentTables
    dampers: DamperKernelParameters


class DamperSideState(NamedTuple):
    """The damper side's state, one row per run of a batch (copies of the cores')."""

    estimator_s1: np.ndarray
    estimator_s2: np.ndarray
    coil_current_a: np.ndarray
    command_a: np.ndarray
    z: np.ndarray
    y: np.ndarray
    u: np.ndarray
    previous_stroke_m: np.ndarray
    previous_stroke_rate_m_s: np.ndarray
    first_call: np.ndarray  # (1,): the batch's runs are fresh, or all have been called


class BatchLaw(NamedTuple):
    """Each run's control law (SemiActiveController), one entry per run."""

    feedback: np.ndarray  # skyhook, groundhook or hybrid (else a fixed current)
    fixed: np.ndarray
    fixed_current_a: np.ndarray
    on_off: np.ndarray
    caps_current: np.ndarray
    gains: np.ndarray  # (alpha, skyhook, groundhook damping, the law's max current)


@njit(cache=True, error_model="numpy")
def _damper_side(shared, state, law, acc, stroke, rate, force, accel, vel, demand):
    """Controller -> driver -> dampers of every run of a batch for one period, in the
    stations' order: sensor map, velocity estimator, law (ControllerStation ->
    SemiActiveController), the driver's accept (clip to [0, I_max]) and coil period, then
    the MR dampers' period.

    Run r owns rows r of the (R, ·) arrays. The runs of a batch share the estimator,
    driver and damper parameters (:func:`_batch_key`), so those kernels run once over all
    runs' dampers: element by element, what they compute for each damper alone. The law
    has per-run gains and runs per run. Every step is a kernel the stations call too.
    """
    est, inv, dmp = shared.estimator, shared.inverse, shared.dampers
    cmd, coil = state.command_a, state.coil_current_a
    x_prev, v_prev = state.previous_stroke_m, state.previous_stroke_rate_m_s
    nb = shared.bogie_map.shape[1]
    dk.sensor_map_rows(acc[:, :nb], acc[:, nb:], shared.bogie_map, shared.carbody_map, accel)
    dk.biquad(accel.ravel(), state.estimator_s1.ravel(), state.estimator_s2.ravel(), est.b0,
              est.b1, est.b2, est.a1, est.a2, vel.ravel())  # fmt: skip
    dk.fixed_current_rows(law.fixed, law.fixed_current_a, cmd)
    dk.hybrid_current_rows(vel, rate, law.feedback, law.gains, law.on_off, law.caps_current,
                           inv.inverse_rate_step_s_per_m, inv.n_rates,
                           inv.force_at_zero_current_n, inv.force_at_zero_current_step_n,
                           inv.force_span_n, inv.force_span_step_n, inv.n_forces, inv.current_a,
                           inv.current_step_a, demand, cmd)  # fmt: skip
    flat_cmd = cmd.ravel()
    dk.clip_count(flat_cmd, 0.0, shared.driver_max_current_a, flat_cmd)  # CurrentDriver.command
    dk.driver_period(coil.ravel(), flat_cmd, shared.coil_step_gain, shared.max_current_step_a,
                     shared.driver_max_current_a)  # fmt: skip
    dk.start_interpolation(state.first_call, x_prev, v_prev, stroke, rate)
    if dmp.spencer:
        dk.spencer_period(state.z.ravel(), state.y.ravel(), state.u.ravel(), x_prev.ravel(),
                          v_prev.ravel(), stroke.ravel(), rate.ravel(), coil.ravel(),
                          dmp.max_current_a, dmp.substeps, dmp.coefficients, dmp.voltage_filter,
                          force.ravel())  # fmt: skip
    else:
        dk.large_scale_period(state.z.ravel(), x_prev.ravel(), v_prev.ravel(), stroke.ravel(),
                              rate.ravel(), coil.ravel(), dmp.max_current_a, dmp.substeps,
                              dmp.coefficients, dmp.alpha_n, dmp.a1_ns_per_m, dmp.a2_s_per_m,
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


class BatchRig(NamedTuple):
    """The rig side of a batch for the C kernels: run axis last (native.aligned)."""

    augmented_state: np.ndarray  # (N + 2 nw, R): [x, g_nl(x)]
    held_force_n: np.ndarray  # (nd, R)
    held_generalised_force: np.ndarray  # (n, R)
    excitation_now: np.ndarray  # (3 nw, R)
    accel: np.ndarray  # (n_acc, R), the sensors of the step about to be taken
    strokes_and_rates: np.ndarray  # (2 nd, R)
    operators: np.ndarray  # native.pack_operators of the runs' operator_matrices
    bias: np.ndarray
    rk_scratch: np.ndarray
    sensor_scratch: np.ndarray
    substep_norms: np.ndarray  # (R,): non-finite marks a run that blew up
    n_wheelsets: int
    n_state: int
    n_dof: int
    substeps: int
    substep_s: float
    rk4_weights: np.ndarray
    nonlinear_contact: bool


class SingleRig(NamedTuple):
    """One run's rig side for the numba kernels (no C kernels): the simulator's own."""

    state: KernelState
    operators: RunOperators
    excitation_now: np.ndarray  # a copy, written back after the run
    layout: KernelLayout


class BatchContact(NamedTuple):
    """Each run's contact matrices (RunOperators), stacked on a leading run axis."""

    Wr: np.ndarray
    Ur: np.ndarray
    gravitational_stiffness_n_per_m: np.ndarray
    axle_load_n: np.ndarray


@njit(cache=True, error_model="numpy", nogil=True)
def _loop(k0, n_steps, every, rig, shared, state, law, contact, U_chunk, rec, status):
    """Steps k0 .. k0 + n_steps - 1 of a batch of R >= 1 runs: the damper side of all runs,
    one batched RK4 period and the sensors of all runs (see module docstring).

    ``rig`` is a :class:`BatchRig` (run axis last); ``U_chunk`` (n_steps or 1, K, 3nw, R).
    ``status`` = [steps done, run that became non-finite or -1].
    """
    xa, force, g_hold = rig.augmented_state, rig.held_force_n, rig.held_generalised_force
    u_now, acc, sr = rig.excitation_now, rig.accel, rig.strokes_and_rates
    ops, bias = rig.operators, rig.bias
    rk_scratch, sens_scratch, ss = rig.rk_scratch, rig.sensor_scratch, rig.substep_norms
    nw, N, n, S = rig.n_wheelsets, rig.n_state, rig.n_dof, rig.substeps
    h, w, nonlinear = rig.substep_s, rig.rk4_weights, rig.nonlinear_contact
    R = xa.shape[1]
    nd = force.shape[0]
    n_acc = acc.shape[0]
    coil = state.coil_current_a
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
            Wr, Ur, kgy, W = (
                contact.Wr,
                contact.Ur,
                contact.gravitational_stiffness_n_per_m,
                contact.axle_load_n,
            )
            for r in range(R):
                for i in range(xa_r.size):
                    xa_r[i] = xa[i, r]
                for i in range(u_r.size):
                    u_r[i] = u_now[i, r]
                _record(rec, kk // every, r, xa_r, n, acc_r[r], force_r[r], coil[r],
                        (Wr[r], Ur[r], kgy[r], W[r], nw, N), u_r)  # fmt: skip
        _damper_side(shared, state, law, acc_r, stroke, rate, force_r, accel, vel, demand)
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
def _loop_one(k0, n_steps, every, rig, shared, state, law, contact, U_chunk, rec, status):
    """:func:`_loop` for a single run with the simulator's own numba kernels, for when the
    C kernels are not available (with them, a run alone is a batch of one: the C RK4
    period is faster than the numba one even at one lane, docs/performance.md)."""
    xa, force, g_hold = (
        rig.state.augmented_state,
        rig.state.held_force_n,
        rig.state.held_generalised_force,
    )
    o, u_now = rig.operators, rig.excitation_now
    xta, DTn, Eq, Uz, bias, Bg = o.scratch_state, o.minus_damper_map_t, o.Eq, o.Uz, o.bias, o.Bg
    Sacc, Sg, Dqv, Z, work, w = o.Sacc, o.Sg, o.Dqv, o.Z, o.work, o.rk4_weights
    (ap, ai, av), (zp, zi, zv) = o.Aa_csr, o.Wz_csr
    nw, N, n, S = rig.layout.n_wheelsets, rig.layout.n_state, rig.layout.n_dof, rig.layout.substeps
    h, nonlinear = rig.layout.substep_s, rig.layout.nonlinear_contact
    nd = force.size
    coil = state.coil_current_a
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
            Wr, Ur, kgy, W = (
                contact.Wr,
                contact.Ur,
                contact.gravitational_stiffness_n_per_m,
                contact.axle_load_n,
            )
            _record(rec, kk // every, 0, xa, n, acc[0], force, coil[0],
                    (Wr[0], Ur[0], kgy[0], W[0], nw, N), u_now)  # fmt: skip
        _damper_side(shared, state, law, acc, stroke, rate, force2, accel, vel, demand)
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
            setattr(rec, key, np.ascontiguousarray(self.signals[key]))  # as a row stack
        rec.speed_mps = np.full(len(rec.positions), self.speed_mps)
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
    if sim.step_index != 0 or loop.driver.driver.last_command_time_s is not None:
        raise ValueError("fused_run needs a freshly built DirectLoop")


def _shared_damper_side(loop: DirectLoop) -> DamperSideShared:
    """The damper-side parameters a batch shares: sensor map, estimator filter, driver,
    force-to-current tables and MR damper model (see :func:`_damper_side`)."""
    ctrl, drv, bank = loop.controller.controller, loop.driver.driver, loop.driver.dampers
    tables = ctrl.force_current_tables()
    return DamperSideShared(
        ctrl.layout.bogie_matrix,
        ctrl.layout.carbody_matrix,
        BiquadCoefficients(*(float(v) for v in ctrl.estimator.filter_coefficients())),
        float(drv.coil_step_gain),
        float(drv.max_current_step_a),
        float(drv.max_current_a),
        tables._replace(
            inverse_rate_step_s_per_m=float(tables.inverse_rate_step_s_per_m),
            n_rates=int(tables.n_rates),
            n_forces=int(tables.n_forces),
        ),
        bank.kernel_parameters(),
    )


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
    return (tuple(loop.rig.simulator.kernel_layout()),
            _fingerprint(_shared_damper_side(loop), seen))  # fmt: skip


def _law(loops: Sequence[DirectLoop]) -> BatchLaw:
    """Each run's law: feedback (skyhook, groundhook, hybrid) or a fixed current."""
    ctrls = [loop.controller.controller for loop in loops]
    fixed = [ctrl.fixed_current_a() for ctrl in ctrls]
    return BatchLaw(
        feedback=np.array([f is None for f in fixed], dtype=np.bool_),
        fixed=np.array([f is not None for f in fixed], dtype=np.bool_),
        fixed_current_a=np.array([0.0 if f is None else f for f in fixed], dtype=float),
        on_off=np.array([ctrl.variant == "on_off" for ctrl in ctrls], dtype=np.bool_),
        caps_current=np.array([ctrl.caps_current for ctrl in ctrls], dtype=np.bool_),
        gains=np.array([(ctrl.effective_alpha(), ctrl.skyhook_damping_ns_per_m,
                         ctrl.groundhook_damping_ns_per_m, ctrl.max_current_a)
                        for ctrl in ctrls], dtype=float),
    )  # fmt: skip


def _damper_state(loops: Sequence[DirectLoop]) -> DamperSideState:
    """The damper side's state, one row per run: estimator, coil currents, command buffer,
    damper internal states and last kinematics (copies, written back afterwards)."""
    filters = [loop.controller.controller.estimator.filter_state() for loop in loops]
    banks = [loop.driver.dampers.kernel_state() for loop in loops]

    def rows(values) -> np.ndarray:
        return np.ascontiguousarray(np.stack([np.asarray(v, dtype=float) for v in values]))

    return DamperSideState(
        estimator_s1=rows([s1 for s1, _ in filters]),
        estimator_s2=rows([s2 for _, s2 in filters]),
        coil_current_a=rows([loop.driver.driver.current_a for loop in loops]),
        command_a=np.zeros((len(loops), len(banks[0].z))),
        z=rows([b.z for b in banks]),
        y=rows([b.y for b in banks]),
        u=rows([b.u for b in banks]),
        previous_stroke_m=rows([b.previous_stroke_m for b in banks]),
        previous_stroke_rate_m_s=rows([b.previous_stroke_rate_m_s for b in banks]),
        first_call=np.array([bool(banks[0].first_call[0])]),
    )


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
    layout = s0.kernel_layout()
    ops = [sim.run_operators() for sim in sims]
    S, h = layout.substeps, layout.substep_s
    N, nw, n = layout.n_state, layout.n_wheelsets, layout.n_dof
    nd, n_acc = len(s0.damper_names), layout.n_accel
    exc = layout.excitation_active
    K = 2 * S + 1 if exc else 1
    shared = _shared_damper_side(loops[0])
    state = _damper_state(loops)
    law = _law(loops)
    n_rec = -(-n_steps // record_every)
    rec = tuple(np.zeros((R, n_rec, k)) for k in (n, n, n_acc, nd, nd, nw))
    contact = BatchContact(*(np.ascontiguousarray(np.stack(a)) for a in zip(
        *((o.Wr, o.Ur, o.gravitational_stiffness_n_per_m, o.axle_load_n) for o in ops),
        strict=True)))  # fmt: skip
    status = np.array([0, -1], dtype=np.int64)
    if R == 1 and not native.AVAILABLE:
        live = s0.kernel_state()
        rig1 = SingleRig(live, ops[0], np.array(live.excitation_now, dtype=float), layout)

        def advance(k0: int, steps: int, U: np.ndarray) -> None:
            _loop_one(k0, steps, record_every, rig1, shared, state, law, contact, U, rec, status)

        def final(r: int) -> tuple:
            return (*live[:3], rig1.excitation_now)
    else:

        def cols(arrays) -> np.ndarray:  # run axis last, aligned for the C kernels
            return native.aligned(np.stack([np.asarray(a, dtype=float) for a in arrays], -1))

        lives = [sim.kernel_state() for sim in sims]
        rig = BatchRig(
            augmented_state=cols([s.augmented_state for s in lives]),
            held_force_n=cols([s.held_force_n for s in lives]),
            held_generalised_force=cols([s.held_generalised_force for s in lives]),
            excitation_now=cols([s.excitation_now for s in lives]),
            accel=native.aligned_zeros((n_acc, R)),
            strokes_and_rates=native.aligned_zeros((2 * nd, R)),
            operators=native.pack_operators([sim.operator_matrices() for sim in sims]),
            bias=cols([o.bias for o in ops]),
            rk_scratch=native.aligned_zeros(native.rk4_scratch_size(N, nw, n, K, R)),
            sensor_scratch=native.aligned_zeros(native.sensor_scratch_size(nw, n, n_acc, R)),
            substep_norms=np.zeros(R),
            n_wheelsets=nw,
            n_state=N,
            n_dof=n,
            substeps=S,
            substep_s=h,
            rk4_weights=ops[0].rk4_weights,
            nonlinear_contact=layout.nonlinear_contact,
        )

        def advance(k0: int, steps: int, U: np.ndarray) -> None:
            _loop(k0, steps, record_every, rig, shared, state, law, contact, U, rec, status)

        def final(r: int) -> tuple:
            return (rig.augmented_state[:, r], rig.held_force_n[:, r],
                    rig.held_generalised_force[:, r], rig.excitation_now[:, r])  # fmt: skip

    dists = [sim.upcoming_distances(n_steps) for sim in sims] if exc else None
    tau = sims[0].rk4_input_times()  # the batch shares its layout: the same substeps
    t0 = time.perf_counter()
    for k0 in range(0, n_steps, chunk_steps):
        steps = min(chunk_steps, n_steps - k0)
        if exc:
            U_chunk = native.aligned_zeros((steps, K, 3 * nw, R))
            computed: dict[tuple, np.ndarray] = {}  # runs on the same track share inputs
            for r, sim in enumerate(sims):
                chunk = dists[r][k0 : k0 + steps]
                key = (sim.excitation_identity(), chunk.tobytes())
                if key not in computed:
                    computed[key] = sim.excitation_inputs(chunk, tau)
                U_chunk[..., r] = computed[key]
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
        nb = layout.n_bogie_accel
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


def _write_back(loop: DirectLoop, r: int, state: DamperSideState, done: int, xa, force, g_hold,
                u_now) -> None:  # fmt: skip
    """Leave run r's cores as ``loop.run(done)`` would."""
    sim, bank, drv = loop.rig.simulator, loop.driver.dampers, loop.driver.driver
    live = sim.kernel_state()
    live.augmented_state[:] = xa
    live.held_force_n[:] = force
    live.held_generalised_force[:] = g_hold
    distance = sim.upcoming_distances(done + 1)[-1]  # after the last of ``done`` steps
    sim.resume_after(done, distance, u_now)
    if done:
        s1, s2 = loop.controller.controller.estimator.filter_state()
        s1[:], s2[:] = state.estimator_s1[r], state.estimator_s2[r]
        bank.set_kernel_state(state.z[r], state.y[r], state.u[r], state.previous_stroke_m[r],
                              state.previous_stroke_rate_m_s[r])  # fmt: skip
        drv.current_a = state.coil_current_a[r].copy()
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
