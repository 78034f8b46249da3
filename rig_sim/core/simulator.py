"""Time-domain roller-rig simulator: fixed control period, fixed physics sub-steps.

State x = [q, q', zm] of :class:`rig_sim.core.model.LateralModel`. The equations are split as

    x' = A(V) x + B_g (g_damper + g_exc(t) + g_nl(x, t))

with the linear model A(V) (suspension, Maxwell elements, linear Kalker creep, gravitational
stiffness) and the nonlinear contact correction g_nl (zero in the linear regime):

* creep saturation (Shen, Hedrick & Elkins 1983, Johnson–Vermeulen cubic): with the
  linear creep-force resultant per wheel F_lin and u = F_lin/(mu·N), the force is scaled
  by eps(u) = 1 - u/3 + u²/27 for u < 3, 1/u otherwise, so |F| <= mu·N; g_nl adds
  (eps - 1)·F_lin to the wheelset lateral force and yaw moment;
* flange contact: a dead-band spring F = -k_f (y_rel - clip(y_rel, -delta, delta))
  (clearance delta, stiffness k_f after True & Jensen's Cooperrider bogie model).

Integrators (all fixed-step, sub-step h = control period / physics_substeps, sharing the
one right-hand side above):

* ``"rk4"`` (default): classic fourth-order Runge–Kutta. ``physics_substeps`` is a
  minimum: at low speed, where the 1/V creep damping is stiff, the sub-step count for that
  speed is raised so that |lambda|max·h <= 2.5 (``effective_substeps``; deterministic);
* ``"etd2"``: exponential time differencing RK2 (Cox & Matthews 2002, ETD2RK) —
  exact for the linear part, second order in g_nl, stiff-safe, two g_nl evaluations;
* ``"exponential"``: exponential Euler / ETD1, x_{k+1} = Phi x_k + Gamma (g(t_k + h/2) +
  g_nl(x_k)), Phi = e^{A h}, Gamma = ∫_0^h e^{A s} ds B_g — exact when linear, only first
  order in g_nl (use for linear runs).

Damper forces are held constant over a control period (zero-order hold): the force
computed for step k acts during step k+1.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np
from scipy import linalg

from rig_sim.core import kernels
from rig_sim.core.excitation import NoExcitation
from rig_sim.core.model import LateralModel
from rig_sim.core.vehicle import Vehicle, build_model


class Excitation(Protocol):
    """Roller excitation (rig_sim.core.excitation implements it)."""

    def at_distance(self, distance_m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """lateral alignment (m), d(alignment)/d(distance) (m/m), cross-level (rad)."""
        ...


@dataclass
class SensorReading:
    """What the real rig's sensors give (RigSensors message)."""

    step_index: int
    time_s: float
    roller_speed_mps: float
    bogie_frame_accel_locations: tuple[str, ...]
    bogie_frame_lateral_accel: np.ndarray  # m/s², above the axle boxes, 2 per bogie
    carbody_accel_locations: tuple[str, ...]
    carbody_lateral_accel: np.ndarray  # m/s²
    damper_names: tuple[str, ...]
    damper_stroke: np.ndarray  # m
    damper_stroke_rate: np.ndarray  # m/s


@dataclass
class StateSnapshot:
    """Ground truth (RigState message)."""

    step_index: int
    time_s: float
    speed_mps: float
    distance_m: float  # travelled on the rollers since the start: the sum of speed x period
    dof_names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    excitation_lateral_m: np.ndarray  # per wheelset
    excitation_cross_level_rad: np.ndarray  # per wheelset
    lateral_contact_force_n: np.ndarray  # per wheelset (both wheels), for Nadal Y/Q


class KernelLayout(NamedTuple):
    """Sizes of the compiled state at the current speed (rig_sim.core.kernels)."""

    n_state: int  # N: positions, velocities and the creep/damper internal states
    n_wheelsets: int
    n_dof: int
    substeps: int  # RK4 sub-steps per control period at this speed (effective_substeps)
    substep_s: float
    n_accel: int  # accelerometer channels: the bogie frames' first, then the carbody's
    n_bogie_accel: int
    excitation_active: bool
    nonlinear_contact: bool


class KernelState(NamedTuple):
    """The live arrays one compiled control period reads and writes in place."""

    augmented_state: np.ndarray  # [x, g_nl(x)], N + 2 nw
    held_force_n: np.ndarray  # the damper forces of the period
    held_generalised_force: np.ndarray  # -D^T F (n), written by each RK4 period
    excitation_now: np.ndarray  # the roller inputs at the current distance (3 nw)


class RunOperators(NamedTuple):
    """The operators of a run at the current speed, as the compiled kernels take them
    (kernels.rk4_period, kernels.sensor_values, kernels.contact_force)."""

    scratch_state: np.ndarray  # xta, the RK4 stage buffer
    minus_damper_map_t: np.ndarray  # -D^T
    Eq: np.ndarray
    Uz: np.ndarray
    bias: np.ndarray
    Bg: np.ndarray
    Sacc: np.ndarray
    Sg: np.ndarray
    Dqv: np.ndarray
    Z: np.ndarray
    work: np.ndarray
    rk4_weights: np.ndarray
    Aa_csr: tuple
    Wz_csr: tuple
    Wr: np.ndarray
    Ur: np.ndarray
    gravitational_stiffness_n_per_m: np.ndarray
    axle_load_n: np.ndarray


_INTEGRATORS = ("exponential", "etd2", "rk4")
# steps whose RK4 excitation inputs one excitation call computes ahead (_rk4_excitation)
EXCITATION_CHUNK_STEPS = 200
_RK4_LIMIT = 2.5  # |lambda|·h bound inside the RK4 stability region (real-axis limit 2.785)


_MODELS: dict[tuple, LateralModel] = {}


def _shared_model(vehicle: Vehicle, mr_dampers: bool) -> LateralModel:
    """``build_model(vehicle, mr_dampers=...)``, one per distinct vehicle and process.

    Assembly costs ~0.85 ms, a third of building a run, and an ensemble builds many runs of
    one vehicle. Sharing is safe: a LateralModel is not changed after assembly (its cache
    only holds matrices derived from it, keyed by speed), and the simulator only reads it.
    """
    key = (vehicle.name, json.dumps(vehicle.topology, sort_keys=True, default=str),
           tuple(sorted(vehicle.params.items())), bool(mr_dampers))  # fmt: skip
    model = _MODELS.get(key)
    if model is None:
        if len(_MODELS) >= 32:
            _MODELS.clear()
        model = _MODELS[key] = build_model(vehicle, mr_dampers=mr_dampers)
    return model


class RigSimulator:
    """Vehicle on the rollers, stepped one control period at a time (see module docstring)."""

    def __init__(
        self,
        vehicle: Vehicle,
        *,
        speed_mps: float,
        excitation: Excitation | None = None,
        control_period_s: float = 1e-3,
        physics_substeps: int = 4,
        nonlinear_contact: bool = True,
        flange_clearance_m: float | None = None,
        mr_dampers: bool = True,
        integrator: str = "rk4",
    ) -> None:
        if not (math.isfinite(control_period_s) and control_period_s > 0):
            raise ValueError(f"control_period_s must be finite and > 0, got {control_period_s!r}")
        if (
            isinstance(physics_substeps, bool)
            or not isinstance(physics_substeps, int)
            or physics_substeps < 1
        ):
            raise ValueError(f"physics_substeps must be an integer >= 1, got {physics_substeps!r}")
        if integrator not in _INTEGRATORS:
            raise ValueError(f"integrator must be one of {_INTEGRATORS}, got {integrator!r}")
        self.vehicle = vehicle
        self.model: LateralModel = _shared_model(vehicle, mr_dampers)
        m = self.model
        self.control_period_s = float(control_period_s)
        self.physics_substeps = physics_substeps
        self.integrator = integrator
        self.nonlinear_contact = bool(nonlinear_contact)
        self.excitation = excitation

        # a NoExcitation gives u = 0 at every time: skip evaluating it (same numbers)
        self._exc_active = excitation is not None and not isinstance(excitation, NoExcitation)
        self.dof_names = m.dof_names
        self.damper_names = m.damper_names
        self.wheelset_names = m.wheelset_names
        self._n, self._N, self._nw = m.n_dof, m.n_state, len(m.contacts)
        st = m.static_arrays()
        self._iy, self._ipsi = st["iy"], st["ipsi"]
        self._D = st["D"]
        self._minv = 1.0 / st["mass"]
        cs = m.contacts
        self._f11 = np.array([c.longitudinal_creep_n for c in cs])
        self._f22 = np.array([c.lateral_creep_n for c in cs])
        self._f23 = np.array([c.spin_creep_nm for c in cs])
        self._b = np.array([c.semi_contact_distance_m for c in cs])
        self._lam_r0 = np.array([c.effective_conicity / c.rolling_radius_m for c in cs])
        self._kgy = np.array([c.lateral_gravitational_stiffness_n_per_m for c in cs])
        self._W = np.array([c.axle_load_n for c in cs])
        mu = vehicle.get("contact.friction_coefficient")
        self._inv_muN = 1.0 / (mu * 0.5 * self._W)  # per wheel normal load W/2
        self.flange_clearance_m = (
            vehicle.get("contact.flange_clearance_m")
            if flange_clearance_m is None
            else float(flange_clearance_m)
        )
        if not (math.isfinite(self.flange_clearance_m) and self.flange_clearance_m > 0):
            raise ValueError(
                f"flange_clearance_m must be finite and > 0, got {flange_clearance_m!r}"
            )
        self._kf = vehicle.get("contact.flange_stiffness_n_per_m")
        self._x_ws = np.array([m.body(w).x_m for w in self.wheelset_names])
        self._build_sensors()
        S_rows = np.vstack([self._Sb, self._Sc])
        self._Sg = np.ascontiguousarray(S_rows * self._minv[None, :])
        nd = self._D.shape[0]
        self._Dqv = np.zeros((2 * nd, 2 * self._n))
        self._Dqv[:nd, : self._n] = self._D
        self._Dqv[nd:, self._n :] = self._D
        # state (the state vector self._x is a view into the augmented buffer, see _alloc_buffers)
        self._force = np.zeros(len(self.damper_names))
        self._g_hold = np.zeros(self._n)
        self.step_index = 0
        self.time_s = 0.0
        self.distance_m = 0.0
        self._alloc_buffers()
        self._speed_cache: dict[float, dict] = {}
        self._excitation_chunk: tuple | None = None  # (first step, mats, distances, inputs)
        self._speed = 0.0
        self.speed_mps = speed_mps
        self._u_now = self._excitation_at(np.zeros(1))[0]  # (3nw,) at current distance

    # ------------------------------------------------------------- speed
    @property
    def speed_mps(self) -> float:
        """Roller (running) speed V in m/s; settable while running."""
        return self._speed

    @speed_mps.setter
    def speed_mps(self, value: float) -> None:
        try:
            V = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"speed_mps must be a finite number > 0, got {value!r}") from None
        if not math.isfinite(V) or V <= 0:
            raise ValueError(f"speed_mps must be finite and > 0, got {value!r}")
        mats = self._speed_cache.get(V)
        if mats is None:
            mats = self._matrices(V)
            if len(self._speed_cache) > 64:
                self._speed_cache.clear()
            self._speed_cache[V] = mats
        self._speed = V
        self._mats = mats

    def _matrices(self, V: float) -> dict[str, np.ndarray]:
        m = self.model
        n, N, nw = self._n, self._N, self._nw
        A = m.state_matrix(V)
        Bg = m.force_input_matrix()
        S = self.physics_substeps
        rho = float(np.abs(np.linalg.eigvals(A)).max())
        if self.integrator == "rk4" and rho * self.control_period_s / S > _RK4_LIMIT:
            # low speed: the 1/V creep damping is stiff; keep RK4 stable with more sub-steps
            S = math.ceil(rho * self.control_period_s / _RK4_LIMIT)
        h = self.control_period_s / S
        Eq = m.excitation_force_matrix(V)  # (n, 3nw)
        # Reporting rows R = Wr x + Ur u: xi_x, xi_y, y_rel, Fy_lin, Mz_lin (each nw), where
        # Fy_lin = -2 f22 xi_y - 2 f23 psi'/V and Mz_lin = -2 f11 b xi_x + 2 f23 xi_y.
        Wr = np.zeros((5 * nw, N))
        Ur = np.zeros((5 * nw, 3 * nw))
        r = np.arange(nw)
        iy, ip = self._iy, self._ipsi
        b, lr, f11, f22, f23 = self._b, self._lam_r0, self._f11, self._f22, self._f23
        Wr[r, n + ip] = b / V  # xi_x = b psi'/V + lam_eff (y - y_r)/r0
        Wr[r, iy] = lr
        Ur[r, r] = -lr
        Wr[nw + r, n + iy] = 1.0 / V  # xi_y = (y' - y_r')/V - psi
        Wr[nw + r, ip] = -1.0
        Ur[nw + r, nw + r] = -1.0 / V
        Wr[2 * nw + r, iy] = 1.0  # y_rel = y - y_r
        Ur[2 * nw + r, r] = -1.0
        Wr[3 * nw + r] = -2 * f22[:, None] * Wr[nw + r]
        Wr[3 * nw + r, n + ip] += -2 * f23 / V
        Ur[3 * nw + r] = -2 * f22[:, None] * Ur[nw + r]
        Wr[4 * nw + r] = -2 * (f11 * b)[:, None] * Wr[r] + 2 * f23[:, None] * Wr[nw + r]
        Ur[4 * nw + r] = -2 * (f11 * b)[:, None] * Ur[r] + 2 * f23[:, None] * Ur[nw + r]
        # Kernel rows Z = Wz xa + Uz u + bias (6 nw): u_x, u_y (creep components / mu N),
        # k_f (y_rel - delta), k_f (y_rel + delta), Fy_lin/27, Mz_lin/27 (see _nonlinear_into)
        scale = np.concatenate([f11, f22]) * np.tile(self._inv_muN, 2)
        kf, d = self._kf, self.flange_clearance_m
        Wz = np.zeros((6 * nw, N + 2 * nw))
        Uz = np.zeros((6 * nw, 3 * nw))
        Wz[: 2 * nw, :N] = Wr[: 2 * nw] * scale[:, None]
        Uz[: 2 * nw] = Ur[: 2 * nw] * scale[:, None]
        for blk in (2, 3):
            Wz[blk * nw : (blk + 1) * nw, :N] = kf * Wr[2 * nw : 3 * nw]
            Uz[blk * nw : (blk + 1) * nw] = kf * Ur[2 * nw : 3 * nw]
        Wz[4 * nw :, :N] = Wr[3 * nw :] / 27.0
        Uz[4 * nw :] = Ur[3 * nw :] / 27.0
        bias = np.zeros(6 * nw)
        bias[2 * nw : 3 * nw] = -kf * d
        bias[3 * nw : 4 * nw] = kf * d
        sel = np.concatenate([iy, ip])
        Aa = np.ascontiguousarray(np.hstack([A, Bg[:, sel]]))
        exp_mats: dict[str, np.ndarray] = {}
        if self.integrator != "rk4":  # the exponential integrators' matrices (RK4 needs none)
            # Phi, Gamma from the augmented exponential [[A, Bg], [0, 0]]·h (Van Loan)
            aug = np.zeros((N + n, N + n))
            aug[:N, :N] = A * h
            aug[:N, N:] = Bg * h
            E = linalg.expm(aug)
            Phi = E[:N, :N]
            Gam = np.ascontiguousarray(E[:N, N:])
            # G2 = ∫_0^h e^{A(h-s)} B_g s ds from [[A, B_g, 0], [0, 0, I], [0, 0, 0]]·h (ETD2RK)
            aug3 = np.zeros((N + 2 * n, N + 2 * n))
            aug3[:N, :N] = A * h
            aug3[:N, N : N + n] = Bg * h
            aug3[N : N + n, N + n :] = np.eye(n) * h
            G2 = linalg.expm(aug3)[:N, N + n :] / h  # divided by h once here
            exp_mats = {
                "PG": np.ascontiguousarray(np.hstack([Phi, Gam[:, sel]])),
                "Gam": Gam,
                "G2": np.ascontiguousarray(G2),
                "G2nl": np.ascontiguousarray(G2[:, sel]),
            }
        n_rows = np.vstack([self._Sb, self._Sc])
        Wz = np.ascontiguousarray(Wz)
        return {
            "Aa_csr": kernels.to_csr(Aa),
            "Wz_csr": kernels.to_csr(Wz),
            "Sacc": np.ascontiguousarray(n_rows @ Aa[n : 2 * n]),
            "rk4_weights": np.array([h / 6.0, h / 3.0, h / 3.0, h / 6.0]),
            "rk4_input_times": np.arange(2 * S + 1) * (0.5 * h),  # u at every RK4 stage
            "rho_h": rho * h,
            "substeps": S,
            "A": A,
            "Aa": Aa,
            "Bg": np.ascontiguousarray(Bg),
            "Eq": np.ascontiguousarray(Eq),
            "Wr": Wr,
            "Ur": Ur,
            "Wz": Wz,
            "Uz": np.ascontiguousarray(Uz),
            "bias": bias,
            "h": h,
            **exp_mats,
        }

    # ----------------------------------------------------------- physics
    def _excitation_at(self, tau_s: np.ndarray) -> np.ndarray:
        """u = [y_r, y_r', theta] per wheelset at times tau after the current instant: (k, 3nw)."""
        return self.excitation_inputs(np.array([self.distance_m]), tau_s)[0]

    def rk4_input_times(self) -> np.ndarray:
        """Times after the start of a period [s] at which one RK4 period reads the roller
        inputs (every half substep, at the current speed's substeps): the ``tau`` of
        :meth:`excitation_inputs` for the ensemble's batched runs and for :meth:`step`."""
        return self._mats["rk4_input_times"]

    def upcoming_distances(self, n_steps: int) -> np.ndarray:
        """Roller distance before each of the next ``n_steps`` steps, accumulated one step
        at a time as :meth:`step` does (``np.add.accumulate`` adds in order: the same bits)."""
        increments = np.full(max(n_steps, 1), self._speed * self.control_period_s)
        increments[0] = self.distance_m
        return np.add.accumulate(increments)[:n_steps]

    def _rk4_excitation(self, tau_s: np.ndarray) -> np.ndarray:
        """This period's inputs u(tau) (:meth:`_excitation_at`), from a chunk of the next
        EXCITATION_CHUNK_STEPS periods' inputs computed in one excitation call, as the
        ensemble does (the same values: the call is element-wise). Evaluating the
        excitation for 9 instants in Python took ~15 % of a realtime step (py-spy, issue
        18). The chunk is rebuilt when the run leaves it: another speed (its matrices and
        tau), a distance it did not predict (a reset, resume_after)."""
        chunk = self._excitation_chunk
        if chunk is not None:
            first, mats, distances, inputs = chunk
            i = self.step_index - first
            if mats is self._mats and 0 <= i < len(distances) and distances[i] == self.distance_m:
                return inputs[i]
        distances = self.upcoming_distances(EXCITATION_CHUNK_STEPS)
        inputs = self.excitation_inputs(distances, tau_s)
        self._excitation_chunk = (self.step_index, self._mats, distances, inputs)
        return inputs[0]

    def excitation_identity(self) -> tuple:
        """What :meth:`excitation_inputs` depends on besides its arguments (the excitation
        object, the speed, the wheelsets' positions): two simulators with equal identities
        give equal inputs for equal arguments (the ensemble computes them once)."""
        return (id(self.excitation), self._speed, self._x_ws.tobytes())

    def excitation_inputs(self, distances_m: np.ndarray, tau_s: np.ndarray) -> np.ndarray:
        """u at times tau after each of several roller distances, at the current speed:
        (n_distances, n_tau, 3nw); each wheelset sees the input at its own position.

        One vectorised call of the excitation for all points (the element-wise values are
        the same as point by point); used per step and, for a whole run, by the ensemble.
        """
        nw = self._nw
        dist = np.asarray(distances_m, dtype=float)
        tau = np.asarray(tau_s, dtype=float)
        out = np.zeros((dist.size, tau.size, 3 * nw))
        if self.excitation is None:
            return out
        V = self._speed
        d = dist[:, None, None] + self._x_ws[None, None, :] + V * tau[None, :, None]
        al, der, cl = self.excitation.at_distance(d.ravel())
        out[:, :, :nw] = np.asarray(al, dtype=float).reshape(d.shape)
        out[:, :, nw : 2 * nw] = np.asarray(der, dtype=float).reshape(d.shape) * V
        out[:, :, 2 * nw :] = np.asarray(cl, dtype=float).reshape(d.shape)
        return out

    def _alloc_buffers(self) -> None:
        nw, N = self._nw, self._N
        self._Z = np.zeros(6 * nw)
        # augmented state buffers [x, g_nl]: the nonlinear forces ride in the tail
        self._xa = np.zeros(N + 2 * nw)
        self._xta = np.zeros(N + 2 * nw)
        self._x = self._xa[:N]
        self._xt = self._xta[:N]
        self._inc = np.zeros(N)
        self._xn = np.zeros(N)
        self._out = np.zeros(N)
        self._u_zero = np.zeros((1, 3 * nw))
        self._DT_neg = np.ascontiguousarray(-self._D.T)
        self._dtail = np.zeros(2 * nw)
        self._work = np.zeros(0)
        n_acc = self._Sb.shape[0] + self._Sc.shape[0]
        self._acc = np.zeros(n_acc)
        self._sr = np.zeros(2 * self._D.shape[0])
        self._Sacc_rows = n_acc

    def _work_for(self, S: int) -> np.ndarray:
        """Scratch for one RK4 period with S sub-steps (grown on demand, reused)."""
        size = (2 * S + 1) * (self._N + 6 * self._nw) + 5 * self._N + 6 * self._nw
        if self._work.size < size:
            self._work = np.zeros(size)
        return self._work

    def _nonlinear_into(self, xa: np.ndarray, zexc: np.ndarray) -> None:
        """Nonlinear contact correction g_nl(x) written into the tail of ``xa``.

        Creep saturation (Shen–Hedrick–Elkins): with u = |F_lin|/(mu N) and uc = min(u, 3),
        27·(eps - 1) = uc (uc - 9) + 27/max(u, 3) - 9, which is 27(-u/3 + u²/27) below u = 3
        and 27(1/u - 1) above; the rows Fy_lin/27, Mz_lin/27 undo the factor. Flange dead
        band: k_f·(max(y_rel - delta, 0) + min(y_rel + delta, 0)) opposes the motion.
        Computed by the compiled kernel :func:`rig_sim.core.kernels.nonlinear_tail`.
        """
        zp, zi, zv = self._mats["Wz_csr"]
        kernels.nonlinear_tail(xa, np.ascontiguousarray(zexc, dtype=float), zp, zi, zv,
                               self._nw, self._N, self._Z)  # fmt: skip

    def _rhs(
        self, xa: np.ndarray, cst: np.ndarray, zexc: np.ndarray, out: np.ndarray
    ) -> np.ndarray:
        """x' = A x + B_g (g_damper + g_exc) + B_g g_nl(x): the single physics right-hand side.

        ``xa`` = [x, tail]; ``cst`` = B_g (g_damper + g_exc) at the stage time; the nonlinear
        correction is written into the tail and enters through [A | B_g,nl]·xa.
        """
        mats = self._mats
        ap, ai, av = mats["Aa_csr"]
        zp, zi, zv = mats["Wz_csr"]
        kernels.rhs(xa, np.ascontiguousarray(cst, dtype=float),
                    np.ascontiguousarray(zexc, dtype=float), ap, ai, av, zp, zi, zv,
                    self._nw, self._N, self.nonlinear_contact, self._Z, out)  # fmt: skip
        return out

    # -------------------------------------------------------------- API
    def perturb(self, wheelset_lateral_m: float) -> None:
        """Set every wheelset's lateral displacement (m): initial disturbance (bifurcation runs)."""
        v = float(wheelset_lateral_m)
        if not math.isfinite(v):
            raise ValueError(f"wheelset_lateral_m must be finite, got {wheelset_lateral_m!r}")
        self._x[self._iy] = v

    def step(self, damper_force_n: np.ndarray) -> None:
        """Advance one control period with the damper forces (N) held constant; step_index += 1."""
        F = np.asarray(damper_force_n, dtype=float)
        if F.shape != self._force.shape:
            raise ValueError(
                f"damper_force_n must have length {len(self.damper_names)} "
                f"({', '.join(self.damper_names) or 'no dampers'}), got shape {F.shape}"
            )
        if not math.isfinite(float(F.sum())):
            bad = [
                f"{n}={v!r}"
                for n, v in zip(self.damper_names, F.tolist(), strict=True)
                if not math.isfinite(v)
            ]
            raise ValueError(f"damper_force_n must be finite: {', '.join(bad)}")
        self._force[:] = F
        if self.integrator != "rk4":
            np.dot(self._DT_neg, F, out=self._g_hold)
        mats = self._mats
        S = mats["substeps"]
        h = mats["h"]
        x, xa = self._x, self._xa
        bias = mats["bias"]
        if self.integrator == "exponential":
            Gam = mats["Gam"]
            if self.excitation is None:
                U = self._u_zero
                cexc = [Gam @ self._g_hold] * S
                zexc = [bias] * S
            else:
                tau = np.append((np.arange(S) + 0.5) * h, S * h)
                U = self._excitation_at(tau)
                Umid = U[:S]
                zexc = Umid @ mats["Uz"].T + bias  # (S, 6nw)
                cexc = (self._g_hold[None, :] + Umid @ mats["Eq"].T) @ Gam.T  # (S, N)
            PG, xn = mats["PG"], self._xn
            nonlinear = self._nonlinear_into if self.nonlinear_contact else None
            for k in range(S):
                if nonlinear is not None:
                    nonlinear(xa, zexc[k])
                np.dot(PG, xa, out=xn)
                xn += cexc[k]
                x[:] = xn
        elif self.integrator == "etd2":
            Gam, G2 = mats["Gam"], mats["G2"]
            if self.excitation is None:
                U = self._u_zero
                cexc = [Gam @ self._g_hold] * S
                dexc = None
                zexc = [bias] * (S + 1)
            else:
                tau = np.arange(S + 1) * h
                U = self._excitation_at(tau)
                gex = U @ mats["Eq"].T  # (S+1, n)
                zexc = U @ mats["Uz"].T + bias
                cexc = (self._g_hold[None, :] + gex[:S]) @ Gam.T
                dexc = np.diff(gex, axis=0) @ G2.T  # (S, N): G2 (g_exc,k+1 - g_exc,k)/h
            PG, G2nl, xn = mats["PG"], mats["G2nl"], self._xn
            xta, xt = self._xta, self._xt
            nl_on = self.nonlinear_contact
            tail_x = xa[self._N :]
            tail_p = xta[self._N :]
            for k in range(S):
                if nl_on:
                    self._nonlinear_into(xa, zexc[k])
                np.dot(PG, xa, out=xt)  # ETD1 predictor
                xt += cexc[k]
                if nl_on:
                    self._nonlinear_into(xta, zexc[k + 1])
                    np.subtract(tail_p, tail_x, out=self._dtail)
                    np.dot(G2nl, self._dtail, out=xn)
                    xt += xn
                if dexc is not None:
                    xt += dexc[k]
                x[:] = xt
        else:  # rk4: one compiled call for the whole control period
            exc_on = self._exc_active
            U = self._rk4_excitation(mats["rk4_input_times"]) if exc_on else self._u_zero
            ap, ai, av = mats["Aa_csr"]
            zp, zi, zv = mats["Wz_csr"]
            ss = kernels.rk4_period(
                xa, self._xta, self._force, self._DT_neg, self._g_hold, U, mats["Eq"],
                mats["Uz"], bias, mats["Bg"], ap, ai, av, zp, zi, zv, self._nw, self._N, S, h,
                mats["rk4_weights"], self.nonlinear_contact, self._work_for(S),
            )  # fmt: skip
            if not math.isfinite(ss):
                raise FloatingPointError(f"state became non-finite at step {self.step_index + 1}")
        if self.integrator != "rk4" and not math.isfinite(float(np.dot(x, x))):
            raise FloatingPointError(f"state became non-finite at step {self.step_index + 1}")
        self._u_now = U[-1]
        self.step_index += 1
        self.time_s = self.step_index * self.control_period_s
        self.distance_m += self._speed * self.control_period_s

    def operator_matrices(self) -> tuple[np.ndarray, ...]:
        """The matrices of one RK4 period and its sensors at the current speed, in the
        order of the ``OP_*`` slots of ``batch_kernels.c``, for batching runs
        (:func:`rig_sim.core.native.pack_operators`)."""
        m = self._mats
        return (m["Aa"], m["Wz"], m["Eq"], m["Uz"], self._DT_neg, m["Bg"], m["Sacc"], self._Sg,
                self._Dqv)  # fmt: skip

    def kernel_layout(self) -> KernelLayout:
        """The compiled state's sizes at the current speed (for the fused ensemble loop)."""
        mats = self._mats
        return KernelLayout(
            n_state=self._N,
            n_wheelsets=self._nw,
            n_dof=self._n,
            substeps=int(mats["substeps"]),
            substep_s=float(mats["h"]),
            n_accel=mats["Sacc"].shape[0],
            n_bogie_accel=self._Sb.shape[0],
            excitation_active=bool(self._exc_active),
            nonlinear_contact=self.nonlinear_contact,
        )

    def kernel_state(self) -> KernelState:
        """The live state arrays (views: writing them sets the state)."""
        u_now = np.ravel(self._u_now)
        return KernelState(self._xa, self._force, self._g_hold, u_now)

    def run_operators(self) -> RunOperators:
        """The operators at the current speed (shared, not copies: read only)."""
        m = self._mats
        return RunOperators(
            self._xta, self._DT_neg, m["Eq"], m["Uz"], m["bias"], m["Bg"], m["Sacc"],
            self._Sg, self._Dqv, self._Z, self._work_for(int(m["substeps"])), m["rk4_weights"],
            m["Aa_csr"], m["Wz_csr"], m["Wr"], m["Ur"], self._kgy, self._W,
        )  # fmt: skip

    def resume_after(self, steps: int, distance_m: float, excitation_now: np.ndarray) -> None:
        """Book-keeping after ``steps`` control periods advanced by a compiled loop on
        :meth:`kernel_state`'s arrays: step index, time, distance (as accumulated one
        step at a time) and the roller inputs reached."""
        self.step_index += steps
        self.time_s = self.step_index * self.control_period_s
        self.distance_m = distance_m
        if steps and self._exc_active:
            self._u_now = np.array(excitation_now)

    def sensors(self) -> SensorReading:
        """Sensor values at the current step (accelerations with the force currently held)."""
        mats = self._mats
        zp, zi, zv = mats["Wz_csr"]
        acc, sr = np.empty(self._Sacc_rows), np.empty(self._sr.size)
        # all accelerometers (with the nonlinear tail of the main buffer as scratch between
        # steps), strokes and stroke rates in one compiled call
        kernels.sensor_values(
            self._xa, self._g_hold, self._u_now, mats["Eq"], mats["Uz"], mats["bias"], zp, zi,
            zv, self._nw, self._N, self._n, self.nonlinear_contact, mats["Sacc"], self._Sg,
            self._Dqv, self._Z, acc, sr,
        )  # fmt: skip
        nb, nd = self._Sb.shape[0], self._D.shape[0]
        return SensorReading(
            step_index=self.step_index,
            time_s=self.time_s,
            roller_speed_mps=self._speed,
            bogie_frame_accel_locations=self._bogie_locs,
            bogie_frame_lateral_accel=acc[:nb],
            carbody_accel_locations=self._car_locs,
            carbody_lateral_accel=acc[nb:],
            damper_names=self.damper_names,
            damper_stroke=sr[:nd],
            damper_stroke_rate=sr[nd:],
        )

    def state(self) -> StateSnapshot:
        """Ground-truth snapshot at the current step."""
        n, nw, N = self._n, self._nw, self._N
        mats = self._mats
        u = self._u_now
        if self.nonlinear_contact:
            xa = self._xta
            xa[:N] = self._x
            xa[N:] = 0.0
            zexc = np.empty(6 * nw)
            kernels.dense_matvec_add(mats["Uz"], u, zexc, False)
            zexc += mats["bias"]
            self._nonlinear_into(xa, zexc)
            nl_y = xa[N : N + nw]
        else:
            nl_y = np.zeros(nw)
        # total lateral wheel-roller force: saturated creep + flange + gravitational + cross-level
        lat = np.empty(nw)
        kernels.contact_force(self._x, u, mats["Wr"], mats["Ur"], nl_y, self._kgy, self._W, nw, lat)
        return StateSnapshot(
            step_index=self.step_index,
            time_s=self.time_s,
            speed_mps=self._speed,
            distance_m=self.distance_m,
            dof_names=self.dof_names,
            positions=self._x[:n].copy(),
            velocities=self._x[n : 2 * n].copy(),
            excitation_lateral_m=u[:nw].copy(),
            excitation_cross_level_rad=u[2 * nw :].copy(),
            lateral_contact_force_n=lat,
        )

    @property
    def effective_substeps(self) -> int:
        """Physics sub-steps per control period actually used at the current speed."""
        return int(self._mats["substeps"])

    @property
    def state_vector(self) -> np.ndarray:
        """Copy of the full state x = [q, q', zm]."""
        return self._x.copy()

    def set_state_vector(self, x: np.ndarray) -> None:
        """Replace the full state (length n_state, finite)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self._N,) or not np.all(np.isfinite(x)):
            raise ValueError(f"state vector must be finite with shape ({self._N},)")
        self._x[:] = x

    # ----------------------------------------------------------- sensors
    def _build_sensors(self) -> None:
        m = self.model
        bogies = [b for b in m.bodies if b.kind == "bogie"]
        rows, locs = [], []
        if bogies:
            a = self.vehicle.get("bogie.semi_wheelbase_m")
            zp = self.vehicle.get("primary.height_m")
            for b in bogies:
                for end, sgn in (("front_end", 1.0), ("rear_end", -1.0)):
                    rows.append(m.point_jacobian(b.name, (b.x_m + sgn * a, 0.0, zp), "y"))
                    locs.append(f"{b.name}_{end}")
        self._Sb = np.array(rows).reshape(len(rows), m.n_dof)
        self._bogie_locs = tuple(locs)
        rows, locs = [], []
        car = [b for b in m.bodies if b.kind == "carbody"]
        if car:
            c = car[0]
            xs = [b.x_m for b in bogies]
            pos = [
                ("front", max(xs) if xs else 0.0),
                ("centre", 0.0),
                ("rear", min(xs) if xs else 0.0),
            ]
            for name, x in pos:
                rows.append(m.point_jacobian(c.name, (x, 0.0, c.z_m), "y"))
                locs.append(name)
        self._Sc = np.array(rows).reshape(len(rows), m.n_dof)
        self._car_locs = tuple(locs)
