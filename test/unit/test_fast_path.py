"""The compiled (numba) simulator and damper kernels reproduce the reference trajectories.

References (none of them is output of the code under test):
* the pre-optimisation pure-numpy implementation (bench/reference_numpy.py, the old RK4
  period and the old damper bank, verbatim), on the same model matrices: the compiled path
  only changes the summation order of the matrix-vector products, so states agree to
  round-off (tolerance 1e-9 relative after 1 500 steps, observed ~1e-14);
* scipy solve_ivp (DOP853, rtol 1e-12) on the same right-hand side: the RK4 truncation
  error at h = 0.25 ms (tolerance 1e-6 relative).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bench.reference_numpy import NumpyLargeScaleBank, NumpyRK4
from damper_ctrl.core.mr_damper import MRDamperBank, load_damper
from rig_sim.core.rig_station import excitation_from_text
from rig_sim.core.simulator import RigSimulator
from rig_sim.core.vehicle import load_vehicle

SINE = "{type: sinusoidal, lateral_amplitude_m: 0.003, wavelength_m: 20}"


def _pair(vehicle: str, speed_kmh: float, excitation: str | None = None, **kw):
    exc = excitation_from_text(excitation) if excitation else None
    sim = RigSimulator(load_vehicle(vehicle), speed_mps=speed_kmh / 3.6, excitation=exc, **kw)
    sim.perturb(0.003)
    return sim, NumpyRK4(sim)


@pytest.mark.parametrize(
    "vehicle, speed, excitation, nonlinear",
    [
        ("high_speed_train", 300.0, None, True),
        ("high_speed_train", 200.0, SINE, True),
        ("high_speed_train", 250.0, None, False),
        ("single_wheelset_fixed_frame", 100.0, None, True),
        ("single_wheelset_fixed_frame", 60.0, SINE, True),
    ],
)
def test_compiled_rk4_matches_numpy_reference(vehicle, speed, excitation, nonlinear):
    sim, ref = _pair(vehicle, speed, excitation, nonlinear_contact=nonlinear)
    nd = len(sim.damper_names)
    forces = np.random.default_rng(3).normal(0.0, 2000.0, (1500, nd))
    S, h = sim.effective_substeps, sim._mats["h"]
    tau = np.arange(2 * S + 1) * (0.5 * h)
    worst = 0.0
    for f in forces:
        U = sim._excitation_at(tau) if excitation else None
        ref.step(f, U)
        sim.step(f)
        x, xr = sim.state_vector, ref.x
        worst = max(worst, np.abs(x - xr).max() / np.abs(xr).max())
    assert worst < 1e-9, worst
    assert np.abs(sim.state_vector).max() > 1e-5  # the run did move


def test_compiled_sensors_match_numpy_formula():
    sim, ref = _pair("high_speed_train", 300.0)
    for f in np.random.default_rng(1).normal(0.0, 2000.0, (300, 4)):
        sim.step(f)
        ref.step(f)
    r = sim.sensors()
    m = sim._mats
    xa = ref.xa.copy()
    ref._nonlinear_into(xa, m["bias"])
    acc = m["Sacc"] @ xa + sim._Sg @ sim._g_hold
    sr = sim._Dqv @ xa[: 2 * sim._n]
    got = np.concatenate([r.bogie_frame_lateral_accel, r.carbody_lateral_accel])
    np.testing.assert_allclose(got, acc, rtol=1e-9, atol=1e-9 * np.abs(acc).max())
    np.testing.assert_allclose(
        np.concatenate([r.damper_stroke, r.damper_stroke_rate]), sr, rtol=1e-9, atol=1e-15
    )


@pytest.mark.parametrize("vehicle", ["high_speed_train", "single_wheelset_fixed_frame"])
def test_compiled_rk4_matches_solve_ivp(vehicle):
    """Zero damper force, nonlinear contact: RK4 (4 sub-steps of 0.25 ms) vs DOP853."""
    sim, ref = _pair(vehicle, 200.0)
    nd = len(sim.damper_names)
    n_steps = 300
    x0 = sim.state_vector
    for _ in range(n_steps):
        sim.step(np.zeros(nd))
    N, nw = ref.N, ref.nw
    bias = sim._mats["bias"]
    c0 = np.zeros(N)

    def f(_t, x):
        xa = np.zeros(N + 2 * nw)
        xa[:N] = x
        return ref._rhs(xa, c0, bias, np.zeros(N)).copy()

    sol = solve_ivp(f, (0.0, n_steps * 1e-3), x0, method="DOP853", rtol=1e-12, atol=1e-15)
    assert sol.success
    xr = sol.y[:, -1]
    err = np.abs(sim.state_vector - xr).max() / np.abs(xr).max()
    assert err < 1e-6, err


def test_compiled_damper_bank_matches_numpy_reference():
    params = load_damper("railway_secondary_lateral")
    new, old = MRDamperBank(params, 4), NumpyLargeScaleBank(params, 4)
    rng = np.random.default_rng(2)
    t = np.arange(2000) * 1e-3
    x = 0.01 * np.sin(2 * np.pi * 2.0 * t[:, None] + np.arange(4))
    v = np.gradient(x, 1e-3, axis=0)
    cur = rng.uniform(0.0, params.max_current_a, (2000, 4))
    worst, peak = 0.0, 0.0
    for k in range(2000):
        fo = old.step(x[k], v[k], cur[k])
        fn = new.step(x[k], v[k], cur[k])
        worst = max(worst, np.abs(fn - fo).max())
        peak = max(peak, np.abs(fo).max())
    assert peak > 1e3
    assert worst < 1e-9 * peak, (worst, peak)


def test_same_inputs_give_bit_identical_trajectories():
    runs = []
    for _ in range(2):
        sim = RigSimulator(
            load_vehicle("high_speed_train"),
            speed_mps=250 / 3.6,
            excitation=excitation_from_text(SINE),
        )
        sim.perturb(0.002)
        for f in np.random.default_rng(5).normal(0.0, 2000.0, (400, 4)):
            sim.step(f)
        runs.append((sim.state_vector, sim.sensors().carbody_lateral_accel))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert np.array_equal(runs[0][1], runs[1][1])


def test_the_batched_c_kernels_are_built_here():
    """Ensembles need the C kernels (rig_sim/core/native.py); without them they silently run one
    run at a time, so a machine that should have them and does not is an error."""
    from rig_sim.core import native

    assert native.AVAILABLE, native.WHY_NOT


@pytest.mark.parametrize(
    "vehicle, speeds, excitation",
    [
        # 16 runs: the ensembles' batch size (its own compiled copy in batch_kernels.c)
        ("high_speed_train", tuple(np.linspace(120.0, 330.0, 16)), None),
        # 27 = 16 + 8 + 3: two-vector, one-vector and scalar lanes of the generic copy
        ("high_speed_train", tuple(np.linspace(150.0, 310.0, 27)), SINE),
        ("single_wheelset_fixed_frame", (40.0, 100.0, 160.0), None),
        ("single_wheelset_fixed_frame", tuple(np.linspace(60.0, 150.0, 11)), SINE),
        # one run: run_direct's batch of one (its own unrolled copy)
        ("high_speed_train", (250.0,), SINE),
        ("single_wheelset_fixed_frame", (90.0,), None),
    ],
)
def test_batched_rk4_and_sensors_are_bit_identical_to_each_run_alone(vehicle, speeds, excitation):
    """The ensemble's C kernels (run axis, union CSR) against each simulator's own step."""
    from rig_sim.core import native

    exc = excitation_from_text(excitation) if excitation else None
    sims = [RigSimulator(load_vehicle(vehicle), speed_mps=v / 3.6, excitation=exc) for v in speeds]
    for i, sim in enumerate(sims):
        sim.perturb(0.001 * (i % 3 + 1))
    s0, R = sims[0], len(sims)
    assert len({(s.effective_substeps, s._mats["h"]) for s in sims}) == 1  # one batch
    nw, N, n, S, h = s0._nw, s0._N, s0._n, s0.effective_substeps, s0._mats["h"]
    nd, n_acc = len(s0.damper_names), s0._mats["Sacc"].shape[0]
    K = 2 * S + 1 if excitation else 1
    ops = native.pack_operators([s.operator_matrices() for s in sims])
    meta, ints = ops[0], ops[1]
    a_groups = ints[meta[0, 2] : meta[0, 3]].reshape(-1, 3)  # A's (k, rows, shared)
    # speed-dependent wheelset rows carry a value per run, the rest one for all: both kinds
    # (a run alone shares every row)
    assert set(a_groups[:, 2]) == ({0, 1} if R > 1 else {1})

    def cols(arrays):
        return np.ascontiguousarray(np.stack(arrays, -1))

    xa, bias = cols([s._xa.copy() for s in sims]), cols([s._mats["bias"] for s in sims])
    g_hold = np.zeros((n, R))
    scratch = np.zeros(native.rk4_scratch_size(N, nw, n, K, R))
    sens = np.zeros(native.sensor_scratch_size(nw, n, n_acc, R))
    acc, sr, ss = np.zeros((n_acc, R)), np.zeros((2 * nd, R)), np.zeros(R)
    tau = np.arange(2 * S + 1) * (0.5 * h)
    rng = np.random.default_rng(5)
    for _ in range(400):
        F = rng.normal(0.0, 2000.0, (nd, R))
        U = cols([s._excitation_at(tau) if excitation else s._u_zero for s in sims])
        native.rk4_period_runs(xa, F, U, ops, bias, g_hold, scratch, nw, N, S, h,
                               s0._mats["rk4_weights"], s0.nonlinear_contact, ss)  # fmt: skip
        for r, sim in enumerate(sims):
            sim.step(F[:, r].copy())
        u_now = cols([np.ravel(s._u_now) for s in sims])
        native.sensor_values_runs(xa, g_hold, u_now, ops, bias, nw, N, s0.nonlinear_contact,
                                  sens, acc, sr)  # fmt: skip
        for r, sim in enumerate(sims):
            assert np.array_equal(xa[:N, r], sim.state_vector)
            assert ss[r] == sum(v * v for v in sim.state_vector.tolist())  # in kernel order
            reading = sim.sensors()
            assert np.array_equal(acc[:, r], np.r_[reading.bogie_frame_lateral_accel,
                                                   reading.carbody_lateral_accel])  # fmt: skip
            assert np.array_equal(
                sr[:, r], np.r_[reading.damper_stroke, reading.damper_stroke_rate]
            )
    assert np.abs(xa[:N]).max() > 1e-5 and (R == 1 or not np.array_equal(xa[:, 0], xa[:, 1]))
