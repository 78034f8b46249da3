"""current_driver's per-step core: coil current dynamics and the MR dampers' force.

The damper sits on the vehicle, so it sees every step's stroke and stroke rate
(from the rig's sensors); the controller only sets its coil current.

- lockstep: the force for step k is computed once both the reading of step k and
  the command answering step k are in, in this order: accept the command, advance
  the coil, advance the damper. Direct mode does the same three calls.
- realtime: every reading advances coil and damper with the latest accepted
  command (zero-order hold); if commands stop, the driver's watchdog takes the
  current to 0 A, the MR damper's passive-off fail-safe state.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from damper_ctrl.core.control_laws import STRATEGIES, VARIANTS
from damper_ctrl.core.driver import CurrentDriver
from damper_ctrl.core.mr_damper import MRDamperBank, load_damper
from rig_common.input_check import InputCounters, RejectedInput, checked_array
from rig_common.parameter_spec import CPU_AFFINITY, RUN_FOLLOWING, resolve
from rig_common.parameter_spec import ParamSpec as P
from rig_common.resources import config_check

# The documented values of DamperCurrent.mode (msgs/msg/DamperCurrent.msg): a strategy,
# alone or with its variant, as damper_ctrl sends it (e.g. hybrid/on_off, passive_off/on_off).
COMMAND_MODES = frozenset(STRATEGIES) | frozenset(f"{s}/{v}" for s in STRATEGIES for v in VARIANTS)


def checked_mode(mode: str) -> str:
    """``mode`` if it is one of :data:`COMMAND_MODES`, else RejectedInput (reason ``mode``)."""
    if mode not in COMMAND_MODES:
        raise RejectedInput(
            "mode",
            f"mode {mode!r} is not a documented command mode (a strategy of "
            f"{', '.join(STRATEGIES)}, optionally /{' or /'.join(VARIANTS)})",
        )
    return mode


@dataclass(frozen=True)
class DamperForceAnswer:
    """Damper forces and coil currents answering one step."""

    answers_step_index: int
    time_s: float
    force_n: np.ndarray
    coil_current_a: np.ndarray


@dataclass(frozen=True)
class _Reading:
    step_index: int
    time_s: float
    stroke_m: np.ndarray
    stroke_rate_m_s: np.ndarray


class DriverStation:
    """Pair readings with commands and produce damper forces (see module docstring)."""

    def __init__(
        self, driver: CurrentDriver, dampers: MRDamperBank, n_dampers: int, lockstep: bool
    ) -> None:
        self.driver = driver
        self.dampers = dampers
        self.n_dampers = n_dampers
        self.lockstep = lockstep
        self.command_counters = InputCounters()
        self.command_counters.rejected["mode"] = 0  # on /diagnostics from the start
        self.sensor_counters = InputCounters()
        self.last_answer: DamperForceAnswer | None = None
        self._reading: _Reading | None = None
        self._command: tuple[int, np.ndarray] | None = None  # (answers_step_index, current)

    def _last_index(self) -> int:
        return -1 if self.last_answer is None else self.last_answer.answers_step_index

    def on_command(
        self, answers_step_index: int, current_a, mode: str | None = None
    ) -> DamperForceAnswer | None:
        """Take a current command; in lockstep, answer if its reading is already in.

        ``mode`` is the message's mode string, checked against :data:`COMMAND_MODES` after
        the currents and before the step index (None: not from the wire, e.g. direct
        mode)."""
        try:
            current = checked_array("current", current_a, self.n_dampers)
            if mode is not None:  # content before sequence: a bad mode is bad at any step
                checked_mode(mode)
            newest = self._command[0] if self._command else self._last_index()
            if answers_step_index < newest:
                raise RejectedInput(
                    "stale", f"command for step {answers_step_index} is older than step {newest}"
                )
        except RejectedInput as error:
            self.command_counters.reject(error)
            return None
        if answers_step_index == self._last_index() and self.lockstep:
            self.command_counters.duplicates += 1
            return self.last_answer
        self.command_counters.accepted += 1
        self._command = (answers_step_index, current)
        if not self.lockstep:
            time_s = self._reading.time_s if self._reading else 0.0
            self.driver.command(current, time_s)
            return None
        return self._answer_if_ready()

    def on_sensors(
        self, step_index: int, time_s: float, stroke_m, stroke_rate_m_s
    ) -> DamperForceAnswer | None:
        """Take the damper kinematics of a step; answer if the step is complete."""
        try:
            stroke = checked_array("damper_stroke", stroke_m, self.n_dampers)
            rate = checked_array("damper_stroke_rate", stroke_rate_m_s, self.n_dampers)
            if step_index < self._last_index():
                raise RejectedInput(
                    "stale",
                    f"reading of step {step_index} is older than step "
                    f"{self._last_index()} already answered",
                )
        except RejectedInput as error:
            self.sensor_counters.reject(error)
            return None
        if step_index == self._last_index():
            self.sensor_counters.duplicates += 1
            return self.last_answer
        self.sensor_counters.accepted += 1
        self._reading = _Reading(step_index, time_s, stroke, rate)
        if self.lockstep:
            return self._answer_if_ready()
        return self._advance(self._reading)

    def _answer_if_ready(self) -> DamperForceAnswer | None:
        reading, command = self._reading, self._command
        if reading is None or command is None or command[0] != reading.step_index:
            return None
        self.driver.command(command[1], reading.time_s)
        return self._advance(reading)

    def _advance(self, reading: _Reading) -> DamperForceAnswer:
        coil_current = self.driver.step(reading.time_s)
        force = self.dampers.step(reading.stroke_m, reading.stroke_rate_m_s, coil_current)
        self.last_answer = DamperForceAnswer(
            reading.step_index,
            reading.time_s,
            np.array(force, float),
            np.array(coil_current, float),
        )
        return self.last_answer


# ---------------------------------------------------------------- parameters and builder


def _parameters():

    return (
        P(
            "damper",
            "railway_secondary_lateral",
            "MR damper model (config/dampers/)",
            check=config_check("dampers"),
        ),
        P(
            "mode",
            "lockstep",
            "lockstep: answer step k once its reading and command are in; "
            "realtime: answer every reading with the latest command",
            choices=("lockstep", "realtime"),
        ),
        P(
            "time_constant_s",
            0.010,
            "first-order coil current time constant [s]",
            minimum=1e-5,
            maximum=1.0,
        ),
        P("max_current_a", 1.5, "amplifier saturation [A]", minimum=0.01, maximum=10.0),
        P("slew_rate_a_per_s", 150.0, "amplifier slew-rate limit [A/s]", minimum=0.01, maximum=1e6),
        P(
            "watchdog_timeout_s",
            0.020,
            "no command for this long [s, sim time] -> 0 A "
            "(passive-off, the MR damper's fail-safe)",
            minimum=1e-4,
            maximum=60.0,
        ),
        P(
            "control_period_s",
            0.001,
            "control period [s]; must equal rig_sim's",
            minimum=1e-4,
            maximum=0.1,
        ),
        P(
            "damper_substeps",
            0,
            "Bouc-Wen integration sub-steps per period (0: the damper file's default)",
            minimum=0,
            maximum=1000,
        ),
        P("n_dampers", 4, "number of MR dampers (two per bogie)", minimum=1, maximum=8),
        *RUN_FOLLOWING,
        CPU_AFFINITY,
    )


PARAMETERS = _parameters()


def build_driver_station(values: dict) -> DriverStation:
    """current_driver's core from validated parameter values (node and direct mode alike)."""

    values = resolve(PARAMETERS, values)
    params = load_damper(values["damper"])
    n = values["n_dampers"]
    driver = CurrentDriver(
        n,
        time_constant_s=values["time_constant_s"],
        max_current_a=values["max_current_a"],
        slew_rate_a_per_s=values["slew_rate_a_per_s"],
        watchdog_timeout_s=values["watchdog_timeout_s"],
        period_s=values["control_period_s"],
    )
    dampers = MRDamperBank(params, n, values["control_period_s"], values["damper_substeps"] or None)
    return DriverStation(driver, dampers, n, lockstep=values["mode"] == "lockstep")
