"""Time-domain simulator: convergence, modal decay, limit cycle, determinism, I/O contract."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from rig_sim.core.simulator import RigSimulator
from rig_sim.core.stability import critical_speeds
from rig_sim.core.vehicle import build_model, load_vehicle

HIGH = {
    "contact.conicity": 0.52
}  # seed 002 high-conicity case: critical speed inside the test range


class StubExcitation:
    """Constant lateral alignment beyond ``start_m``; no cross-level."""

    def __init__(self, offset_m: float, start_m: float = 0.0) -> None:
        self.offset_m, self.start_m = offset_m, start_m

    def at_distance(self, distance_m):
        d = np.asarray(distance_m, dtype=float)
        al = np.where(d >= self.start_m, self.offset_m, 0.0)
        return al, np.zeros_like(d), np.zeros_like(d)


def _run(sim: RigSimulator, seconds: float, force=None) -> None:
    F = np.zeros(len(sim.damper_names)) if force is None else np.asarray(force, dtype=float)
    for _ in range(round(seconds / sim.control_period_s)):
        sim.step(F)


def _envelope(sim: RigSimulator, windows: int, window_s: float = 1.0) -> list[float]:
    iy = sim.model.static_arrays()["iy"]
    F = np.zeros(len(sim.damper_names))
    env = []
    for _ in range(windows):
        peak = 0.0
        for _ in range(round(window_s / sim.control_period_s)):
            sim.step(F)
            peak = max(peak, float(np.abs(sim.state_vector[iy]).max()))
        env.append(peak)
    return env


def test_small_amplitude_decays_at_least_damped_eigenvalue_rate():
    v = load_vehicle("high_speed_train", HIGH)
    V = 100.0  # below the linear critical speed (~124.5 m/s)
    model = build_model(v, mr_dampers=False)
    w, vec = np.linalg.eig(model.state_matrix(V))
    zeta = -w.real / np.abs(w)
    k = int(np.argmin(np.where(w.imag > 1e-6, zeta, np.inf)))
    lam, phi = w[k], vec[:, k]
    scale = 1e-5 / np.abs(phi[model.static_arrays()["iy"]]).max()  # 10 µm wheelset amplitude
    x0 = (phi * scale).real
    sim = RigSimulator(v, speed_mps=V, mr_dampers=False, nonlinear_contact=True)
    sim.set_state_vector(x0)
    T = 0.6
    _run(sim, T)
    expected = (phi * scale * np.exp(lam * T)).real
    err = np.linalg.norm(sim.state_vector - expected) / np.linalg.norm(x0)
    assert err < 0.01
    # amplitude ratio of the modal coordinate follows exp(sigma T)
    left = np.linalg.inv(vec)[k]
    ratio = abs(left @ sim.state_vector) / abs(left @ x0)
    assert ratio == pytest.approx(np.exp(lam.real * T), rel=0.02)


def test_integrator_converges_when_halving_the_substep():
    """RK4 on the nonlinear hunting motion: halving h shrinks the error ~16x (4th order)."""
    v = load_vehicle("high_speed_train", HIGH)
    finals = {}
    for S in (1, 2, 4, 32):
        sim = RigSimulator(v, speed_mps=140.0, mr_dampers=False, physics_substeps=S)
        sim.perturb(0.003)  # large enough that creep saturation is active
        _run(sim, 0.5)
        finals[S] = sim.state_vector
    n = sim.model.n_dof
    ref = finals[32]
    scale = np.abs(ref[:n]).max()
    e = {S: np.abs(finals[S][:n] - ref[:n]).max() / scale for S in (1, 2, 4)}
    assert e[4] < 1e-5  # stated tolerance at the default 4 sub-steps: 1e-5 of the amplitude
    assert e[1] < 1e-3
    assert e[2] < e[1] / 8 and e[4] < e[2] / 8


def test_exponential_integrator_is_exact_for_the_linear_model():
    v = load_vehicle("high_speed_train", HIGH)
    out = []
    for integ, S in (("exponential", 1), ("rk4", 32)):
        sim = RigSimulator(
            v,
            speed_mps=140.0,
            mr_dampers=False,
            physics_substeps=S,
            integrator=integ,
            nonlinear_contact=False,
        )
        sim.perturb(0.003)
        _run(sim, 0.5)
        out.append(sim.state_vector)
    n = sim.model.n_dof
    assert np.abs(out[0][:n] - out[1][:n]).max() < 1e-8 * np.abs(out[1][:n]).max()


def test_etd2_is_second_order_and_exact_when_linear():
    v = load_vehicle("high_speed_train", HIGH)

    def final(S, integ, nl=True):
        sim = RigSimulator(
            v,
            speed_mps=140.0,
            mr_dampers=False,
            physics_substeps=S,
            integrator=integ,
            nonlinear_contact=nl,
        )
        sim.perturb(0.003)
        _run(sim, 0.3)
        return sim.state_vector[: sim.model.n_dof]

    ref = final(16, "rk4")
    scale = np.abs(ref).max()
    e2, e4 = (np.abs(final(S, "etd2") - ref).max() / scale for S in (2, 4))
    assert e4 < 0.01 and 3.0 < e2 / e4 < 5.0
    lin = final(16, "rk4", nl=False)
    assert np.abs(final(1, "etd2", nl=False) - lin).max() < 1e-8 * np.abs(lin).max()


def test_rk4_adds_substeps_at_low_speed_and_stays_stable():
    v = load_vehicle("high_speed_train")
    sim = RigSimulator(v, speed_mps=1.0, physics_substeps=1, mr_dampers=False)
    assert sim.effective_substeps > 1
    sim.perturb(0.001)
    _run(sim, 0.3)
    assert np.all(np.isfinite(sim.state_vector))
    assert np.abs(sim.state_vector[sim.model.static_arrays()["iy"]]).max() < 0.0011
    sim.speed_mps = 80.0
    assert sim.effective_substeps == 1


def test_above_critical_speed_nonlinear_run_reaches_bounded_limit_cycle():
    v = load_vehicle("high_speed_train", HIGH)
    vc = critical_speeds(build_model(v), 50.0, 200.0).overall_mps
    V = 1.12 * vc
    sim = RigSimulator(v, speed_mps=V, mr_dampers=False, nonlinear_contact=True)
    sim.perturb(0.002)
    env = _envelope(sim, 6)
    assert env[-1] > 0.5e-3  # hunting does not die out (seed 002 0.5 mm criterion)
    assert env[-1] < sim.flange_clearance_m + 0.005  # bounded
    assert env[-1] == pytest.approx(env[-2], rel=0.03)  # settled amplitude
    lin = RigSimulator(v, speed_mps=V, mr_dampers=False, nonlinear_contact=False)
    lin.perturb(0.002)
    env_lin = _envelope(lin, 3)
    assert env_lin[-1] > 10 * env_lin[0]  # the linear model diverges


def test_flange_contact_limits_amplitude_when_friction_is_high():
    """With creep saturation out of the way (mu = 5) the flange dead band bounds the motion."""
    v = load_vehicle("high_speed_train", {**HIGH, "contact.friction_coefficient": 5.0})
    amp = {}
    for clearance in (0.004, 0.006):
        sim = RigSimulator(v, speed_mps=160.0, mr_dampers=False, flange_clearance_m=clearance)
        sim.perturb(0.003)
        amp[clearance] = _envelope(sim, 4)[-1]
        assert clearance < amp[clearance] < clearance + 0.006
    assert amp[0.006] > amp[0.004] + 0.001  # the amplitude follows the clearance


def test_deterministic_bit_identical():
    v = load_vehicle("high_speed_train", HIGH)
    runs = []
    for _ in range(2):
        sim = RigSimulator(v, speed_mps=130.0, excitation=StubExcitation(0.001, 5.0))
        sim.perturb(0.001)
        rng = np.random.default_rng(1)
        for _ in range(300):
            sim.step(rng.normal(0, 500.0, 4))
        runs.append(sim.state_vector)
    assert np.array_equal(runs[0], runs[1])


def test_step_validates_forces_and_speed():
    sim = RigSimulator(load_vehicle("high_speed_train"), speed_mps=50.0)
    with pytest.raises(ValueError, match="length 4"):
        sim.step(np.zeros(3))
    with pytest.raises(ValueError, match="front_bogie_right=nan"):
        sim.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="speed_mps"):
        sim.speed_mps = 0.0
    with pytest.raises(ValueError, match="speed_mps"):
        sim.speed_mps = float("inf")
    sim.speed_mps = 60.0
    assert sim.speed_mps == 60.0
    sim.step(np.zeros(4))
    assert sim.step_index == 1 and sim.time_s == pytest.approx(1e-3)


def test_sensor_layout_and_accelerations_match_finite_differences():
    sim = RigSimulator(load_vehicle("high_speed_train"), speed_mps=60.0, physics_substeps=8)
    assert sim.damper_names == (
        "front_bogie_left",
        "front_bogie_right",
        "rear_bogie_left",
        "rear_bogie_right",
    )
    sim.perturb(0.001)
    _run(sim, 0.05)
    r0 = sim.sensors()
    assert r0.bogie_frame_accel_locations == (
        "front_bogie_front_end",
        "front_bogie_rear_end",
        "rear_bogie_front_end",
        "rear_bogie_rear_end",
    )
    assert r0.carbody_accel_locations == ("front", "centre", "rear")
    assert r0.bogie_frame_lateral_accel.shape == (4,) and r0.carbody_lateral_accel.shape == (3,)
    n = sim.model.n_dof
    D = sim.model.damper_stroke_matrix()
    np.testing.assert_allclose(r0.damper_stroke, D @ sim.state_vector[:n])
    np.testing.assert_allclose(r0.damper_stroke_rate, D @ sim.state_vector[n : 2 * n])
    v_prev = sim.state_vector[n : 2 * n]
    sim.step(np.zeros(4))
    r1 = sim.sensors()
    v_mid = sim.state_vector[n : 2 * n]
    sim.step(np.zeros(4))
    v_next = sim.state_vector[n : 2 * n]
    acc_fd = (v_next - v_prev) / (2 * sim.control_period_s)
    Sb = sim._Sb  # accelerometer rows (same kinematics as the model's point Jacobian)
    np.testing.assert_allclose(r1.bogie_frame_lateral_accel, Sb @ acc_fd, rtol=0.02, atol=1e-3)
    del v_mid


def test_constant_damper_force_matches_linear_solution_and_sign():
    v = load_vehicle("high_speed_train")
    V, T = 50.0, 1.0
    sim = RigSimulator(v, speed_mps=V, nonlinear_contact=False)
    F = np.full(4, 1000.0)
    _run(sim, T, F)
    model = sim.model
    A = model.state_matrix(V)
    xss = -np.linalg.solve(A, model.damper_input_matrix() @ F)
    expected = xss - expm(A * T) @ xss  # from rest
    np.testing.assert_allclose(
        sim.state_vector, expected, atol=1e-9 * np.abs(xss).max() + 1e-12, rtol=1e-6
    )
    # F > 0 resists positive stroke: a held positive force drives the stroke negative
    assert np.all(model.damper_stroke_matrix() @ xss[: model.n_dof] < 0)


def test_excitation_shifts_vehicle_and_reaches_leading_wheelset_first():
    v = load_vehicle("high_speed_train")
    V = 40.0
    sim = RigSimulator(
        v, speed_mps=V, excitation=StubExcitation(0.002, start_m=12.0), mr_dampers=False
    )
    iy = sim.model.static_arrays()["iy"]
    first = [None] * 4
    F = np.zeros(0)
    for k in range(1000):
        sim.step(F)
        seen = sim.state().excitation_lateral_m
        for j in range(4):
            if first[j] is None and seen[j] != 0.0:
                first[j] = k
    assert first[0] < first[1] < first[2] < first[3]
    x = np.array([sim.model.body(w).x_m for w in sim.wheelset_names])
    delay_steps = (x[0] - x[3]) / V / sim.control_period_s
    assert first[3] - first[0] == pytest.approx(delay_steps, abs=1)
    assert first[0] == pytest.approx((12.0 - x[0]) / V / sim.control_period_s, abs=1)
    _run(sim, 20.0)
    st = sim.state()
    np.testing.assert_allclose(st.excitation_lateral_m, 0.002)
    np.testing.assert_allclose(st.positions[iy], 0.002, rtol=0.02)
    np.testing.assert_allclose(st.lateral_contact_force_n, 0.0, atol=20.0)  # N, vs 114 kN axle load


def test_sinusoidal_roller_excitation_matches_linear_frequency_response():
    """End to end: excitation module + position delay + input matrices + integrator."""
    excitation = pytest.importorskip("rig_sim.core.excitation")
    v = load_vehicle("high_speed_train")
    V, f, a = 50.0, 1.5, 0.001
    sim = RigSimulator(
        v,
        speed_mps=V,
        mr_dampers=False,
        nonlinear_contact=False,  # linear reference; saturation changes the response by ~2 %
        excitation=excitation.SinusoidalExcitation(a, V / f, start_distance_m=-1e3),
    )
    dt = sim.control_period_s
    k_car = sim.model.dof_index["carbody.lateral"]
    t_end, t_fit = 16.0, 3.0  # lightly damped carbody modes need ~12 s to settle
    ts, ys = [], []
    for k in range(round(t_end / dt)):
        sim.step(np.zeros(0))
        if (k + 1) * dt > t_end - t_fit:
            ts.append((k + 1) * dt)
            ys.append(sim.state_vector[k_car])
    ts, ys = np.array(ts), np.array(ys)
    w = 2 * np.pi * f
    basis = np.column_stack([np.cos(w * ts), np.sin(w * ts), np.ones_like(ts)])
    c, s_, _ = np.linalg.lstsq(basis, ys, rcond=None)[0]
    amp_sim = np.hypot(c, s_)
    model = sim.model
    x_ws = np.array([model.body(n).x_m for n in model.wheelset_names])
    # y_r,i(t) = a sin(w (t + x_i/V) + phi0): complex amplitude a e^{j w x_i / V}
    yr = a * np.exp(1j * w * x_ws / V)
    u = np.concatenate([yr, 1j * w * yr, np.zeros_like(yr)])
    A = model.state_matrix(V)
    X = np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, model.excitation_input_matrix(V) @ u)
    assert amp_sim == pytest.approx(abs(X[k_car]), rel=0.005)


def test_state_distance_integrates_the_roller_speed_through_a_speed_change():
    """RigState.distance comes from here: speed x period summed step by step (issue 16)."""
    v = load_vehicle("high_speed_train")
    sim = RigSimulator(v, speed_mps=50.0, mr_dampers=False)
    assert sim.state().distance_m == 0.0
    _run(sim, 0.2)  # 200 steps at 50 m/s
    sim.speed_mps = 80.0  # settable while running, as the speed_kmh parameter does
    _run(sim, 0.1)  # 100 steps at 80 m/s
    state = sim.state()
    assert state.step_index == 300
    assert state.distance_m == pytest.approx(200 * 50.0e-3 + 100 * 80.0e-3, rel=1e-12)
    assert state.distance_m == sim.distance_m  # the distance the excitation is read at


def test_excitation_chunks_give_the_inputs_of_one_period_at_a_time(monkeypatch):
    """The RK4 step takes its excitation inputs from a chunk of the next periods' inputs
    computed in one call (issue 18). Against a chunk of one period (each period's inputs
    computed alone, as before): the same states bit for bit, across a speed change in
    the middle of a chunk and past the chunks' ends."""
    from rig_sim.core import simulator as simulator_module
    from rig_sim.core.excitation import make_excitation

    def run(chunk_steps: int) -> np.ndarray:
        monkeypatch.setattr(simulator_module, "EXCITATION_CHUNK_STEPS", chunk_steps)
        excitation = make_excitation(
            {"type": "sinusoidal", "lateral_amplitude_m": 0.002, "wavelength_m": 12.0}
        )
        sim = RigSimulator(load_vehicle("high_speed_train"), speed_mps=60.0, excitation=excitation)
        rng = np.random.default_rng(3)
        states = []
        for k in range(450):
            if k == 130:
                sim.speed_mps = 75.0  # inside the first 200-step chunk
            sim.step(rng.normal(0, 300.0, 4))
            states.append(sim.state_vector.copy())
        return np.array(states)

    chunked, one_by_one = run(200), run(1)
    assert np.abs(chunked).max() > 0  # the excitation moves the vehicle
    assert np.array_equal(chunked, one_by_one)
