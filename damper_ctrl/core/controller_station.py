"""damper_ctrl's per-step core: check a sensor reading, run the control law, answer once.

The node (controller_node.py) only converts messages; direct mode calls the same
methods in the same order, which is what keeps the two bit-identical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from damper_ctrl.core.control_laws import STRATEGIES, VARIANTS, SemiActiveController
from damper_ctrl.core.mr_damper import load_damper
from rig_common.input_check import InputCounters, RejectedInput, checked_array
from rig_common.parameter_spec import CPU_AFFINITY, RUN_FOLLOWING, resolve
from rig_common.parameter_spec import ParamSpec as P
from rig_common.resources import config_check


@dataclass(frozen=True)
class CurrentCommand:
    """The controller's answer to one sensor reading."""

    answers_step_index: int
    time_s: float
    current_a: np.ndarray
    mode: str


class ControllerStation:
    """Validate sensor readings and turn them into MR damper current commands.

    A reading older than the last one answered is stale and rejected; a repeat of
    the last one is answered again with the same command (not recomputed, so the
    controller's filters see each step exactly once).
    """

    CARBODY_SENSORS = 3  # front, centre, rear (DESIGN.md §4)

    def __init__(self, controller: SemiActiveController, n_dampers: int) -> None:
        self.controller = controller
        self.n_dampers = n_dampers
        self.counters = InputCounters()
        self.last_command: CurrentCommand | None = None

    @property
    def mode(self) -> str:
        return f"{self.controller.strategy}/{self.controller.variant}"

    def on_sensors(
        self,
        step_index: int,
        time_s: float,
        bogie_frame_lateral_accel,
        carbody_lateral_accel,
        damper_stroke_rate,
    ) -> CurrentCommand | None:
        """The command answering this reading, or None if the reading was rejected."""
        last = self.last_command
        try:
            bogie = checked_array(
                "bogie_frame_lateral_accel", bogie_frame_lateral_accel, self.n_dampers
            )
            carbody = checked_array(
                "carbody_lateral_accel", carbody_lateral_accel, self.CARBODY_SENSORS
            )
            rate = checked_array("damper_stroke_rate", damper_stroke_rate, self.n_dampers)
            if last is not None and step_index < last.answers_step_index:
                raise RejectedInput(
                    "stale",
                    f"step {step_index} is older than step "
                    f"{last.answers_step_index} already answered",
                )
        except RejectedInput as error:
            self.counters.reject(error)
            return None
        if last is not None and step_index == last.answers_step_index:
            self.counters.duplicates += 1
            return last
        self.counters.accepted += 1
        current = self.controller.update(bogie, carbody, rate)
        self.last_command = CurrentCommand(
            step_index, time_s, np.asarray(current, float), self.mode
        )
        return self.last_command


# ---------------------------------------------------------------- parameters and builder


def _parameters():

    return (
        P(
            "strategy",
            "hybrid",
            "control law: skyhook, groundhook, hybrid (seed 000 Eq. 6.4-6.6) "
            "or a comparison mode passive_off (0 A), passive_on (1 A), constant; may change "
            "while running",
            choices=STRATEGIES,
            read_only=False,
        ),
        P(
            "variant",
            "on_off",
            "on_off: I_max or 0 A by the sign of the demand's power; "
            "continuous: the demand through the force-to-current inverse; may change while "
            "running",
            choices=VARIANTS,
            read_only=False,
        ),
        P(
            "alpha",
            0.2,
            "hybrid weight: F = alpha*F_sky + (1-alpha)*F_ground (seed 000 uses "
            "0.2); may change while running",
            minimum=0.0,
            maximum=1.0,
            read_only=False,
        ),
        P(
            "skyhook_damping_ns_per_m",
            150e3,
            "skyhook gain c_sky [N s/m]",
            minimum=0.0,
            maximum=1e8,
        ),
        P(
            "groundhook_damping_ns_per_m",
            150e3,
            "groundhook gain c_ground [N s/m]",
            minimum=0.0,
            maximum=1e8,
        ),
        P(
            "constant_current_a",
            0.0,
            "current of the constant mode [A]; may change while running",
            minimum=0.0,
            maximum=10.0,
            read_only=False,
        ),
        P(
            "max_current_a",
            1.5,
            "largest current the controller commands [A]",
            minimum=0.01,
            maximum=10.0,
        ),
        P(
            "damper",
            "railway_secondary_lateral",
            "MR damper model for the force-to-current inverse (config/dampers/)",
            check=config_check("dampers"),
        ),
        P(
            "control_period_s",
            0.001,
            "control period [s]; must equal rig_sim's",
            minimum=1e-4,
            maximum=0.1,
        ),
        P(
            "estimator_cutoff_hz",
            0.1,
            "high-pass cut-off of the accelerometer integration "
            "that estimates absolute velocities [Hz]",
            minimum=0.001,
            maximum=10.0,
        ),
        P("n_dampers", 4, "number of MR dampers (two per bogie)", minimum=2, maximum=4),
        *RUN_FOLLOWING,
        CPU_AFFINITY,
    )


PARAMETERS = _parameters()


def build_controller_station(values: dict) -> ControllerStation:
    """damper_ctrl's core from validated parameter values (node and direct mode alike)."""

    values = resolve(PARAMETERS, values)
    controller = SemiActiveController(
        strategy=values["strategy"],
        variant=values["variant"],
        alpha=values["alpha"],
        skyhook_damping_ns_per_m=values["skyhook_damping_ns_per_m"],
        groundhook_damping_ns_per_m=values["groundhook_damping_ns_per_m"],
        constant_current_a=values["constant_current_a"],
        max_current_a=values["max_current_a"],
        damper=load_damper(values["damper"]),
        period_s=values["control_period_s"],
        estimator_cutoff_hz=values["estimator_cutoff_hz"],
        n_dampers=values["n_dampers"],
    )
    return ControllerStation(controller, values["n_dampers"])
