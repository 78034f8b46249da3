"""damper_ctrl node: the semi-active damper controller. Sees only what a real controller
sees (the rig's accelerometers and stroke sensors) and commands MR damper currents.

Wiring: /rig/sensors → ControllerStation → /rig/damper_current_cmd, /diagnostics.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from roller_rig_msgs.msg import DamperCurrent, RigSensors

from damper_ctrl.core.controller_station import PARAMETERS, build_controller_station
from rig_common.input_check import RejectedInput
from rig_common.parameter_spec import DEFAULT_NAMESPACE
from rig_common.run_identity import RunFollower, Verdict
from rig_common.step_timing import step_time_s
from rig_ros_common import ros_support as ros


class DamperCtrlNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options`` go to rclpy's Node (context, namespace, parameter_overrides); the
        namespace defaults to /rig, and a ``__ns`` remapping (``--ros-args -r __ns:=/x``)
        overrides either."""
        node_options.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("damper_ctrl", **node_options)
        self.values = ros.declare_from_specs(self, PARAMETERS)
        if self.values["cpu_affinity"]:
            self.get_logger().info(ros.pin_process(self.values["cpu_affinity"]))
        self.station = build_controller_station(self.values)
        self.follower = RunFollower(
            self.values["max_step_ahead"], self.values["run_switch_silence_s"]
        )
        self.period_s = self.values["control_period_s"]
        # Subscriptions run on the lane thread, timers and parameters on the executor's.
        self.loop_lock = threading.Lock()
        self.add_on_set_parameters_callback(
            ros.locked(self.loop_lock, ros.on_set_validator(PARAMETERS, self._apply, self.values))
        )
        self.command_pub = self.create_publisher(DamperCurrent, "damper_current_cmd", ros.LOOP_QOS)
        self.diagnostics_pub = self.create_publisher(
            ros.DiagnosticArray, "/diagnostics", ros.DIAGNOSTICS_QOS
        )
        self.create_subscription(
            RigSensors, "sensors", ros.locked(self.loop_lock, self._on_sensors), ros.LOOP_QOS
        )
        self.create_timer(
            1.0,
            ros.locked(self.loop_lock, self._publish_diagnostics),
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self._message = DamperCurrent()
        self._message.header.frame_id = "rig"

    def _apply(self, name: str, value) -> None:
        if name in ("strategy", "variant", "alpha", "constant_current_a"):
            setattr(self.station.controller, name, value)
        self.values[name] = value

    def _on_sensors(self, msg: RigSensors) -> None:
        now = time.monotonic()
        try:
            verdict = self.follower.classify(msg.run_id, msg.step_index, now)
        except RejectedInput as error:
            self.station.counters.reject(error)
            return
        station = self.station
        if verdict is Verdict.NEW_RUN and self.follower.runs_followed:
            station = build_controller_station(self.values)  # a new run starts from scratch
            station.counters = self.station.counters
        command = station.on_sensors(
            msg.step_index,
            step_time_s(msg.step_index, self.period_s),
            msg.bogie_frame_lateral_accel,
            msg.carbody_lateral_accel,
            msg.damper_stroke_rate,
        )
        if command is None:
            return
        if verdict is Verdict.NEW_RUN:
            self._follow(station, msg.run_id)
        self.follower.commit(msg.run_id, msg.step_index, now)
        out = self._message
        out.header.stamp = msg.header.stamp
        out.run_id = msg.run_id
        out.answers_step_index = command.answers_step_index
        out.mode = command.mode
        out.damper_names = msg.damper_names
        out.current = ros.to_float_array(command.current_a)
        self.command_pub.publish(out)

    def _follow(self, station, run_id: int) -> None:
        if self.follower.runs_followed:
            self.get_logger().info(f"new run {run_id} (was {self.follower.run_id}): state reset")
        self.station = station

    def _publish_diagnostics(self) -> None:
        counters = self.station.counters
        level, message = ros.OK, f"{self.station.mode}"
        if counters.rejected_total:
            level, message = ros.WARN, f"rejected {counters.rejected_total} sensor messages"
        last = self.station.last_command
        values = {
            "mode": self.station.mode,
            "alpha": self.station.controller.alpha,
            "last_answered_step": last.answers_step_index if last else -1,
            **self.follower.as_dict(),
        }
        values.update({f"sensors_{k}": v for k, v in counters.as_dict().items()})
        self.diagnostics_pub.publish(
            ros.diagnostic_array(
                self,
                [
                    ros.diagnostic_status(
                        "damper_ctrl: controller",
                        self.get_fully_qualified_name(),
                        level,
                        message,
                        values,
                    )
                ],
            )
        )


def main(args: list[str] | None = None) -> int:
    return ros.run_node(DamperCtrlNode, "damper_ctrl", args)


if __name__ == "__main__":
    sys.exit(main())
