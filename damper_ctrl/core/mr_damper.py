"""Magnetorheological (MR) damper force models, parameter loading and harmonic tests.

Two phenomenological models, both with a Bouc-Wen evolutionary variable ``z``:

* ``spencer1997`` -- the modified Bouc-Wen model of Spencer, Dyke, Sain & Carlson,
  "Phenomenological model for magnetorheological dampers", J. Eng. Mech. 123(3), 1997
  (REFERENCE.md §4). Its command is the coil *voltage* ``v`` (0-2.25 V), filtered by
  ``du/dt = -eta (u - v)``. In this package the generic "current" argument of the
  bank carries that voltage for this model: ``MRDamperParams.max_current_a`` holds
  the maximum command (2.25, in V) and ``command_unit`` says ``"V"``.
* ``large_scale`` -- the large-scale model of seed 000 Eq. 6.1-6.3 (after Yang et al.):
  ``dz/dt = -gamma |xd| z |z|^(n-1) - beta xd |z|^n + A xd``,
  ``F = alpha(I) z + c0(xd, I) xd + k0 (x - x0) + m0 xdd + f0``,
  ``c0(xd, I) = a1(I) exp(-(a2(I) |xd|)^p)`` (shear thinning), command = coil current (A).

Sign convention (DESIGN §4): stroke = carbody attachment minus bogie attachment,
force ``F > 0`` resists a positive stroke rate (a passive damper gives ``F = c * rate``).
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from damper_ctrl.core import kernels
from rig_common.config_errors import load_yaml
from rig_common.config_files import MR_DAMPER_MODELS, mr_damper_file
from rig_common.config_schema import validate_config
from rig_common.resources import resolve_config

MODELS = MR_DAMPER_MODELS

# ---------------------------------------------------------------------------
# parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SpencerCoefficients:
    """Modified Bouc-Wen coefficients, Spencer et al. (1997); SI units, voltage in V."""

    c0a_ns_per_m: float
    c0b_ns_per_m_v: float
    k0_n_per_m: float
    c1a_ns_per_m: float
    c1b_ns_per_m_v: float
    k1_n_per_m: float
    x0_m: float
    alpha_a_n_per_m: float
    alpha_b_n_per_m_v: float
    gamma_per_m2: float
    beta_per_m2: float
    A: float
    n: float
    eta_per_s: float


@dataclass(frozen=True)
class LargeScaleCoefficients:
    """Seed 000 Eq. 6.1-6.3 coefficients. Tuples are polynomials in current (A), ascending."""

    alpha_n: tuple[float, ...]
    a1_ns_per_m: tuple[float, ...]
    a2_s_per_m: tuple[float, ...]
    p: float
    k0_n_per_m: float
    x0_m: float
    m0_kg: float
    f0_n: float
    gamma: float
    beta: float
    A: float
    n: float


@dataclass(frozen=True)
class DriverSettings:
    """Current-driver settings stored with a damper set (see ``CurrentDriver.from_damper``)."""

    time_constant_s: float
    slew_rate_a_per_s: float
    watchdog_timeout_s: float


@dataclass(frozen=True)
class MRDamperParams:
    """A validated MR damper parameter set (see :func:`load_damper`)."""

    name: str
    model: str
    max_current_a: float
    command_unit: str
    max_stroke_rate_m_s: float
    coefficients: SpencerCoefficients | LargeScaleCoefficients
    source: str = ""
    default_substeps: int = 20
    driver: DriverSettings | None = None
    notes: dict[str, Any] = field(default_factory=dict, compare=False)

    @property
    def z_max(self) -> float:
        """Bouc-Wen saturation value ``(A / (beta + gamma))^(1/n)`` of ``z``."""
        c = self.coefficients
        g = c.gamma_per_m2 if isinstance(c, SpencerCoefficients) else c.gamma
        b = c.beta_per_m2 if isinstance(c, SpencerCoefficients) else c.beta
        return float((c.A / (g + b)) ** (1.0 / c.n))


def _poly(coeffs: tuple[float, ...], x: np.ndarray | float) -> np.ndarray | float:
    """Horner evaluation of an ascending-power polynomial."""
    acc = 0.0 * x + coeffs[-1]
    for c in reversed(coeffs[:-1]):
        acc = acc * x + c
    return acc


def large_scale_yield(params: MRDamperParams, current_a: float) -> tuple[float, float]:
    """(yield force alpha(I) z_max in N, pre-yield stiffness alpha(I) A in N/m) of a
    large-scale set (seed 000 Eq. 6.1-6.2): the slope of alpha z at z = 0 is alpha A."""
    c = params.coefficients
    if not isinstance(c, LargeScaleCoefficients):
        raise ValueError(f"{params.name}: yield force is defined for model large_scale")
    alpha = float(_poly(c.alpha_n, current_a))
    return alpha * params.z_max, alpha * c.A


def params_from_dict(data: dict[str, Any], where: str = "<dict>") -> MRDamperParams:
    """:class:`MRDamperParams` from a parsed YAML mapping, validated by the schema
    (rig_common.config_files.mr_damper_file); ConfigError naming ``where``, key, value, rule."""
    section = validate_config(mr_damper_file(data), data, where)
    values = section.parameters.model_dump()
    coefficients: SpencerCoefficients | LargeScaleCoefficients
    if section.model == "spencer1997":
        coefficients = SpencerCoefficients(**values)
    else:
        polynomials = {
            key: tuple(values.pop(key)) for key in ("alpha_n", "a1_ns_per_m", "a2_s_per_m")
        }
        coefficients = LargeScaleCoefficients(**values, **polynomials)
    driver = section.driver
    return MRDamperParams(
        name=section.name or Path(where).stem,
        model=section.model,
        max_current_a=section.command.max,
        command_unit=section.command.unit,
        max_stroke_rate_m_s=section.max_stroke_rate_m_s,
        coefficients=coefficients,
        source=where,
        default_substeps=section.default_substeps,
        driver=None if driver is None else DriverSettings(**driver.model_dump()),
        notes=dict(section.notes),
    )


def load_damper(name_or_path: str) -> MRDamperParams:
    """Load and validate an MR damper set by name (``config/dampers/<name>.yaml``) or path."""

    path = resolve_config("dampers", name_or_path)
    st = os.stat(path)
    key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
    cached = _LOADED.get(key)
    if cached is not None:  # same file, unchanged: the same (frozen) validated set
        return cached

    data = load_yaml(path, "damper")
    params = params_from_dict(data, where=str(path))
    if len(_LOADED) > 64:
        _LOADED.clear()
    _LOADED[key] = params
    return params


# validated damper sets by (file, modification time, size): building a direct run loads the
# same file three times (rig fail-safe, controller inverse, driver), and the validation
# grids cost more than the rest of the load
_LOADED: dict[tuple[str, int, int], MRDamperParams] = {}


# ---------------------------------------------------------------------------
# time integration
# ---------------------------------------------------------------------------


class MRDamperBank:
    """``n_dampers`` identical MR dampers, each with its own internal state.

    Integration (for an external loop that hands over stroke and stroke rate once per
    control period): the period is split into ``substeps`` equal sub-steps; stroke and
    stroke rate are interpolated linearly between the previous call's values and this
    call's; the command is held (zero-order hold). Each sub-step is linearly implicit
    (Rosenbrock-Euler-like) in the Bouc-Wen variable: the hysteretic decay term
    ``(gamma |w| |z|^(n-1) + beta w |z|^(n-1) sgn z) z`` and, for Spencer, the internal
    coupling ``A alpha z / (c0 + c1)`` are taken at the new time, which keeps the step
    stable for any sub-step (both terms are non-negative rates when gamma >= |beta|).
    ``|z| <= z_max``, an invariant of the exact ODE, is enforced after each sub-step.
    The Spencer voltage filter ``du/dt = -eta (u - v)`` is integrated exactly.
    """

    def __init__(
        self,
        params: MRDamperParams,
        n_dampers: int,
        control_period_s: float = 1e-3,
        substeps: int | None = None,
    ) -> None:
        if n_dampers < 1:
            raise ValueError(f"n_dampers={n_dampers!r}: must be >= 1")
        if not (control_period_s > 0 and math.isfinite(control_period_s)):
            raise ValueError(f"control_period_s={control_period_s!r}: must be > 0")
        m = params.default_substeps if substeps is None else substeps
        if isinstance(m, bool) or not isinstance(m, int) or m < 1:
            raise ValueError(f"substeps={substeps!r}: must be an integer >= 1")
        self.params = params
        self.n_dampers = int(n_dampers)
        self.control_period_s = float(control_period_s)
        self.substeps = int(m)
        self._h = self.control_period_s / self.substeps
        c = params.coefficients
        ks = np.arange(1, self.substeps + 1, dtype=float)[:, None]
        self._frac = ks / self.substeps
        if isinstance(c, SpencerCoefficients):
            self._spencer = True
            self._eh_pow = np.exp(-c.eta_per_s * self._h * ks)
        else:
            self._spencer = False
        self._n2 = float(params.coefficients.n) == 2.0
        self._z_max = params.z_max
        self._pack()
        self.reset()

    def _pack(self) -> None:
        """Coefficients as flat float64 vectors for the compiled kernels
        (damper_ctrl.core.kernels)."""
        c = self.params.coefficients
        self._imax = float(self.params.max_current_a)
        if self._spencer:
            self._cp = np.array(
                [self._h, c.A, c.gamma_per_m2, c.beta_per_m2, c.n, self._z_max,
                 c.alpha_a_n_per_m, c.alpha_b_n_per_m_v, c.c0a_ns_per_m, c.c0b_ns_per_m_v,
                 c.c1a_ns_per_m, c.c1b_ns_per_m_v, c.k0_n_per_m, c.k1_n_per_m, c.x0_m],
                dtype=float,
            )  # fmt: skip
            self._eh_flat = np.ascontiguousarray(self._eh_pow[:, 0])
        else:
            self._cp = np.array(
                [self._h, c.A, c.gamma, c.beta, c.n, self._z_max, c.p, c.k0_n_per_m, c.x0_m,
                 c.m0_kg, c.f0_n, 1.0 / self.control_period_s],
                dtype=float,
            )  # fmt: skip
            self._alpha_c = np.array(c.alpha_n, dtype=float)
            self._a1_c = np.array(c.a1_ns_per_m, dtype=float)
            self._a2_c = np.array(c.a2_s_per_m, dtype=float)

    def reset(self) -> None:
        """Zero the internal state (z, internal displacement, filtered voltage, history)."""
        n = self.n_dampers
        self.z = np.zeros(n)
        self.y = np.zeros(n)  # Spencer internal displacement (m)
        self.u = np.zeros(n)  # Spencer filtered voltage (V)
        self._x_prev = np.zeros(n)  # the previous call's kinematics (interpolation start)
        self._v_prev = np.zeros(n)
        self._first_call = np.array([True])  # the first call starts at the present ones
        self.force_n = np.zeros(n)

    def step(
        self,
        stroke_m: np.ndarray,
        stroke_rate_m_s: np.ndarray,
        coil_current_a: np.ndarray,
    ) -> np.ndarray:
        """Advance the internal state over one control period ending at these kinematics
        (linearly interpolated from the previous call's); return the force (N) at the end.

        ``coil_current_a`` is the coil current in A (large_scale) or the command voltage in
        V (spencer1997), held over the period; it is clipped to [0, max_current_a].
        """
        x1 = np.asarray(stroke_m, dtype=float)
        v1 = np.asarray(stroke_rate_m_s, dtype=float)
        cmd = np.asarray(coil_current_a, dtype=float)
        n = self.n_dampers
        if x1.shape != (n,) or v1.shape != (n,) or cmd.shape != (n,):
            raise ValueError(
                f"step: expected arrays of shape ({n},), got stroke {x1.shape}, "
                f"rate {v1.shape}, current {cmd.shape}"
            )
        if not kernels.all_finite3(x1, v1, cmd):
            raise ValueError("step: non-finite stroke, stroke rate or current")
        if self._first_call[0]:  # (the check here keeps the dispatch off the hot path)
            kernels.start_interpolation(self._first_call, self._x_prev, self._v_prev, x1, v1)
        # fresh state arrays each call (callers may hold the previous ones)
        z = self.z.copy()
        force = np.empty(n)
        if self._spencer:
            y, u = self.y.copy(), self.u.copy()
            kernels.spencer_period(
                z, y, u, self._x_prev, self._v_prev, x1, v1, cmd, self._imax, self.substeps,
                self._cp, self._eh_flat, force,
            )  # fmt: skip
            self.y, self.u = y, u
        else:
            kernels.large_scale_period(
                z, self._x_prev, self._v_prev, x1, v1, cmd, self._imax, self.substeps, self._cp,
                self._alpha_c, self._a1_c, self._a2_c, force,
            )  # fmt: skip
        self.z = z
        self.force_n = force
        return force.copy()

    # ---------------------------------------------------------------------------
    # quasi-static map and its inverse (for the controller)
    # ---------------------------------------------------------------------------

    def kernel_parameters(self) -> DamperKernelParameters:
        """The bank's parameters as the compiled period kernels take them."""
        unused = np.zeros(1)
        if self._spencer:
            return DamperKernelParameters(
                self._cp, unused, unused, unused, self._eh_flat, self._imax, self.substeps, True
            )
        return DamperKernelParameters(
            self._cp, self._alpha_c, self._a1_c, self._a2_c, unused, self._imax, self.substeps,
            False,
        )  # fmt: skip

    def kernel_state(self) -> DamperKernelState:
        """The live internal state (views: writing them sets the state)."""
        return DamperKernelState(
            self.z, self.y, self.u, self._x_prev, self._v_prev, self._first_call
        )

    def set_kernel_state(
        self, z: np.ndarray, y: np.ndarray, u: np.ndarray, x_prev: np.ndarray, v_prev: np.ndarray
    ) -> None:
        """Take the state a compiled loop reached after one call or more (copies)."""
        self.z, self.y, self.u = z.copy(), y.copy(), u.copy()
        self._x_prev, self._v_prev = x_prev.copy(), v_prev.copy()
        self._first_call = np.array([False])


class DamperKernelParameters(NamedTuple):
    """An MR damper bank as damper_ctrl.core.kernels' period functions take it."""

    coefficients: np.ndarray  # flat model coefficients, sub-step first (MRDamperBank._pack)
    alpha_n: np.ndarray  # large-scale model's yield polynomial (unused for Spencer)
    a1_ns_per_m: np.ndarray
    a2_s_per_m: np.ndarray
    voltage_filter: np.ndarray  # Spencer's exp(-eta h k), k = 1..substeps (else unused)
    max_current_a: float
    substeps: int
    spencer: bool


class DamperKernelState(NamedTuple):
    """An MR damper bank's internal state, one entry per damper."""

    z: np.ndarray  # Bouc-Wen variable
    y: np.ndarray  # Spencer internal displacement (m)
    u: np.ndarray  # Spencer filtered voltage (V)
    previous_stroke_m: np.ndarray
    previous_stroke_rate_m_s: np.ndarray
    first_call: np.ndarray  # (1,) bool: the next call starts the interpolation afresh


def off_state_bank(damper: str, n_dampers: int, control_period_s: float) -> MRDamperBank:
    """The dampers with their coils off (0 A): the force law rig_sim applies while its
    driver is silent (rig_sim.core.rig_station.OffStateFactory, docs/hil.md fail-safes)."""
    return MRDamperBank(load_damper(damper), n_dampers, control_period_s)


def quasi_static_force(
    params: MRDamperParams, stroke_rate_m_s: np.ndarray | float, current_a: np.ndarray | float
) -> np.ndarray:
    """Post-yield quasi-static force magnitude (N) at ``|stroke rate|`` and command.

    large_scale (seed 000 Eq. 6.2-6.3 with z saturated at z_max, k0/m0/f0 terms dropped):
    ``alpha(I) z_max + a1(I) exp(-(a2(I) v)^p) v``.
    spencer1997 (steady sliding, accumulator terms dropped): the internal velocity is
    ``min(v, (alpha z_max + c0 v)/(c0 + c1))`` and ``F = c1 * that`` (rigid pre-yield
    branch ``c1 v`` below ``v* = alpha z_max / c1``).
    Both are non-decreasing in the command and in the rate (validated on load).
    """
    v = np.abs(np.asarray(stroke_rate_m_s, dtype=float))
    i = np.clip(np.asarray(current_a, dtype=float), 0.0, params.max_current_a)
    c = params.coefficients
    zm = params.z_max
    if isinstance(c, SpencerCoefficients):
        alpha = c.alpha_a_n_per_m + c.alpha_b_n_per_m_v * i
        c0 = c.c0a_ns_per_m + c.c0b_ns_per_m_v * i
        c1 = c.c1a_ns_per_m + c.c1b_ns_per_m_v * i
        return c1 * np.minimum(v, (alpha * zm + c0 * v) / (c0 + c1))
    a1 = _poly(c.a1_ns_per_m, i)
    a2 = _poly(c.a2_s_per_m, i)
    return _poly(c.alpha_n, i) * zm + a1 * np.exp(-((a2 * v) ** c.p)) * v


class ForceCurrentMap:
    """Tabulated quasi-static force map ``|F|(|v|, I)`` and its fast monotone inverse.

    Built once from :func:`quasi_static_force` on a uniform grid of rates
    ``[0, max_stroke_rate_m_s]``. The inverse is tabulated directly: for each grid rate,
    the current at ``n_force`` forces spread uniformly between the 0-command force and the
    full-command force (exact inversion of a fine, strictly increasing row). At run time
    it is a bilinear look-up in (rate, normalised force): monotone in the force, about
    30 array operations for all dampers together. Rates beyond the grid use the last row
    (the force there is a lower bound, so the current is conservative).
    """

    def __init__(
        self,
        params: MRDamperParams,
        n_rate: int = 101,
        n_current: int = 61,
        n_force: int = 101,
    ) -> None:
        self.params = params
        # the tables depend on the (frozen) parameters and grid only: built once per process
        self.__dict__.update(_force_map_tables(params, n_rate, n_current, n_force))

    def force(self, rate_m_s: np.ndarray, current_a: np.ndarray) -> np.ndarray:
        """Bilinear table look-up of ``|F|`` (N); arrays of equal length."""
        _, iv, t = self._rate_index(np.asarray(rate_m_s, dtype=float))
        row = self.table[iv] * (1.0 - t)[:, None] + self.table[iv + 1] * t[:, None]
        i = np.clip(np.asarray(current_a, dtype=float), 0.0, self.params.max_current_a)
        fi = np.minimum(i / self._di, row.shape[1] - 1 - 1e-9)
        ii = fi.astype(np.intp)
        s = fi - ii
        idx = np.arange(row.shape[0])
        return row[idx, ii] * (1.0 - s) + row[idx, ii + 1] * s

    def _rate_index(self, rate: np.ndarray):
        fv = np.minimum(np.abs(rate) * self._inv_dv, self._nv - 1 - 1e-9)
        iv = fv.astype(np.intp)
        return fv, iv, fv - iv

    def current_for_force(self, force_n: np.ndarray, rate_m_s: np.ndarray) -> np.ndarray:
        """Command (A, or V for Spencer) whose quasi-static force at ``|rate|`` is ``|force|``.

        Vectorised over dampers; monotone non-decreasing in ``|force|``; 0 at or below the
        0-command force, ``max_current_a`` at or above the full-command force.
        """
        f, r = np.broadcast_arrays(np.asarray(force_n, dtype=float),
                                   np.asarray(rate_m_s, dtype=float))  # fmt: skip
        shape = f.shape
        f = np.ascontiguousarray(f).reshape(-1)
        r = np.ascontiguousarray(r).reshape(-1)
        out = np.empty(f.size)
        kernels.current_for_force(f, r, *self.kernel_tables(), out)
        return out.reshape(shape)

    def kernel_tables(self) -> ForceCurrentTables:
        """The inverse tables in the argument order of kernels.current_for_force."""
        return ForceCurrentTables(self._inv_dv, self._nv, self._f_lo, self._d_lo, self._span,
                                  self._d_span, self._nf, self._inv_flat, self._inv_dj)  # fmt: skip


class ForceCurrentTables(NamedTuple):
    """A damper's force-to-current inverse (ForceCurrentMap) as kernels.current_for_one
    takes it: per stroke-rate row, the force range at 0 A .. I_max and, over that range,
    the current at n_forces equal force levels (one padding row at the end)."""

    inverse_rate_step_s_per_m: float
    n_rates: int
    force_at_zero_current_n: np.ndarray  # per rate row
    force_at_zero_current_step_n: np.ndarray  # to the next row
    force_span_n: np.ndarray  # force at I_max minus force at 0 A, per rate row
    force_span_step_n: np.ndarray
    n_forces: int
    current_a: np.ndarray  # (n_rates + 1) x n_forces, flattened
    current_step_a: np.ndarray  # to the next force level, flattened


# ---------------------------------------------------------------------------
# harmonic tests
# ---------------------------------------------------------------------------


@dataclass
class HarmonicLoops:
    """Last-cycle records of a harmonic test, one force row per command level."""

    time_s: np.ndarray
    stroke_m: np.ndarray
    stroke_rate_m_s: np.ndarray
    force_n: np.ndarray  # shape (n_levels, n_samples)
    currents: np.ndarray
    amplitude_m: float
    frequency_hz: float

    @property
    def peak_force_n(self) -> np.ndarray:
        """Largest |F| over the cycle per level (N)."""
        return np.max(np.abs(self.force_n), axis=1)

    @property
    def energy_per_cycle_j(self) -> np.ndarray:
        """Energy dissipated per cycle, the loop area ``closed integral F dx`` (J)."""
        f = self.force_n
        x = self.stroke_m
        return np.sum(0.5 * (f[:, 1:] + f[:, :-1]) * np.diff(x)[None, :], axis=1)


def harmonic_loops(
    params: MRDamperParams,
    amplitude_m: float,
    frequency_hz: float,
    currents: Sequence[float] | float,
    *,
    cycles: int = 3,
    samples_per_cycle: int | None = None,
    substeps: int | None = None,
) -> HarmonicLoops:
    """Drive ``x = X sin(2 pi f t)`` at constant command(s); keep the last cycle.

    The loop period is 1 ms or shorter (at least 400 samples per cycle), so the bank is
    called exactly as the rig calls it. All command levels run in one vectorised bank.
    """
    if not (amplitude_m > 0 and frequency_hz > 0):
        raise ValueError(f"amplitude_m={amplitude_m!r}, frequency_hz={frequency_hz!r}: must be > 0")
    levels = np.atleast_1d(np.asarray(currents, dtype=float))
    if samples_per_cycle is None:
        samples_per_cycle = max(400, int(math.ceil(1.0 / (frequency_hz * 1e-3))))
    dt = 1.0 / (frequency_hz * samples_per_cycle)
    bank = MRDamperBank(params, levels.size, control_period_s=dt, substeps=substeps)
    w = 2.0 * math.pi * frequency_hz
    n_total = cycles * samples_per_cycle
    keep_from = (cycles - 1) * samples_per_cycle
    t_all = np.arange(n_total + 1) * dt
    forces = np.empty((levels.size, samples_per_cycle + 1))
    for k, t in enumerate(t_all):
        x = amplitude_m * math.sin(w * t)
        v = amplitude_m * w * math.cos(w * t)
        f = bank.step(np.full(levels.size, x), np.full(levels.size, v), levels)
        if k >= keep_from:
            forces[:, k - keep_from] = f
    tt = t_all[keep_from:]
    return HarmonicLoops(
        time_s=tt,
        stroke_m=amplitude_m * np.sin(w * tt),
        stroke_rate_m_s=amplitude_m * w * np.cos(w * tt),
        force_n=forces,
        currents=levels,
        amplitude_m=float(amplitude_m),
        frequency_hz=float(frequency_hz),
    )


def equivalent_viscous_damping(
    params: MRDamperParams, current_a: float, amplitude_m: float, frequency_hz: float
) -> float:
    """Energy-equivalent viscous coefficient ``c_eq = E / (pi omega X^2)`` (N s/m).

    ``E`` is the energy dissipated per cycle of a harmonic test at constant command; use it
    for linear stability analysis with a constant current (equivalent linearisation).
    """
    loops = harmonic_loops(params, amplitude_m, frequency_hz, [current_a])
    w = 2.0 * math.pi * frequency_hz
    return float(loops.energy_per_cycle_j[0] / (math.pi * w * amplitude_m**2))


@functools.lru_cache(maxsize=32)
def _force_map_tables(params: MRDamperParams, n_rate: int, n_current: int, n_force: int) -> dict:
    """The arrays of a :class:`ForceCurrentMap`, shared by maps of equal parameters (no one
    writes to them)."""
    t: dict = {}
    imax = params.max_current_a
    t["rate_grid"] = np.linspace(0.0, params.max_stroke_rate_m_s, n_rate)
    t["current_grid"] = np.linspace(0.0, imax, n_current)
    table = quasi_static_force(params, t["rate_grid"][:, None], t["current_grid"][None, :])
    eps = 1e-9 * (1.0 + np.abs(table).max()) * np.arange(n_current)[None, :]
    t["table"] = np.maximum.accumulate(table, axis=1) + eps
    t["_dv"] = t["rate_grid"][1] - t["rate_grid"][0]
    t["_inv_dv"] = 1.0 / t["_dv"]
    t["_di"] = t["current_grid"][1] - t["current_grid"][0]
    t["_nv"] = n_rate
    # direct inverse table on a fine current grid
    fine_i = np.linspace(0.0, imax, 8 * (n_current - 1) + 1)
    fine = quasi_static_force(params, t["rate_grid"][:, None], fine_i[None, :])
    fine = np.maximum.accumulate(fine, axis=1) + 1e-9 * (1.0 + fine.max()) * np.linspace(
        0.0, 1.0, fine_i.size
    )
    f_lo, f_hi = fine[:, 0], fine[:, -1]
    span = f_hi - f_lo
    levels = np.linspace(0.0, 1.0, n_force)
    inv = np.empty((n_rate, n_force))
    for r in range(n_rate):
        inv[r] = np.interp(f_lo[r] + span[r] * levels, fine[r], fine_i)
    inv[:, 0], inv[:, -1] = 0.0, imax
    t["inverse_table"] = inv
    t["_nf"] = n_force
    pad = np.append  # one extra row so that index iv + 1 is always valid
    t["_f_lo"] = pad(f_lo, f_lo[-1])
    t["_d_lo"] = np.diff(t["_f_lo"], append=0.0)
    t["_span"] = pad(span, span[-1])
    t["_d_span"] = np.diff(t["_span"], append=0.0)
    inv_p = np.vstack([inv, inv[-1:]])
    t["_inv_flat"] = inv_p.reshape(-1)
    t["_inv_dj"] = np.diff(inv_p, axis=1, append=inv_p[:, -1:]).reshape(-1)
    return t
