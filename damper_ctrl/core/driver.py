"""Current driver (amplifier) of the MR damper coils.

First-order coil dynamics ``tau di/dt = i_target - i`` (an R-L coil under a current
loop), saturation of the target to [0, I_max], a slew-rate limit ``|di/dt| <= S``, and a
command watchdog: when no command has been accepted for longer than the timeout the target
falls to 0 A -- passive-off, the fail-safe state of an MR damper (DESIGN §7, seed 000 §6.5).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from damper_ctrl.core import kernels


class CurrentDriver:
    """``n_dampers`` coil-current channels advanced once per control period.

    ``command()`` validates and stores a target; ``step()`` advances the coil currents by
    one period and returns them. Per period, the exact first-order response toward the
    target, ``i + (i_t - i)(1 - exp(-T/tau))``, is limited to a change of ``S T``.
    Counters: ``rejected_count`` (commands refused: wrong length or non-finite),
    ``clamped_count`` (accepted commands with at least one value outside [0, I_max]),
    ``clamped_value_count`` (individual values clamped), ``watchdog_trips``.
    """

    def __init__(
        self,
        n_dampers: int,
        *,
        time_constant_s: float,
        max_current_a: float,
        slew_rate_a_per_s: float,
        watchdog_timeout_s: float,
        period_s: float = 1e-3,
    ) -> None:
        if isinstance(n_dampers, bool) or not isinstance(n_dampers, int) or n_dampers < 1:
            raise ValueError(f"n_dampers={n_dampers!r}: must be an integer >= 1")
        for key, val, allow_zero in (
            ("time_constant_s", time_constant_s, True),
            ("max_current_a", max_current_a, False),
            ("slew_rate_a_per_s", slew_rate_a_per_s, False),
            ("watchdog_timeout_s", watchdog_timeout_s, False),
            ("period_s", period_s, False),
        ):
            ok = isinstance(val, (int, float)) and not isinstance(val, bool)
            ok = ok and (math.isfinite(val) or (key == "slew_rate_a_per_s" and val == math.inf))
            ok = ok and (val >= 0 if allow_zero else val > 0)
            if not ok:
                raise ValueError(f"{key}={val!r}: must be {'>= 0' if allow_zero else '> 0'}")
        self.n_dampers = n_dampers
        self.time_constant_s = float(time_constant_s)
        self.max_current_a = float(max_current_a)
        self.slew_rate_a_per_s = float(slew_rate_a_per_s)
        self.watchdog_timeout_s = float(watchdog_timeout_s)
        self.period_s = float(period_s)
        # exact discretisation of the first-order lag over one period
        self._gain = (
            1.0 if self.time_constant_s == 0 else -math.expm1(-self.period_s / time_constant_s)
        )
        self._max_step = self.slew_rate_a_per_s * self.period_s
        self.reset()

    @classmethod
    def from_damper(cls, params, n_dampers: int, period_s: float = 1e-3) -> CurrentDriver:
        """Driver with the ``driver:`` settings of an MR damper set (ValueError if absent)."""
        d = params.driver
        if d is None:
            raise ValueError(f"damper set {params.name!r} ({params.source}) has no driver: section")
        return cls(
            n_dampers,
            time_constant_s=d.time_constant_s,
            max_current_a=params.max_current_a,
            slew_rate_a_per_s=d.slew_rate_a_per_s,
            watchdog_timeout_s=d.watchdog_timeout_s,
            period_s=period_s,
        )

    @property
    def coil_step_gain(self) -> float:
        """Fraction of the way to the target the coil current goes in one period."""
        return self._gain

    @property
    def max_current_step_a(self) -> float:
        """The slew limit over one period (A)."""
        return self._max_step

    @property
    def last_command_time_s(self) -> float | None:
        """When the newest accepted command arrived (None: no command yet)."""
        return self._last_command_time

    def reset(self) -> None:
        """Zero currents, targets, counters and the watchdog."""
        n = self.n_dampers
        self.current_a = np.zeros(n)
        self.target_a = np.zeros(n)
        self._commanded = np.zeros(n)
        self._last_command_time: float | None = None
        self._first_step_time: float | None = None
        self.watchdog_tripped = False
        self.watchdog_trips = 0
        self.rejected_count = 0
        self.clamped_count = 0
        self.clamped_value_count = 0
        self.accepted_count = 0

    def command(self, current_a: Sequence[float], time_s: float) -> bool:
        """Offer a current command (A, one per damper) received at ``time_s`` (s).

        Returns False (and counts it) if the command has the wrong length or a non-finite
        value; otherwise clamps each value to [0, I_max] (counting clamps) and accepts it.
        """
        try:
            arr = np.asarray(current_a, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            self.rejected_count += 1
            return False
        if arr.size != self.n_dampers or not math.isfinite(time_s):
            self.rejected_count += 1
            return False
        clipped = np.empty(self.n_dampers)
        n_clamped = kernels.clip_count(arr, 0.0, self.max_current_a, clipped)
        if n_clamped < 0:  # a non-finite value
            self.rejected_count += 1
            return False
        if n_clamped:
            self.clamped_count += 1
            self.clamped_value_count += n_clamped
        self._commanded = clipped
        self._last_command_time = float(time_s)
        self.accepted_count += 1
        if self.watchdog_tripped:
            self.watchdog_tripped = False
        return True

    def step(self, time_s: float) -> np.ndarray:
        """Advance one period ending at ``time_s`` (s); return the actual coil currents (A).

        Watchdog: if no command has been accepted for more than ``watchdog_timeout_s``
        (counted from the last accepted command, or from the first step if none yet), the
        target becomes 0 A until a new command is accepted.
        """
        if self._first_step_time is None:
            self._first_step_time = float(time_s)
        ref = self._last_command_time
        if ref is None:
            ref = self._first_step_time
        # 1 ns slack so that time stamps k*T with rounding noise do not trip one period early
        if time_s - ref > self.watchdog_timeout_s + 1e-9:
            if not self.watchdog_tripped:
                self.watchdog_trips += 1
            self.watchdog_tripped = True
        self.target_a = np.zeros(self.n_dampers) if self.watchdog_tripped else self._commanded
        current = self.current_a.copy()
        # delta = (target - i)·gain, clipped to ±S·T; i + delta clipped to [0, I_max]
        kernels.driver_period(
            current, self.target_a, self._gain, self._max_step, self.max_current_a
        )
        self.current_a = current
        return current.copy()
