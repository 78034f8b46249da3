"""Direct mode: the three node cores composed in the hardware loop's order, no ROS between.

Per step k, exactly as the lock-step ROS loop does it:
  1. rig_sim publishes the sensor reading of step k;
  2. damper_ctrl answers it with current commands;
  3. current_driver takes the reading's damper kinematics and the command, advances
     coil and dampers, and answers with forces;
  4. rig_sim applies those forces during the step from k to k+1.
Both paths build their cores with the same builders from the same parameter file,
so a lock-step ROS run reproduces a direct run to the last bit.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from damper_ctrl.core.controller_station import build_controller_station
from damper_ctrl.core.driver_station import build_driver_station
from rig_common.step_timing import step_time_s
from rig_loop.composition import build_rig
from rig_sim.core.vehicle import Vehicle


@dataclass
class Recording:
    """Per-step signals of a run (row k = step k), for metrics and comparisons.

    A run that records step by step appends to lists; the batched kernel's runs hold one
    (n_steps, k) array per signal instead (the same rows: indexing, ``len`` and
    :meth:`arrays` behave alike), so ``arrays()`` does not restack 10 000 rows per run."""

    period_s: float
    dof_names: tuple[str, ...]
    damper_names: tuple[str, ...]
    positions: list[np.ndarray] | np.ndarray = field(default_factory=list)
    velocities: list[np.ndarray] | np.ndarray = field(default_factory=list)
    bogie_frame_lateral_accel: list[np.ndarray] | np.ndarray = field(default_factory=list)
    carbody_lateral_accel: list[np.ndarray] | np.ndarray = field(default_factory=list)
    damper_force: list[np.ndarray] | np.ndarray = field(default_factory=list)
    coil_current: list[np.ndarray] | np.ndarray = field(default_factory=list)
    lateral_contact_force: list[np.ndarray] | np.ndarray = field(default_factory=list)
    speed_mps: list[float] | np.ndarray = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        """One array per signal (row k = step k); shares memory with array-held signals."""
        return {
            name: np.asarray(getattr(self, name))
            for name in (
                "positions",
                "velocities",
                "bogie_frame_lateral_accel",
                "carbody_lateral_accel",
                "damper_force",
                "coil_current",
                "lateral_contact_force",
                "speed_mps",
            )
        }


class SimulationDiverged(FloatingPointError):
    """The rig's state became non-finite or left its physical bounds (RigStation.divergence);
    the node reports the same on /diagnostics and stops stepping."""


class DirectLoop:
    """The hardware loop in one process (see module docstring)."""

    def __init__(
        self, parameters: Mapping[str, Mapping[str, Any]], vehicle: Vehicle | None = None
    ) -> None:
        """``vehicle``: run this validated vehicle instead of loading rig_sim's ``vehicle``
        parameter (studies sampling its parameters in memory)."""
        self.parameters = {node: dict(values) for node, values in parameters.items()}
        self.rig = build_rig(self.parameters["rig_sim"], vehicle)
        self.controller = build_controller_station(self.parameters["damper_ctrl"])
        self.driver = build_driver_station(self.parameters["current_driver"])
        self.period_s = self.rig.simulator.control_period_s

    def step(self) -> None:
        reading = self.rig.reading
        k = reading.step_index
        time_s = step_time_s(k, self.period_s)
        command = self.controller.on_sensors(
            k,
            time_s,
            reading.bogie_frame_lateral_accel,
            reading.carbody_lateral_accel,
            reading.damper_stroke_rate,
        )
        self.driver.on_sensors(k, time_s, reading.damper_stroke, reading.damper_stroke_rate)
        answer = self.driver.on_command(k, command.current_a)
        self.rig.on_force(k, answer.force_n)
        if self.rig.divergence is not None:
            raise SimulationDiverged(self.rig.divergence.reason)

    def run(
        self,
        n_steps: int,
        record: Recording | None = None,
        every_step: Callable[[DirectLoop], None] | None = None,
    ) -> Recording:
        sim = self.rig.simulator
        if record is None:
            record = Recording(self.period_s, tuple(sim.dof_names), tuple(sim.damper_names))
        for _ in range(n_steps):
            self._record(record)
            self.step()
            if every_step is not None:
                every_step(self)
        return record

    def _record(self, record: Recording) -> None:
        reading = self.rig.reading
        state = self.rig.simulator.state()
        record.positions.append(state.positions.copy())
        record.velocities.append(state.velocities.copy())
        record.bogie_frame_lateral_accel.append(reading.bogie_frame_lateral_accel.copy())
        record.carbody_lateral_accel.append(reading.carbody_lateral_accel.copy())
        record.damper_force.append(self.rig.applied_force_n.copy())
        answer = self.driver.last_answer
        record.coil_current.append(
            answer.coil_current_a.copy() if answer else np.zeros(len(record.damper_names))
        )
        record.lateral_contact_force.append(state.lateral_contact_force_n.copy())
        record.speed_mps.append(state.speed_mps)
