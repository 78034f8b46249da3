"""Hydraulic yaw dampers as nonlinear Maxwell elements, and their harmonic test (seed 002 §3).

Model (seed 002 §3.2, Fig. 6a): a series spring ``F = S(s)`` in series with a dashpot
``F = D(v_d)``; the stroke is ``x = s + x_d`` and both carry the same force. ``S`` and ``D``
are odd, strictly increasing, piecewise-linear curves given by points in the first quadrant
plus a final slope (seed 002 uses ten points per curve). Two sets ship in config/dampers/:

* ``yaw_maxwell_reference`` -- linear spring + bilinear blow-off dashpot (REFERENCE §4:
  k_s 10 MN/m, 300 kN s/m up to 0.01 m/s = 3 kN blow-off, then 20 kN s/m);
* ``yaw_fss`` -- a frequency-selective-stiffness variant: stiffening series spring (soft
  below ~1 kN, stiff above) with a higher blow-off, so the dynamic stiffness is low at
  low frequency (small force) and high at high frequency, as seed 002 Fig. 5b reports.

Integration: trapezoidal rule (second order, A-stable) on the spring deflection ``s``,
``s+ + (h/2) D^-1(S(s+)) = s + dx - (h/2) v_d``, with ``v_d`` the dashpot rate of the
previous step; the left side is piecewise linear and increasing in ``s+``, with breakpoints
independent of ``h``, so each step is solved exactly by a table look-up (vectorised over
dampers; each channel may have its own ``h``).

Harmonic test (seed 002 Eq. 11-12): ``K = (F_reb + F_com)/(2 d0) sqrt(1 + tan^2 phi)``,
``C = K / (omega tan phi)``, with ``phi`` the phase of the force's fundamental relative to
the displacement. For a linear Maxwell element these return exactly ``k_s`` and ``c``:
the dynamic stiffness and damping are the series-equivalent Maxwell parameters.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.config_errors import load_yaml
from rig_common.config_files import YawDamperFile
from rig_common.config_schema import validate_config
from rig_common.resources import resolve_config


@dataclass(frozen=True)
class MaxwellYawDamperParams:
    """Nonlinear Maxwell yaw damper: first-quadrant points + final slopes (SI)."""

    name: str
    spring_deflection_m: tuple[float, ...]
    spring_force_n: tuple[float, ...]
    spring_final_stiffness_n_per_m: float
    dashpot_rate_m_s: tuple[float, ...]
    dashpot_force_n: tuple[float, ...]
    dashpot_final_damping_ns_per_m: float
    arm_m: float = 1.35
    source: str = ""

    def spring_force(self, deflection_m: np.ndarray | float) -> np.ndarray:
        """Series spring force ``S(s)`` (N)."""
        return _odd_eval(
            self.spring_deflection_m,
            self.spring_force_n,
            self.spring_final_stiffness_n_per_m,
            deflection_m,
        )

    def dashpot_force(self, rate_m_s: np.ndarray | float) -> np.ndarray:
        """Dashpot force ``D(v)`` (N)."""
        return _odd_eval(
            self.dashpot_rate_m_s,
            self.dashpot_force_n,
            self.dashpot_final_damping_ns_per_m,
            rate_m_s,
        )

    @property
    def initial_stiffness_n_per_m(self) -> float:
        """Slope of the spring curve at the origin (N/m)."""
        return self.spring_force_n[1] / self.spring_deflection_m[1]

    @property
    def initial_damping_ns_per_m(self) -> float:
        """Slope of the dashpot curve at the origin (N s/m)."""
        return self.dashpot_force_n[1] / self.dashpot_rate_m_s[1]


def _pos_eval(xp: Sequence[float], fp: Sequence[float], slope: float, x: np.ndarray) -> np.ndarray:
    """Piecewise-linear curve for x >= 0 with linear extension beyond the last point."""
    xp_a = np.asarray(xp)
    fp_a = np.asarray(fp)
    out = np.interp(x, xp_a, fp_a)
    return np.where(x > xp_a[-1], fp_a[-1] + slope * (x - xp_a[-1]), out)


def _odd_eval(xp, fp, slope, x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    return np.sign(x) * _pos_eval(xp, fp, slope, np.abs(x))


def maxwell_bilinear(
    series_stiffness_n_per_m: float,
    damping_ns_per_m: float,
    blowoff_rate_m_s: float,
    blowoff_damping_ns_per_m: float,
    *,
    name: str = "maxwell_bilinear",
    arm_m: float = 1.35,
) -> MaxwellYawDamperParams:
    """Linear spring in series with a bilinear blow-off dashpot (seed 002 §3.2)."""
    return validate_yaw_params(
        MaxwellYawDamperParams(
            name=name,
            spring_deflection_m=(0.0, 1e-3),
            spring_force_n=(0.0, series_stiffness_n_per_m * 1e-3),
            spring_final_stiffness_n_per_m=series_stiffness_n_per_m,
            dashpot_rate_m_s=(0.0, blowoff_rate_m_s),
            dashpot_force_n=(0.0, damping_ns_per_m * blowoff_rate_m_s),
            dashpot_final_damping_ns_per_m=blowoff_damping_ns_per_m,
            arm_m=arm_m,
        )
    )


def validate_yaw_params(p: MaxwellYawDamperParams, where: str = "") -> MaxwellYawDamperParams:
    """``p`` checked by the yaw-damper schema (rig_common.config_files.YawDamperFile:
    curves start at 0 and strictly increase, final slopes and arm positive); ConfigError."""
    validate_config(YawDamperFile, _as_file(p), where or p.name)
    return p


def _as_file(p: MaxwellYawDamperParams) -> dict[str, Any]:
    return {
        "model": "maxwell",
        "spring": {
            "deflection_m": list(p.spring_deflection_m),
            "force_n": list(p.spring_force_n),
            "final_stiffness_n_per_m": p.spring_final_stiffness_n_per_m,
        },
        "dashpot": {
            "rate_m_s": list(p.dashpot_rate_m_s),
            "force_n": list(p.dashpot_force_n),
            "final_damping_ns_per_m": p.dashpot_final_damping_ns_per_m,
        },
        "arm_m": p.arm_m,
    }


def load_yaw_damper(name_or_path: str) -> MaxwellYawDamperParams:
    """Load a ``model: maxwell`` yaw damper set from config/dampers (name or path)."""
    path = resolve_config("dampers", name_or_path)
    section = validate_config(YawDamperFile, load_yaml(path, "yaw damper"), path)
    spring, dashpot = section.spring, section.dashpot
    return MaxwellYawDamperParams(
        name=section.name or Path(path).stem,
        spring_deflection_m=tuple(spring.deflection_m),
        spring_force_n=tuple(spring.force_n),
        spring_final_stiffness_n_per_m=spring.final_stiffness_n_per_m,
        dashpot_rate_m_s=tuple(dashpot.rate_m_s),
        dashpot_force_n=tuple(dashpot.force_n),
        dashpot_final_damping_ns_per_m=dashpot.final_damping_ns_per_m,
        arm_m=section.arm_m,
        source=str(path),
    )


class MaxwellDamperBank:
    """``n`` nonlinear Maxwell dampers stepped by stroke increments (trapezoidal rule)."""

    def __init__(self, params: MaxwellYawDamperParams, n_dampers: int = 1) -> None:
        self.params = params
        self.n_dampers = int(n_dampers)
        # breakpoints of g(s) = s + h D^-1(S(s)) for s >= 0 (independent of h)
        s_from_d = _pos_eval(
            params.spring_force_n,
            params.spring_deflection_m,
            1.0 / params.spring_final_stiffness_n_per_m,
            np.asarray(params.dashpot_force_n),
        )
        s_k = np.unique(np.concatenate((params.spring_deflection_m, s_from_d)))
        self._s_k = s_k
        self._vd_k = self._dashpot_rate(params.spring_force(s_k))
        self._final_ratio = (
            params.spring_final_stiffness_n_per_m / params.dashpot_final_damping_ns_per_m
        )
        self.reset()

    def _dashpot_rate(self, force_n: np.ndarray) -> np.ndarray:
        p = self.params
        f = np.asarray(force_n, dtype=float)
        return np.sign(f) * _pos_eval(
            p.dashpot_force_n, p.dashpot_rate_m_s, 1.0 / p.dashpot_final_damping_ns_per_m, np.abs(f)
        )

    def reset(self) -> None:
        """Zero the spring deflection and the stroke history."""
        self.deflection_m = np.zeros(self.n_dampers)
        self.dashpot_rate_m_s = np.zeros(self.n_dampers)
        self._x_prev: np.ndarray | None = None

    def step_increment(self, dx_m: np.ndarray, h_s: np.ndarray | float) -> np.ndarray:
        """Advance by stroke increments ``dx`` over ``h`` (s); return the force (N)."""
        h = 0.5 * np.broadcast_to(np.asarray(h_s, dtype=float), (self.n_dampers,))
        R = self.deflection_m + np.asarray(dx_m, dtype=float) - h * self.dashpot_rate_m_s
        r = np.abs(R)
        g_k = self._s_k[None, :] + h[:, None] * self._vd_k[None, :]  # (n, K), increasing
        K = g_k.shape[1]
        j = np.count_nonzero(g_k <= r[:, None], axis=1)  # segment: g_k[j-1] <= r < g_k[j]
        idx = np.arange(self.n_dampers)
        last = j >= K
        jc = np.clip(j, 1, K - 1)
        g0, g1 = g_k[idx, jc - 1], g_k[idx, jc]
        s0, s1 = self._s_k[jc - 1], self._s_k[jc]
        s_in = s0 + (r - g0) * (s1 - s0) / (g1 - g0)
        s_out = self._s_k[-1] + (r - g_k[:, -1]) / (1.0 + h * self._final_ratio)
        s = np.sign(R) * np.where(last, s_out, s_in)
        self.dashpot_rate_m_s = (R - s) / h
        self.deflection_m = s
        return self.params.spring_force(s)

    def step(self, stroke_m: np.ndarray, period_s: float = 1e-3, substeps: int = 4) -> np.ndarray:
        """One control period ending at ``stroke_m`` (linear in between); force (N)."""
        x1 = np.asarray(stroke_m, dtype=float)
        if self._x_prev is None:
            self._x_prev = x1.copy()
        dx = (x1 - self._x_prev) / substeps
        f = self.params.spring_force(self.deflection_m)
        for _ in range(substeps):
            f = self.step_increment(dx, period_s / substeps)
        self._x_prev = x1.copy()
        return f


@dataclass
class DynamicCharacteristics:
    """Seed 002 Eq. 11-12 results per frequency."""

    frequency_hz: np.ndarray
    amplitude_m: float
    stiffness_n_per_m: np.ndarray
    damping_ns_per_m: np.ndarray
    phase_rad: np.ndarray
    force_rebound_n: np.ndarray
    force_compression_n: np.ndarray
    stroke_m: np.ndarray  # last cycle, (n_freq, samples)
    force_n: np.ndarray  # last cycle, (n_freq, samples)

    def ratio(self, f_high: float = 10.0, f_low: float = 1.0) -> float:
        """``R_K = K(f_high) / K(f_low)`` (seed 002 §3.1), interpolated in frequency."""
        k = np.interp([f_low, f_high], self.frequency_hz, self.stiffness_n_per_m)
        return float(k[1] / k[0])


def dynamic_characteristics(
    params: MaxwellYawDamperParams,
    amplitude_m: float,
    frequencies_hz: Sequence[float],
    *,
    cycles: int = 5,
    samples_per_cycle: int = 2000,
) -> DynamicCharacteristics:
    """Harmonic test ``x = d0 sin(w t)``; last of ``cycles`` cycles (seed 002 §3.1: 5 cycles).

    ``phi`` is the phase of the force fundamental relative to the displacement, ``F_reb``
    the largest tension force and ``F_com`` the largest compression force magnitude.
    """
    f = np.asarray(frequencies_hz, dtype=float)
    if amplitude_m <= 0 or np.any(f <= 0):
        raise ValueError(f"amplitude_m={amplitude_m!r}, frequencies_hz={f.tolist()}: must be > 0")
    bank = MaxwellDamperBank(params, f.size)
    n = samples_per_cycle
    h = 1.0 / (f * n)
    phase = 2.0 * math.pi * np.arange(cycles * n + 1) / n
    x_all = amplitude_m * np.sin(phase)
    dx = np.diff(x_all)
    forces = np.empty((f.size, n + 1))
    forces[:, 0] = 0.0
    start = (cycles - 1) * n
    for k in range(cycles * n):
        fk = bank.step_increment(np.full(f.size, dx[k]), h)
        if k + 1 >= start:
            forces[:, k + 1 - start] = fk
    th = phase[start:]
    xs = x_all[start:]
    Fc = forces[:, :-1]
    a = 2.0 / n * Fc @ np.sin(th[:-1])  # in phase with x
    b = 2.0 / n * Fc @ np.cos(th[:-1])  # in phase with the velocity
    phi = np.arctan2(b, a)
    f_reb = forces.max(axis=1)
    f_com = -forces.min(axis=1)
    K = (f_reb + f_com) / (2.0 * amplitude_m) * np.sqrt(1.0 + np.tan(phi) ** 2)
    w = 2.0 * math.pi * f
    C = K / (w * np.tan(phi))
    return DynamicCharacteristics(
        frequency_hz=f,
        amplitude_m=float(amplitude_m),
        stiffness_n_per_m=K,
        damping_ns_per_m=C,
        phase_rad=phi,
        force_rebound_n=f_reb,
        force_compression_n=f_com,
        stroke_m=np.broadcast_to(xs, forces.shape).copy(),
        force_n=forces,
    )
