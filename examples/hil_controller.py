#!/usr/bin/env python3
"""A minimal external damper controller for roller_rig (docs/hil.md): on-off skyhook.

Takes damper_ctrl's place in the loop:

    rig_bringup --processes --no-damper-ctrl &        # or start_damper_ctrl:=false
    python3 examples/hil_controller.py                # [--ros-args -p mode:=realtime]

Contract in one breath: read /rig/sensors, answer every reading once on
/rig/damper_current_cmd with the same run_id and answers_step_index = step_index. A
repeated reading (rig_sim re-sends a pending step every 200 ms in lock-step) gets the
same command again, never a recomputed one. Only plain rclpy and roller_rig_msgs.
"""

import math
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from roller_rig_msgs.msg import DamperCurrent, RigSensors

# The loop topics' QoS (docs/hil.md, "Topics and QoS"): reliable, volatile, keep last 10.
LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
RUN_SWITCH_SILENCE_S = 1.0  # follow a new run only after the old one fell silent this long


class SkyhookController(Node):
    def __init__(self) -> None:
        super().__init__("hil_controller", namespace="/rig")
        self.period_s = self.declare_parameter("control_period_s", 0.001).value
        self.max_current_a = self.declare_parameter("max_current_a", 1.5).value
        self.cutoff_hz = self.declare_parameter("estimator_cutoff_hz", 0.1).value
        self.pub = self.create_publisher(DamperCurrent, "damper_current_cmd", LOOP_QOS)
        self.create_subscription(RigSensors, "sensors", self.on_sensors, LOOP_QOS)
        self.run_id = 0  # the run followed (0: none yet)
        self.last_wall_s = -math.inf
        self.reset()

    def reset(self) -> None:
        """A new run starts from scratch, as a restarted node would."""
        self.velocity_mps = [0.0, 0.0, 0.0]  # carbody front/centre/rear, estimated
        self.last: DamperCurrent | None = None

    def on_sensors(self, msg: RigSensors) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9  # wall (no use_sim_time here)
        if msg.run_id == 0:
            return  # names no run
        if msg.run_id != self.run_id:
            if now_s - self.last_wall_s <= RUN_SWITCH_SILENCE_S:
                return  # another rig in the domain: ignore while ours is alive
            self.run_id = msg.run_id
            self.reset()
        self.last_wall_s = now_s
        if self.last is not None and msg.step_index <= self.last.answers_step_index:
            if msg.step_index == self.last.answers_step_index:
                self.pub.publish(self.last)  # a repeat: the same answer again (idempotent)
            return  # older than what we answered: stale, drop it
        # Absolute carbody velocity from the accelerometers: a leaky integrator (high-pass
        # at cutoff_hz) so the offset of a real accelerometer does not wind it up.
        leak = 2.0 * math.pi * self.cutoff_hz
        for i, accel in enumerate(msg.carbody_lateral_accel[:3]):
            self.velocity_mps[i] += self.period_s * (accel - leak * self.velocity_mps[i])
        # On-off skyhook: the damper can only dissipate, so it is switched on when the force
        # it would give (same sign as the stroke rate) opposes the carbody's absolute velocity.
        n = len(msg.damper_stroke_rate)
        current = []
        for i, rate in enumerate(msg.damper_stroke_rate):
            carbody = self.velocity_mps[0 if i < n // 2 else 2]  # front dampers: front sensor
            current.append(self.max_current_a if carbody * rate > 0.0 else 0.0)
        out = DamperCurrent()
        out.header = msg.header  # stamp: the reading's sim time
        out.run_id = msg.run_id  # echo the run ...
        out.answers_step_index = msg.step_index  # ... and the step this answers
        out.mode = "skyhook/on_off"  # a documented mode (DamperCurrent.msg)
        out.damper_names = list(msg.damper_names)
        out.current = current
        self.last = out
        self.pub.publish(out)


def main() -> int:
    rclpy.init()
    node = SkyhookController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
