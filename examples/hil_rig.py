#!/usr/bin/env python3
"""A minimal external rig for roller_rig (docs/hil.md): carbody + two bogies, lateral.

Takes rig_sim's place in the loop (the project's controller and driver answer it):

    rig_bringup --processes --no-rig-sim &            # or start_rig_sim:=false
    python3 examples/hil_rig.py                       # [--ros-args -p mode:=realtime]

Plant (3 DOF, lateral only): each bogie (mass M_B) sits on the rollers through the
primary suspension (K_P, C_P) and is shaken by the rollers' lateral alignment, a
sinusoid (the rear bogie sees it BOGIE_SPACING_M / speed later); the carbody (M_C) rides
on the secondary springs (K_S) and the four MR dampers (two per bogie). Carbody yaw is
left out, so the three carbody accelerometers read the same.

Contract (rig side): pick a random non-zero run_id; publish reading k on /rig/sensors;
lock-step: step only when the force answering step k (same run_id) has arrived, re-send
the reading every 200 ms while waiting, and stop with an ERROR on /diagnostics and exit 1
after lockstep_timeout_s; real time: step on a wall-clock timer with the newest force
(zero-order hold) and, if the driver is silent for driver_timeout_s, apply the dampers'
off-state (0 A) force yourself and report ERROR. The force of step k acts from k to k+1.
"""

import math
import secrets
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from roller_rig_msgs.msg import DamperForce, RigSensors
from rosgraph_msgs.msg import Clock as ClockMsg

LOOP_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
DEFAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # /clock, /diagnostics
# assumed: round values of a high-speed coach (32 t carbody, 2.7 t bogie frame + wheelsets
# lumped), for a plant that moves, not a validated vehicle
M_C_KG, M_B_KG = 32000.0, 5000.0
K_P_N_PER_M, C_P_NS_PER_M = 4.0e6, 2.0e4  # primary lateral, per bogie
K_S_N_PER_M = 3.0e5  # secondary lateral springs, per bogie
BOGIE_SPACING_M = 17.5
EXCITATION_M, EXCITATION_WAVELENGTH_M = 0.003, 20.0  # assumed: 3 mm, 20 m roller alignment
OFF_STATE_NS_PER_M = 5.0e3  # fail-safe: the dampers' off-state (0 A) viscous rate, assumed
DAMPERS = ["front_bogie_left", "front_bogie_right", "rear_bogie_left", "rear_bogie_right"]
SUBSTEPS = 10


class LateralRig(Node):
    def __init__(self) -> None:
        super().__init__("hil_rig", namespace="/rig")
        p = self.declare_parameter
        self.lockstep = p("mode", "lockstep").value == "lockstep"
        self.period_s = p("control_period_s", 0.001).value
        self.speed_mps = p("speed_kmh", 200.0).value / 3.6
        self.max_steps = p("max_steps", 0).value
        self.lockstep_timeout_s = p("lockstep_timeout_s", 5.0).value
        self.driver_timeout_s = p("driver_timeout_s", 0.05).value
        self.sensors_subscribers = p("sensors_subscribers", 2).value  # controller + driver
        self.run_id = p("run_id", 0).value or secrets.randbits(63) or 1
        self.sensors_pub = self.create_publisher(RigSensors, "sensors", LOOP_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", DEFAULT_QOS)
        self.diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", DEFAULT_QOS)
        self.create_subscription(DamperForce, "damper_force", self.on_force, LOOP_QOS)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(0.05, self.supervise, clock=steady)
        self.create_timer(1.0, lambda: self.diagnose(self.error), clock=steady)
        self.x = [0.0] * 6  # y_carbody, y_front_bogie, y_rear_bogie and their rates
        self.k = 0  # step index of the reading published last
        self.force_n = [0.0] * 4  # applied during the next step
        self.started = False
        self.sent_wall = self.force_wall = time.monotonic()
        self.error = ""  # non-empty: ERROR on /diagnostics
        self.exit_code: int | None = None

    # ---------------------------------------------------------------- the plant
    def roller_y(self, t_s: float, delay_s: float) -> float:
        s = self.speed_mps * (t_s - delay_s)
        return EXCITATION_M * math.sin(2 * math.pi * s / EXCITATION_WAVELENGTH_M) if s > 0 else 0.0

    def accelerations(self, x: list[float], t_s: float) -> list[float]:
        yc, yb1, yb2, vc, vb1, vb2 = x
        f_front, f_rear = self.force_n[0] + self.force_n[1], self.force_n[2] + self.force_n[3]
        delay = BOGIE_SPACING_M / self.speed_mps
        out = []
        for yb, vb, f, d in ((yb1, vb1, f_front, 0.0), (yb2, vb2, f_rear, delay)):
            primary = -K_P_N_PER_M * (yb - self.roller_y(t_s, d)) - C_P_NS_PER_M * vb
            out.append((primary + K_S_N_PER_M * (yc - yb) + f) / M_B_KG)  # bogie gets +F
        carbody = -K_S_N_PER_M * (2 * yc - yb1 - yb2) - (f_front + f_rear)  # carbody gets -F
        return [carbody / M_C_KG, *out]

    def step(self) -> None:
        """One control period, semi-implicit Euler sub-steps, the held force constant."""
        h = self.period_s / SUBSTEPS
        for j in range(SUBSTEPS):
            a = self.accelerations(self.x, self.k * self.period_s + j * h)
            v = [self.x[3 + i] + h * a[i] for i in range(3)]
            self.x = [self.x[i] + h * v[i] for i in range(3)] + v
        self.k += 1

    def publish_reading(self) -> None:
        yc, yb1, yb2, vc, vb1, vb2 = self.x
        ac, ab1, ab2 = self.accelerations(self.x, self.k * self.period_s)
        msg = RigSensors()
        msg.header.frame_id = "rig"
        msg.header.stamp.sec, nanosec = divmod(self.k * round(self.period_s * 1e9), 10**9)
        msg.header.stamp.nanosec = nanosec
        msg.run_id, msg.step_index, msg.roller_speed = self.run_id, self.k, self.speed_mps
        msg.bogie_frame_accel_locations = [
            "front_bogie_front_end", "front_bogie_rear_end",
            "rear_bogie_front_end", "rear_bogie_rear_end",
        ]  # fmt: skip
        msg.bogie_frame_lateral_accel = [ab1, ab1, ab2, ab2]  # no bogie yaw in this plant
        msg.carbody_accel_locations = ["front", "centre", "rear"]
        msg.carbody_lateral_accel = [ac, ac, ac]
        msg.damper_names = DAMPERS
        msg.damper_stroke = [yc - yb1, yc - yb1, yc - yb2, yc - yb2]
        msg.damper_stroke_rate = [vc - vb1, vc - vb1, vc - vb2, vc - vb2]
        self.reading = msg
        self.sensors_pub.publish(msg)
        self.sent_wall = time.monotonic()
        self.clock_pub.publish(ClockMsg(clock=msg.header.stamp))
        if self.max_steps and self.k >= self.max_steps:
            self.exit_code = 0

    # ---------------------------------------------------------------- the loop
    def on_force(self, msg: DamperForce) -> None:
        if msg.run_id != self.run_id or len(msg.force) != 4:
            return  # another run's, or malformed
        if not all(math.isfinite(f) for f in msg.force):
            return
        if self.lockstep:
            if msg.answers_step_index != self.k or self.exit_code is not None:
                return  # a duplicate or stale answer: step k was already taken
            self.force_n, self.force_wall = list(msg.force), time.monotonic()
            self.step()
            self.publish_reading()
        elif msg.answers_step_index <= self.k:  # real time: hold the newest
            self.force_n, self.force_wall = list(msg.force), time.monotonic()
            self.error = ""

    def supervise(self) -> None:
        now = time.monotonic()
        if not self.started:  # wait for the controller and the driver
            topic = self.resolve_topic_name("damper_force")
            if (
                self.sensors_pub.get_subscription_count() >= self.sensors_subscribers
                and self.count_publishers(topic) >= 1
            ):
                self.started = True
                self.force_wall = now
                self.publish_reading()
                if not self.lockstep:
                    self.create_timer(
                        self.period_s, self.tick, clock=Clock(clock_type=ClockType.STEADY_TIME)
                    )
            return
        if not self.lockstep:
            return
        if now - self.force_wall > self.lockstep_timeout_s:
            self.diagnose(
                f"no damper force answering step {self.k} within "
                f"{self.lockstep_timeout_s} s (lockstep timeout)"
            )
            self.exit_code = 1
        elif now - self.sent_wall > 0.2:
            self.sensors_pub.publish(self.reading)  # ask again: answers must be idempotent
            self.sent_wall = now

    def tick(self) -> None:
        """real time: one step per timer period with the newest force (zero-order hold)."""
        if time.monotonic() - self.force_wall > self.driver_timeout_s:
            # driver silent: the dampers are still there, passive-off
            rates = self.reading.damper_stroke_rate
            self.force_n = [OFF_STATE_NS_PER_M * v for v in rates]
            if not self.error:
                self.error = "driver silent: applying the off-state (0 A) damper force"
                self.diagnose(self.error)
        self.step()
        self.publish_reading()

    def diagnose(self, error: str = "") -> None:
        status = DiagnosticStatus(
            level=DiagnosticStatus.ERROR if error else DiagnosticStatus.OK,
            name="hil_rig: loop",
            message=error or "running",
            hardware_id=self.get_fully_qualified_name(),
            values=[
                KeyValue(key="step_index", value=str(self.k)),
                KeyValue(key="run_id", value=str(self.run_id)),
            ],
        )
        self.diag_pub.publish(DiagnosticArray(status=[status]))


def main() -> int:
    rclpy.init()
    node = LateralRig()
    try:
        while rclpy.ok() and node.exit_code is None:
            rclpy.spin_once(node, timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return node.exit_code or 0


if __name__ == "__main__":
    sys.exit(main())
