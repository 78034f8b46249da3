"""current_driver node: the MR damper current amplifiers and the dampers themselves.

Wiring: /rig/damper_current_cmd + /rig/sensors (damper strokes) → DriverStation →
/rig/damper_force, /diagnostics.
"""

from __future__ import annotations

import sys
import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors

from damper_ctrl.core.driver_station import PARAMETERS, build_driver_station
from rig_common.input_check import RejectedInput
from rig_common.parameter_spec import DEFAULT_NAMESPACE
from rig_common.run_identity import RunFollower, Verdict
from rig_common.step_timing import step_time_s
from rig_ros_common import ros_support as ros


class CurrentDriverNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options`` go to rclpy's Node (context, namespace, parameter_overrides); the
        namespace defaults to /rig, and a ``__ns`` remapping (``--ros-args -r __ns:=/x``)
        overrides either."""
        node_options.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("current_driver", **node_options)
        self.values = ros.declare_from_specs(self, PARAMETERS)
        if self.values["cpu_affinity"]:
            self.get_logger().info(ros.pin_process(self.values["cpu_affinity"]))
        self.station = build_driver_station(self.values)
        self.follower = RunFollower(
            self.values["max_step_ahead"], self.values["run_switch_silence_s"]
        )
        self.period_s = self.values["control_period_s"]
        # Subscriptions run on the lane thread, timers and parameters on the executor's.
        self.loop_lock = threading.Lock()
        self.add_on_set_parameters_callback(
            ros.on_set_validator(PARAMETERS, lambda *_: None, self.values)
        )
        self.force_pub = self.create_publisher(DamperForce, "damper_force", ros.LOOP_QOS)
        self.diagnostics_pub = self.create_publisher(
            ros.DiagnosticArray, "/diagnostics", ros.DIAGNOSTICS_QOS
        )
        lock = self.loop_lock
        self.create_subscription(
            DamperCurrent, "damper_current_cmd", ros.locked(lock, self._on_command), ros.LOOP_QOS
        )
        self.create_subscription(
            RigSensors, "sensors", ros.locked(lock, self._on_sensors), ros.LOOP_QOS
        )
        self.create_timer(
            1.0,
            ros.locked(lock, self._publish_diagnostics),
            clock=Clock(clock_type=ClockType.STEADY_TIME),
        )
        self._message = DamperForce()
        self._message.header.frame_id = "rig"
        self._damper_names: list[str] = []
        self._early_command: DamperCurrent | None = None
        self._last_answer_wall: float | None = None  # monotonic [s]
        self._longest_answer_gap_s = 0.0  # since the last /diagnostics report

    def _on_command(self, msg: DamperCurrent) -> None:
        if self.follower.may_adopt(msg.run_id, time.monotonic()):
            self._early_command = msg  # overtook its run's first reading: taken after it
            return
        try:
            self.follower.check_answer(msg.run_id, msg.answers_step_index)
        except RejectedInput as error:
            self.station.command_counters.reject(error)
            return
        self._publish(self.station.on_command(msg.answers_step_index, msg.current, msg.mode))

    def _on_sensors(self, msg: RigSensors) -> None:
        now = time.monotonic()
        try:
            verdict = self.follower.classify(msg.run_id, msg.step_index, now)
        except RejectedInput as error:
            self.station.sensor_counters.reject(error)
            return
        station = self.station
        if verdict is Verdict.NEW_RUN and self.follower.runs_followed:
            station = build_driver_station(self.values)  # a new run starts from scratch
            station.command_counters = self.station.command_counters
            station.sensor_counters = self.station.sensor_counters
        accepted_before = station.sensor_counters.accepted + station.sensor_counters.duplicates
        answer = station.on_sensors(
            msg.step_index,
            step_time_s(msg.step_index, self.period_s),
            msg.damper_stroke,
            msg.damper_stroke_rate,
        )
        if station.sensor_counters.accepted + station.sensor_counters.duplicates == accepted_before:
            return  # rejected: nothing adopted
        if verdict is Verdict.NEW_RUN:
            if self.follower.runs_followed:
                self.get_logger().info(
                    f"new run {msg.run_id} (was {self.follower.run_id}): state reset"
                )
            self.station = station
        self.follower.commit(msg.run_id, msg.step_index, now)
        self._damper_names = msg.damper_names
        self._publish(answer)
        early, self._early_command = self._early_command, None
        if early is not None and early.run_id == msg.run_id:
            self._on_command(early)

    def _publish(self, answer) -> None:
        if answer is None:
            return
        out = self._message
        nanoseconds = answer.answers_step_index * round(self.period_s * 1e9)
        out.header.stamp.sec, out.header.stamp.nanosec = divmod(nanoseconds, 1_000_000_000)
        out.run_id = self.follower.run_id
        out.answers_step_index = answer.answers_step_index
        out.watchdog_active = self.station.driver.watchdog_tripped
        out.damper_names = self._damper_names
        out.force = ros.to_float_array(answer.force_n)
        out.coil_current = ros.to_float_array(answer.coil_current_a)
        self.force_pub.publish(out)
        now = time.monotonic()
        if self._last_answer_wall is not None:
            self._longest_answer_gap_s = max(
                self._longest_answer_gap_s, now - self._last_answer_wall
            )
        self._last_answer_wall = now

    def _publish_diagnostics(self) -> None:
        station, driver = self.station, self.station.driver
        rejected = station.command_counters.rejected_total + station.sensor_counters.rejected_total
        level, message = ros.OK, "driving"
        if driver.watchdog_tripped:
            level, message = ros.WARN, "watchdog: no current command, holding 0 A (passive-off)"
        elif rejected:
            level, message = ros.WARN, f"rejected {rejected} messages"
        last = station.last_answer
        values = {
            "mode": self.values["mode"],
            "watchdog_tripped": driver.watchdog_tripped,
            "watchdog_trips": getattr(driver, "watchdog_trips", 0),
            "clamped_commands": driver.clamped_count,
            "coil_current_a": ""
            if last is None
            else ",".join(f"{c:.4f}" for c in last.coil_current_a),
            "last_answered_step": -1 if last is None else last.answers_step_index,
            # wall time between two published forces, longest since the previous report:
            # whether the driver answered in time, told apart from forces lost on the way
            "longest_answer_gap_ms": f"{self._longest_answer_gap_s * 1e3:.1f}",
            **self.follower.as_dict(),
        }
        values.update({f"commands_{k}": v for k, v in station.command_counters.as_dict().items()})
        values.update({f"sensors_{k}": v for k, v in station.sensor_counters.as_dict().items()})
        self._longest_answer_gap_s = 0.0
        self.diagnostics_pub.publish(
            ros.diagnostic_array(
                self,
                [
                    ros.diagnostic_status(
                        "current_driver: amplifiers and MR dampers",
                        self.get_fully_qualified_name(),
                        level,
                        message,
                        values,
                    )
                ],
            )
        )


def main(args: list[str] | None = None) -> int:
    return ros.run_node(CurrentDriverNode, "current_driver", args)


if __name__ == "__main__":
    sys.exit(main())
