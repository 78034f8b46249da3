"""Semi-active control laws for the secondary lateral MR dampers (seed 000 §6.3).

Sign convention (DESIGN §4): stroke = carbody attachment minus bogie attachment, relative
velocity ``v_rel = v_c - v_b`` = stroke rate; damper force ``F > 0`` resists positive
``v_rel``; the force on the carbody is ``-F``, on the bogie ``+F``. Hence:

* skyhook (ideal damper from the carbody to the sky): force on carbody ``-c_sky v_c`` ->
  ``F_sky = c_sky v_c``;
* groundhook (ideal damper from the bogie to the ground): force on bogie ``-c_g v_b`` ->
  ``F_ground = -c_g v_b``;
* hybrid (seed 000 Eq. 6.6): ``F = alpha F_sky + (1 - alpha) F_ground``, alpha = 0.2 in
  seed 000. Skyhook is alpha = 1, groundhook alpha = 0.

A semi-active damper can only dissipate: a demand is realisable iff ``F v_rel > 0``;
otherwise the minimum current (0 A) is commanded (the dissipativity clip).

Variants:

* ``on_off``: the damper switches between its maximum and minimum damping (I_max or 0 A)
  by the sign of ``F v_rel``; for skyhook this is the sign of ``v_c v_rel``, for groundhook
  of ``-v_b v_rel`` (seed 000 Eq. 6.4-6.5, REFERENCE §4);
* ``continuous``: the clipped demand is turned into a current by the inverse of the
  damper's quasi-static force map (:class:`damper_ctrl.core.mr_damper.ForceCurrentMap`),
  saturated to [0, I_max].

Comparison modes: ``passive_off`` (0 A), ``passive_on`` (1 A, seed 000 §6.5; clipped to
I_max) and ``constant`` (any constant current).
"""

from __future__ import annotations

import math

import numpy as np

from damper_ctrl.core import kernels
from damper_ctrl.core.mr_damper import ForceCurrentMap, ForceCurrentTables, MRDamperParams
from damper_ctrl.core.velocity_estimator import DEFAULT_CUTOFF_HZ, VelocityEstimator
from rig_common.config_files import STRATEGIES as CONTROL_STRATEGIES

STRATEGIES = CONTROL_STRATEGIES  # the names a scenario file accepts too
_ONE_ROW = np.ones(1, dtype=np.bool_)  # a controller alone is a batch of one row
VARIANTS = ("on_off", "continuous")
PASSIVE_ON_CURRENT_A = 1.0  # seed 000 §6.5: "passive-on ... constant applied current 1 A"


class SensorLayout:
    """Maps the RigSensors accelerometer arrays to per-damper absolute accelerations.

    ``bogie_frame_lateral_accel``: 2 entries per bogie ``[front_end, rear_end]``, bogies
    front to rear; the bogie acceleration at a damper is the mean of its bogie's two
    (the secondary lateral dampers sit at the bogie centre). ``carbody_lateral_accel``:
    ``[front (above front bogie centre), centre, rear (above rear bogie centre)]``; damper
    ``j`` is on bogie ``j // dampers_per_bogie`` and uses the carbody sensor above that bogie.
    """

    def __init__(self, n_dampers: int = 4, dampers_per_bogie: int = 2) -> None:
        if n_dampers < 1 or dampers_per_bogie < 1 or n_dampers % dampers_per_bogie:
            raise ValueError(
                f"n_dampers={n_dampers!r}, dampers_per_bogie={dampers_per_bogie!r}: "
                "n_dampers must be a positive multiple of dampers_per_bogie"
            )
        n_bogies = n_dampers // dampers_per_bogie
        if n_bogies not in (1, 2):
            raise ValueError(f"n_dampers={n_dampers!r}: 1 or 2 bogies supported, got {n_bogies}")
        self.n_dampers = n_dampers
        self.n_bogies = n_bogies
        bogie = np.arange(n_dampers) // dampers_per_bogie
        self.bogie_matrix = np.zeros((n_dampers, 2 * n_bogies))
        self.bogie_matrix[np.arange(n_dampers), 2 * bogie] = 0.5
        self.bogie_matrix[np.arange(n_dampers), 2 * bogie + 1] = 0.5
        carbody_index = np.array([0, 2])[bogie]  # front / rear carbody sensor
        self.carbody_matrix = np.zeros((n_dampers, 3))
        self.carbody_matrix[np.arange(n_dampers), carbody_index] = 1.0

    def map(
        self, bogie_frame_lateral_accel: np.ndarray, carbody_lateral_accel: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(carbody_accel, bogie_accel)`` at each damper (m/s^2)."""
        b = np.asarray(bogie_frame_lateral_accel, dtype=float)
        c = np.asarray(carbody_lateral_accel, dtype=float)
        if b.shape != (2 * self.n_bogies,) or c.shape != (3,):
            raise ValueError(
                f"expected bogie_frame_lateral_accel of length {2 * self.n_bogies} and "
                f"carbody_lateral_accel of length 3, got {b.shape} and {c.shape}"
            )
        return self.carbody_matrix @ c, self.bogie_matrix @ b


def damper_absolute_accelerations(
    bogie_frame_lateral_accel: np.ndarray,
    carbody_lateral_accel: np.ndarray,
    n_dampers: int = 4,
) -> tuple[np.ndarray, np.ndarray]:
    """Per-damper ``(carbody_accel, bogie_accel)`` (m/s^2) from the RigSensors arrays."""
    return SensorLayout(n_dampers).map(bogie_frame_lateral_accel, carbody_lateral_accel)


def hybrid_demand(
    v_carbody_m_s: np.ndarray,
    v_bogie_m_s: np.ndarray,
    alpha: float,
    skyhook_damping_ns_per_m: float,
    groundhook_damping_ns_per_m: float,
) -> np.ndarray:
    """Unclipped hybrid force demand ``alpha c_sky v_c - (1 - alpha) c_g v_b`` (N), Eq. 6.6."""
    return alpha * skyhook_damping_ns_per_m * np.asarray(v_carbody_m_s) - (
        1.0 - alpha
    ) * groundhook_damping_ns_per_m * np.asarray(v_bogie_m_s)


def dissipative_clip(force_n: np.ndarray, stroke_rate_m_s: np.ndarray) -> np.ndarray:
    """Zero the demands a semi-active damper cannot produce (``F v_rel <= 0``)."""
    f = np.asarray(force_n, dtype=float)
    return np.where(f * np.asarray(stroke_rate_m_s) > 0.0, f, 0.0)


def _vector(values, shape: tuple[int]) -> np.ndarray:
    a = np.asarray(values, dtype=float)
    if a.shape != shape:
        a = np.broadcast_to(a, shape)
    return np.ascontiguousarray(a)


def _check_number(key: str, value: float, *, low: float = 0.0, high: float = math.inf) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{key}={value!r}: must be a finite number")
    if not (low <= value <= high):
        raise ValueError(f"{key}={value!r}: must lie in [{low}, {high}]")
    return float(value)


class SemiActiveController:
    """Semi-active controller: accelerometers + strokes in, coil current commands out.

    Per update: map sensors to dampers (:class:`SensorLayout`), estimate the absolute
    carbody and bogie velocities (:class:`VelocityEstimator`), form the demand of the
    strategy, apply the dissipativity clip, convert to current (on-off or continuous
    inverse). The estimator runs in every mode so a strategy switch finds it settled.
    """

    def __init__(
        self,
        *,
        strategy: str,
        variant: str = "on_off",
        alpha: float = 0.2,
        skyhook_damping_ns_per_m: float,
        groundhook_damping_ns_per_m: float,
        constant_current_a: float = 0.0,
        max_current_a: float,
        damper: MRDamperParams,
        period_s: float = 1e-3,
        estimator_cutoff_hz: float = DEFAULT_CUTOFF_HZ,
        n_dampers: int = 4,
        passive_on_current_a: float = PASSIVE_ON_CURRENT_A,
    ) -> None:
        self.max_current_a = _check_number("max_current_a", max_current_a, low=1e-12)
        if self.max_current_a > damper.max_current_a + 1e-12:
            raise ValueError(
                f"max_current_a={max_current_a!r}: exceeds the damper's "
                f"{damper.max_current_a} {damper.command_unit} ({damper.name})"
            )
        self.skyhook_damping_ns_per_m = _check_number(
            "skyhook_damping_ns_per_m", skyhook_damping_ns_per_m
        )
        self.groundhook_damping_ns_per_m = _check_number(
            "groundhook_damping_ns_per_m", groundhook_damping_ns_per_m
        )
        self.passive_on_current_a = min(
            _check_number("passive_on_current_a", passive_on_current_a), self.max_current_a
        )
        self.damper = damper
        self.layout = SensorLayout(n_dampers)
        self.n_dampers = n_dampers
        self.estimator = VelocityEstimator(2 * n_dampers, period_s, estimator_cutoff_hz)
        self.force_map = ForceCurrentMap(damper)
        self._tables = self.force_map.kernel_tables()
        self._cap_current = self.max_current_a < damper.max_current_a
        self._strategy = "passive_off"
        self._variant = "on_off"
        self._alpha = 0.2
        self._constant = 0.0
        self.strategy = strategy
        self.variant = variant
        self.alpha = alpha
        self.constant_current_a = constant_current_a
        self.last_demand_n = np.zeros(n_dampers)
        self.rejected_count = 0
        self.last_velocity_carbody_m_s = np.zeros(n_dampers)
        self.last_velocity_bogie_m_s = np.zeros(n_dampers)

    # -- settable while running -------------------------------------------
    @property
    def strategy(self) -> str:
        """One of :data:`STRATEGIES`."""
        return self._strategy

    @strategy.setter
    def strategy(self, value: str) -> None:
        if value not in STRATEGIES:
            raise ValueError(f"strategy={value!r}: must be one of {STRATEGIES}")
        self._strategy = value

    @property
    def variant(self) -> str:
        """One of :data:`VARIANTS`."""
        return self._variant

    @variant.setter
    def variant(self, value: str) -> None:
        if value not in VARIANTS:
            raise ValueError(f"variant={value!r}: must be one of {VARIANTS}")
        self._variant = value

    @property
    def alpha(self) -> float:
        """Hybrid skyhook weight in [0, 1] (seed 000 Eq. 6.6)."""
        return self._alpha

    @alpha.setter
    def alpha(self, value: float) -> None:
        self._alpha = _check_number("alpha", value, low=0.0, high=1.0)

    @property
    def constant_current_a(self) -> float:
        """Current (A) of the ``constant`` mode, in [0, max_current_a]."""
        return self._constant

    @constant_current_a.setter
    def constant_current_a(self, value: float) -> None:
        self._constant = _check_number("constant_current_a", value, high=self.max_current_a)

    # -- the law ----------------------------------------------------------
    def fixed_current_a(self) -> float | None:
        """The current (A) of a fixed-current strategy (passive_off 0 A, passive_on,
        constant), None for the feedback laws (skyhook, groundhook, hybrid)."""
        strategy = self._strategy  # compares, not a dict per call: on the hot path
        if strategy == "passive_off":
            return 0.0
        if strategy == "passive_on":
            return self.passive_on_current_a
        if strategy == "constant":
            return self._constant
        return None

    @property
    def caps_current(self) -> bool:
        """The law's max current is below the damper's: its inverse is capped there."""
        return self._cap_current

    def force_current_tables(self) -> ForceCurrentTables:
        """The force-to-current inverse as the compiled law takes it."""
        return self._tables

    def effective_alpha(self) -> float:
        """Skyhook weight of the active strategy (1 skyhook, 0 groundhook, alpha hybrid)."""
        return {"skyhook": 1.0, "groundhook": 0.0}.get(self._strategy, self._alpha)

    def demand(
        self, v_carbody_m_s: np.ndarray, v_bogie_m_s: np.ndarray, stroke_rate_m_s: np.ndarray
    ) -> np.ndarray:
        """Clipped force demand (N) of the active feedback strategy (0 for passive modes)."""
        if self._strategy not in ("skyhook", "groundhook", "hybrid"):
            return np.zeros(self.n_dampers)
        f = hybrid_demand(
            v_carbody_m_s,
            v_bogie_m_s,
            self.effective_alpha(),
            self.skyhook_damping_ns_per_m,
            self.groundhook_damping_ns_per_m,
        )
        return dissipative_clip(f, stroke_rate_m_s)

    def current_from_velocities(
        self, v_carbody_m_s: np.ndarray, v_bogie_m_s: np.ndarray, stroke_rate_m_s: np.ndarray
    ) -> np.ndarray:
        """Current commands (A) from absolute and relative velocities (no estimator)."""
        n = self.n_dampers
        fixed = self.fixed_current_a()
        if fixed is not None:
            out = np.empty((1, n))
            kernels.fixed_current_rows(_ONE_ROW, np.array([fixed]), out)
            return out[0]
        shape = (n,)
        rate = _vector(stroke_rate_m_s, shape)
        vc = _vector(v_carbody_m_s, shape)
        vb = _vector(v_bogie_m_s, shape)
        f, cur = np.empty(n), np.empty(n)
        # demand (Eq. 6.6), dissipativity clip, then on-off or the continuous inverse (a
        # clipped, zero demand maps to 0 A: the inverse is 0 at or below the 0 A force)
        kernels.hybrid_current(
            vc, vb, rate, self.effective_alpha(), self.skyhook_damping_ns_per_m,
            self.groundhook_damping_ns_per_m, self._variant == "on_off", self.max_current_a,
            self._cap_current, self.max_current_a, *self._tables, f, cur,
        )  # fmt: skip
        self.last_demand_n = f
        return cur

    def update(
        self,
        bogie_frame_lateral_accel: np.ndarray,
        carbody_lateral_accel: np.ndarray,
        damper_stroke_rate: np.ndarray,
    ) -> np.ndarray:
        """One control period: sensors in, current commands (A) out, one per damper.

        Wrong array lengths raise ValueError; a sample with a non-finite value is counted
        in ``rejected_count`` and answered with 0 A (passive-off, fail-safe).
        """
        rate = np.asarray(damper_stroke_rate, dtype=float)
        if rate.shape != (self.n_dampers,):
            raise ValueError(
                f"damper_stroke_rate: expected length {self.n_dampers}, got shape {rate.shape}"
            )
        lay = self.layout
        b = np.asarray(bogie_frame_lateral_accel, dtype=float)
        c = np.asarray(carbody_lateral_accel, dtype=float)
        if b.shape != (2 * lay.n_bogies,) or c.shape != (3,):
            lay.map(b, c)  # raises the ValueError naming the expected lengths
        accel = np.empty(2 * self.n_dampers)  # [carbody at each damper, bogie at each damper]
        finite = kernels.sensor_map_rows(
            b[None], c[None], lay.bogie_matrix, lay.carbody_matrix, accel[None]
        )
        if not (finite and math.isfinite(rate.sum())):
            # a corrupt sample: fail safe (minimum current), keep the estimator untouched
            self.rejected_count += 1
            return np.zeros(self.n_dampers)
        v = self.estimator.update(accel)
        n = self.n_dampers
        self.last_velocity_carbody_m_s = v[:n]
        self.last_velocity_bogie_m_s = v[n:]
        return self.current_from_velocities(v[:n], v[n:], rate)

    def reset(self) -> None:
        """Zero the estimator state."""
        self.estimator.reset()
        self.last_demand_n = np.zeros(self.n_dampers)
