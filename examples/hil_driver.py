#!/usr/bin/env python3
"""A minimal external current driver + MR damper for roller_rig (docs/hil.md).

Takes current_driver's place in the loop:

    rig_bringup --processes --no-current-driver &     # or start_current_driver:=false
    python3 examples/hil_driver.py                    # [--ros-args -p mode:=realtime]

It pairs each reading of /rig/sensors (damper stroke rates) with the command answering
it on /rig/damper_current_cmd and answers on /rig/damper_force with the same run_id and
answers_step_index. Damper: a simple MR model, viscous plus a current-dependent friction
(Bingham-like) force, behind a first-order coil. Fail-safe: with no command for
watchdog_timeout_s (sim time, counted in readings) the coil target goes to 0 A
(passive-off) and watchdog_active is set, as the contract requires.

lock-step: answer step k once both its reading and its command are in.
real time: answer every reading with the newest command (zero-order hold).
"""

import math
import sys

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from roller_rig_msgs.msg import DamperCurrent, DamperForce, RigSensors

LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
# Damper: F = (C0 + C1 i) v + (F0 + F1 i) tanh(v / V0). assumed: round values of a railway
# secondary lateral MR damper (off ~5 kN s/m, ~10 kN yield force at 1.5 A), not a fit.
C0_NS_PER_M, C1_NS_PER_M_A = 5.0e3, 1.0e4
F0_N, F1_N_PER_A = 200.0, 6.0e3
V0_MPS = 0.01


class MRDriver(Node):
    def __init__(self) -> None:
        super().__init__("hil_driver", namespace="/rig")
        self.lockstep = self.declare_parameter("mode", "lockstep").value == "lockstep"
        self.period_s = self.declare_parameter("control_period_s", 0.001).value
        self.tau_s = self.declare_parameter("time_constant_s", 0.01).value
        self.max_current_a = self.declare_parameter("max_current_a", 1.5).value
        self.watchdog_s = self.declare_parameter("watchdog_timeout_s", 0.02).value
        self.pub = self.create_publisher(DamperForce, "damper_force", LOOP_QOS)
        self.create_subscription(RigSensors, "sensors", self.on_sensors, LOOP_QOS)
        self.create_subscription(DamperCurrent, "damper_current_cmd", self.on_command, LOOP_QOS)
        self.run_id = 0
        self.readings: dict[int, RigSensors] = {}  # lock-step: readings awaiting a command
        self.commands: dict[int, DamperCurrent] = {}  # lock-step: commands awaiting a reading
        self.coil_a: list[float] = []
        self.target_a: list[float] = []
        self.last_command_step = 0  # step of the newest accepted command
        self.last: DamperForce | None = None

    def on_sensors(self, msg: RigSensors) -> None:
        if msg.run_id == 0:
            return
        if msg.run_id != self.run_id:  # a new run (rig restarted): start from scratch
            self.run_id, self.readings, self.commands, self.last = msg.run_id, {}, {}, None
            self.coil_a = [0.0] * len(msg.damper_stroke_rate)
            self.target_a = list(self.coil_a)
            self.last_command_step = msg.step_index
        if self.last is not None and msg.step_index <= self.last.answers_step_index:
            if msg.step_index == self.last.answers_step_index:
                self.pub.publish(self.last)  # repeated reading: same answer (idempotent)
            return
        if not self.lockstep:
            self.answer(msg)  # real time: newest command held
            return
        self.readings[msg.step_index] = msg
        self.try_answer(msg.step_index)

    def on_command(self, msg: DamperCurrent) -> None:
        if msg.run_id != self.run_id or len(msg.current) != len(self.target_a):
            return  # another run, or a malformed command: keep the last good one
        if not all(math.isfinite(c) for c in msg.current):
            return
        if self.lockstep and self.last and msg.answers_step_index <= self.last.answers_step_index:
            return  # a command for a step already answered (a re-sent reading's answer)
        if msg.answers_step_index < self.last_command_step:
            return  # older than the command we hold
        self.last_command_step = msg.answers_step_index
        self.target_a = [min(max(c, 0.0), self.max_current_a) for c in msg.current]
        if self.lockstep:
            self.commands[msg.answers_step_index] = msg
            self.try_answer(msg.answers_step_index)

    def try_answer(self, k: int) -> None:
        if k in self.readings and k in self.commands:
            self.answer(self.readings.pop(k))
            self.commands = {s: c for s, c in self.commands.items() if s > k}
            self.readings = {s: r for s, r in self.readings.items() if s > k}

    def answer(self, reading: RigSensors) -> None:
        k = reading.step_index
        # Watchdog (sim time): no command for watchdog_timeout_s -> 0 A, passive-off.
        watchdog = (k - self.last_command_step) * self.period_s > self.watchdog_s
        target = [0.0] * len(self.target_a) if watchdog else self.target_a
        gain = 1.0 - math.exp(-self.period_s / self.tau_s)  # exact first-order coil lag
        self.coil_a = [i + (t - i) * gain for i, t in zip(self.coil_a, target, strict=True)]
        force = [
            (C0_NS_PER_M + C1_NS_PER_M_A * i) * v + (F0_N + F1_N_PER_A * i) * math.tanh(v / V0_MPS)
            for i, v in zip(self.coil_a, reading.damper_stroke_rate, strict=True)
        ]
        out = DamperForce()
        out.header = reading.header
        out.run_id = reading.run_id
        out.answers_step_index = k
        out.damper_names = list(reading.damper_names)
        out.force = force
        out.coil_current = list(self.coil_a)
        out.watchdog_active = watchdog
        self.last = out
        self.pub.publish(out)


def main() -> int:
    rclpy.init()
    node = MRDriver()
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
