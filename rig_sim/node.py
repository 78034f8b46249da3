"""rig_sim node: the vehicle standing on the rollers. Owns time; publishes what the rig's
sensors measure and takes the damper forces back (DESIGN.md §4-§5).

Wiring: /rig/damper_force → RigStation → /rig/sensors, /rig/state, /clock, /diagnostics.

Threads: the damper forces arrive on the subscription lane (ros_support.SubscriptionLane);
in lockstep the step runs there, right after its force. In realtime a stepping thread of
its own paces the steps to absolute deadlines (RealtimeSchedule) and publishes, while the
lane only stores each force in the zero-order-hold slot. Timers, services and parameters
run on rclpy's executor. Everything that touches the station holds ``loop_lock``.
"""

from __future__ import annotations

import contextlib
import copy
import gc
import sys
import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future
from roller_rig_msgs.msg import DamperForce, RecorderProgress, RigSensors, RigState
from rosgraph_msgs.msg import Clock as ClockMsg

from rig_common.parameter_spec import DEFAULT_NAMESPACE
from rig_loop.composition import build_rig
from rig_ros_common import ros_support as ros
from rig_ros_common.loop_peers import PublisherCensus, RecorderGate
from rig_sim.core.rig_station import PARAMETERS, RealtimeSchedule, stepping_placement

# lockstep start: the force publishers unchanged this long [s]; 4 periods of the loopback
# profile's 0.25 s participant announcements (config/dds/fastdds_localhost.xml), within
# which a participant already running is found (measured 0.12-0.37 s)
PAIRING_SETTLE_S = 1.0


class RigSimNode(Node):
    def __init__(self, **node_options) -> None:
        """``node_options`` go to rclpy's Node (context, namespace, parameter_overrides); the
        namespace defaults to /rig, and a ``__ns`` remapping (``--ros-args -r __ns:=/x``)
        overrides either."""
        node_options.setdefault("namespace", DEFAULT_NAMESPACE)
        super().__init__("rig_sim", **node_options)
        self.values = ros.declare_from_specs(self, PARAMETERS)
        pinning = ros.pin_process(self.values["cpu_affinity"])
        self.station = build_rig(self.values)
        self.lockstep = self.values["mode"] == "lockstep"
        self.period_s = self.values["control_period_s"]

        self.loop_lock = threading.Lock()
        self.add_on_set_parameters_callback(
            ros.locked(self.loop_lock, ros.on_set_validator(PARAMETERS, self._apply, self.values))
        )

        self.sensors_pub = self.create_publisher(RigSensors, "sensors", ros.LOOP_QOS)
        self.state_pub = self.create_publisher(RigState, "state", ros.STATE_QOS)
        self.clock_pub = self.create_publisher(ClockMsg, "/clock", ros.CLOCK_QOS)
        self.diagnostics_pub = self.create_publisher(
            ros.DiagnosticArray, "/diagnostics", ros.DIAGNOSTICS_QOS
        )
        self.create_subscription(
            DamperForce,
            "damper_force",
            self._on_force_bytes,  # takes loop_lock itself, only for an answer of this run
            ros.ANSWER_SUBSCRIPTION_QOS,
            raw=True,  # the run id is read from the bytes: a flood is cheap to reject
        )
        self.recorders = RecorderGate(
            self.values["recorders"] if self.lockstep else 0, self.values["recorder_max_lag_steps"]
        )
        if self.recorders.expected:
            self.create_subscription(
                RecorderProgress,
                "recorder_progress",
                ros.locked(self.loop_lock, self._on_recorder_progress),
                ros.LOOP_QOS,
            )
        self.force_topic = self.resolve_topic_name("damper_force")
        self.sensors_topic = self.resolve_topic_name("sensors")
        self.recorder_topic = self.resolve_topic_name("recorder_progress")
        self.census = PublisherCensus(
            self.values["paired_driver"], self.get_fully_qualified_name(), self.force_topic
        )
        self._publish_pending = False  # lockstep: a step waiting for the recorders
        self._force_gids: tuple[str, ...] = ()
        self._force_gids_since = time.monotonic()

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(
            self.values["diagnostics_period_s"], self._publish_diagnostics, clock=steady
        )
        self.started = False
        self.start_wall = time.monotonic()
        self._next_wait_report = self.start_wall + 5.0
        self.last_progress_wall = self.start_wall
        self.first_step_wall = time.monotonic()
        self.schedule: RealtimeSchedule | None = None
        self.scheduling = "normal"
        self._stepper: threading.Thread | None = None
        self._stopping = False
        self.finished = Future()  # result: the exit code; main() spins until it completes
        self._sensors_msg, self._state_msg = self._new_messages()
        self._clock_msg = ClockMsg()
        if self.lockstep:
            self.create_timer(
                0.05, ros.locked(self.loop_lock, self._lockstep_supervisor), clock=steady
            )
        else:  # once: the stepping thread starts on the first tick (the timer is cancelled)
            self._start_timer = self.create_timer(
                0.05, ros.locked(self.loop_lock, self._wait_for_peers), clock=steady
            )
        self.get_logger().info(
            f"run {self.station.run_id}: {self.values['vehicle']} at "
            f"{self.values['speed_kmh']} km/h, {self.values['mode']}, "
            f"{len(self.station.simulator.damper_names)} MR dampers, {pinning}"
        )

    # ------------------------------------------------------------------ parameters
    def _apply(self, name: str, value) -> None:
        if name == "speed_kmh":
            self.station.simulator.speed_mps = value / 3.6
        self.values[name] = value

    # ------------------------------------------------------------------ lockstep
    def _missing_peers(self, force_publishers: list) -> list[str]:
        """(lockstep start) What the run still waits for, in words; empty when all is there.
        ``force_publishers``: the graph's publishers of /rig/damper_force."""
        counts = (
            (
                "sensors subscribers",
                self.sensors_pub.get_subscription_count(),
                self.values["sensors_subscribers"],
            ),
            (
                "state subscribers",
                self.state_pub.get_subscription_count(),
                self.values["state_subscribers"],
            ),
            ("force publishers", len(force_publishers), 1),
            ("recorders", self.count_publishers(self.recorder_topic), self.recorders.expected),
        )
        missing = [f"{what} {have} of {wanted}" for what, have, wanted in counts if have < wanted]
        if not self.census.paired_present(force_publishers):
            missing.append(f"paired_driver {self.values['paired_driver']}")
        return missing

    def _report_waiting(self, now: float, missing: list[str]) -> None:
        """(lockstep start) Say what the run waits for, 5 s after start and then every
        30 s: a substitute that never matches is named, not waited for in silence."""
        if now < self._next_wait_report:
            return
        self._next_wait_report = now + 30.0
        self.get_logger().info(
            f"waiting {now - self.start_wall:.0f} s to start: " + ", ".join(missing)
        )

    def _force_publishers_settled(self, force_publishers: list, now: float) -> bool:
        """(lockstep start) The set of force publishers has not changed for
        PAIRING_SETTLE_S: discovery reports participants one by one, and pairing with the
        first one seen would miss a second one that refuses the run."""
        gids = tuple(sorted(str(info.endpoint_gid) for info in force_publishers))
        if gids != self._force_gids:
            self._force_gids, self._force_gids_since = gids, now
        return now - self._force_gids_since >= PAIRING_SETTLE_S

    def _pair_driver(self, force_publishers: list) -> str:
        """(lockstep start) '' if the force publishers allow a run, else why not."""
        self.census.update(force_publishers)
        return self.census.refusal()

    def _lockstep_supervisor(self) -> None:
        if self.finished.done():
            return
        now = time.monotonic()
        if not self.started:
            force_publishers = self.get_publishers_info_by_topic(self.force_topic)
            missing = self._missing_peers(force_publishers)
            settled = self._force_publishers_settled(force_publishers, now)
            if not missing and settled:
                refusal = self._pair_driver(force_publishers)
                if refusal:
                    self._fail(refusal)
                    return
                self.started = True
                gc.freeze()  # start-up's objects (imports, kernels) out of the collector's way
                self.last_progress_wall = now
                self._publish_step()
            elif now - self.start_wall > self.values["startup_timeout_s"]:
                self._fail(
                    f"not started after {self.values['startup_timeout_s']} s: missing "
                    + (", ".join(missing) or "a settled set of force publishers")
                )
            elif missing:
                self._report_waiting(now, missing)
            return
        waited = now - self.last_progress_wall
        # The first answer also covers the peers' warm-up (imports, JIT-compiled kernels).
        allowed = self.values[
            "startup_timeout_s" if self.station.step_index == 0 else "lockstep_timeout_s"
        ]
        if waited > allowed:
            waiting_for = (
                self.recorders.lagging(self.station.step_index)
                if self._publish_pending
                else f"no damper force answering step {self.station.step_index}"
            )
            self._fail(f"{waiting_for} within {allowed} s (lockstep timeout)")
        elif waited > 0.2 and not self._publish_pending:
            self.sensors_pub.publish(self._sensors_msg)  # ask again: peers answer repeats

    def _on_force_bytes(self, serialized: bytes) -> None:
        """A force as bytes, read without deserialising. A foreign one is counted without
        loop_lock (the run id never changes during a run), so a flood of them cannot hold
        the stepping thread up; the rest is checked content first, then sequence."""
        fields = ros.damper_force_fields(serialized)
        if fields is None or fields[0] != self.station.run_id:
            self.station.reject_foreign_run(None if fields is None else fields[0])
            return
        run_id, answers_step_index, force, watchdog_active = fields
        with self.loop_lock:
            if self.finished.done():
                return
            now = time.monotonic()
            advanced = self.station.on_force(
                answers_step_index, force, now, run_id=run_id, watchdog_active=watchdog_active
            )
            if advanced:
                self._after_force_step(now)

    def _after_force_step(self, now: float) -> None:
        """(lockstep, lock held) A force advanced the rig: publish, or hold for recorders."""
        self.last_progress_wall = now
        if self.station.divergence is not None:
            self._fail(self._divergence_text())
            return
        if self.recorders.allows(self.station.step_index):
            self._after_step()
        else:
            self._publish_pending = True

    def _on_recorder_progress(self, msg: RecorderProgress) -> None:
        """lockstep: a recorder acknowledged a step; publish a step held for it."""
        if msg.run_id != self.station.run_id or self.finished.done():
            return
        self.recorders.acknowledge(msg.recorder, msg.step_index)
        if self._publish_pending and self.recorders.allows(self.station.step_index):
            self._publish_pending = False
            self.last_progress_wall = time.monotonic()
            self._after_step()

    def _divergence_text(self) -> str:
        divergence = self.station.divergence
        return f"{divergence.reason} (last finite state: step {divergence.last_finite_step})"

    # ------------------------------------------------------------------ realtime
    def _wait_for_peers(self) -> None:
        # each tick of rclpy's executor cost ~2 ms of Python here (py-spy, issue 18 item 4):
        # a 20 Hz timer left running took ~5 % of a core from the stepping thread
        self._start_timer.cancel()
        if self.started:
            return
        self.started = True  # realtime runs with or without peers: the fail-safe covers them
        self._stepper = threading.Thread(target=self._realtime_loop, name="rig_sim_stepping")
        self._stepper.daemon = True
        self._stepper.start()

    def _realtime_loop(self) -> None:
        """The stepping thread: step k runs at start + k·T (T = period / realtime_factor)
        and must be done by start + (k+1)·T; see RealtimeSchedule for the catch-up and
        skip policy and how misses are counted."""
        # A thread waiting for the GIL gets it after at most this long (default 5 ms),
        # e.g. while the executor thread builds /diagnostics.
        sys.setswitchinterval(2e-4)
        gc.freeze()
        self.scheduling = self._place_stepping()
        wall_period = self.period_s / self.values["realtime_factor"]
        lock = self.loop_lock
        with lock:
            start = time.monotonic()
            self.start_wall = start
            self.schedule = RealtimeSchedule(
                wall_period, start, self.values["realtime_max_catch_up"]
            )
            self.station.start_clock(start)
            self._publish_step()
        schedule = self.schedule
        try:
            while not self._stopping and not self.finished.done():
                schedule.sleep_until_due()
                with lock:
                    if self._stopping or self.finished.done():
                        break
                    started = time.monotonic()
                    self.station.tick(started)
                    if self.station.divergence is not None:
                        # stays up: ERROR on /diagnostics with the last finite state
                        self.get_logger().error(self._divergence_text())
                        break
                    self._after_step(schedule, started)
        except Exception as error:  # noqa: BLE001 - ends the run, re-raised by main()
            if not self.finished.done() and self.context.ok():
                self.finished.set_exception(error)

    def _place_stepping(self) -> str:
        """(stepping thread) Pin and raise the stepping as stepping_placement decides;
        what was set, for /diagnostics."""
        import os

        priority = self.values["realtime_priority"]
        nodes = len(self.executor.get_nodes()) if self.executor is not None else 1
        placement = stepping_placement(
            priority, self.values["cpu_affinity"], sorted(os.sched_getaffinity(0)), nodes
        )
        if placement.confine_to:
            ros.pin_process(placement.confine_to)
        if not placement.fifo:
            self.get_logger().info(f"realtime scheduling: {placement.note}")
            return placement.note
        scheduling = realtime_scheduling(priority)
        if scheduling.startswith("normal"):
            self.get_logger().warn(f"realtime scheduling not available: {scheduling}")
            return scheduling
        where = f"; {placement.note}" if placement.note else ""
        self.get_logger().info(f"realtime scheduling: {scheduling}{where}")
        return scheduling + where

    def timing_summary(self) -> str:
        """One line on loop timing, printed at the end of a run (bench/bench_ros.py reads it)."""
        wall = time.monotonic() - self.first_step_wall
        steps = self.station.step_index
        if self.lockstep:
            return f"lockstep: {steps} steps in {wall:.3f} s = {steps / wall:.1f} steps/s"
        return self.schedule.summary(1 / self.period_s) if self.schedule else "realtime: no steps"

    # ------------------------------------------------------------------ publishing
    def _after_step(self, schedule: RealtimeSchedule | None = None, started_s=0.0) -> None:
        max_steps = self.values["max_steps"]
        self._publish_step()
        if schedule is not None:
            schedule.record(started_s, time.monotonic())
        if max_steps and self.station.step_index >= max_steps:
            self.get_logger().info(self.timing_summary())
            self.finished.set_result(0)

    def _new_messages(self) -> tuple[RigSensors, RigState]:
        sensors = sensors_message(self.station.reading)
        sim = self.station.simulator
        state = RigState(
            dof_names=list(sim.dof_names),
            wheelset_names=list(sim.wheelset_names),
            damper_names=list(sim.damper_names),
        )
        state.header.frame_id = FRAME_ID
        return sensors, state

    def _publish_step(self) -> None:
        """Sensors first (the peers' answer waits for it), then /clock and /rig/state."""
        reading = self.station.reading
        k = reading.step_index
        if k == 0:
            self.first_step_wall = time.monotonic()
        stamp = step_stamp(k, self.period_s)
        sensors = self._sensors_msg
        fill_sensors(sensors, reading, self.station.run_id, stamp)
        self.sensors_pub.publish(sensors)
        every = self.values["clock_publish_every"]
        if k % every == 0:
            clock = self._clock_msg
            clock.clock.sec, clock.clock.nanosec = stamp
            self.clock_pub.publish(clock)
        every = self.values["state_publish_every"]
        # Nobody matched: the volatile sample would reach no one, skip building it.
        if every and k % every == 0 and self.state_pub.get_subscription_count():
            self.state_pub.publish(self._fill_state(stamp))

    def _fill_state(self, stamp: tuple[int, int]) -> RigState:
        snapshot = self.station.simulator.state()
        state = self._state_msg
        state.header.stamp.sec, state.header.stamp.nanosec = stamp
        state.run_id = self.station.run_id
        state.step_index = snapshot.step_index
        state.speed = snapshot.speed_mps
        state.distance = float(snapshot.distance_m)
        state.position = ros.to_float_array(snapshot.positions)
        state.velocity = ros.to_float_array(snapshot.velocities)
        state.excitation_lateral = ros.to_float_array(snapshot.excitation_lateral_m)
        state.excitation_cross_level = ros.to_float_array(snapshot.excitation_cross_level_rad)
        state.lateral_contact_force = ros.to_float_array(snapshot.lateral_contact_force_n)
        state.damper_force = ros.to_float_array(self.station.applied_force_n)
        return state

    # ------------------------------------------------------------------ lifecycle
    def destroy_node(self) -> None:
        self._stopping = True
        if self._stepper is not None and self._stepper is not threading.current_thread():
            self._stepper.join(timeout=5.0)
        if self.finished.done():  # the final ERROR (a timeout, a divergence) must arrive
            with contextlib.suppress(Exception):
                self.diagnostics_pub.wait_for_all_acked(Duration(seconds=1.0))
        super().destroy_node()

    # ------------------------------------------------------------------ health
    def _fail(self, why: str) -> None:
        """(with ``loop_lock`` held) ERROR on /diagnostics, then end the run with exit code 1."""
        self.get_logger().error(why)
        self._send_diagnostics(*self._diagnostics_snapshot(error=why))
        self.finished.set_result(1)

    def _publish_diagnostics(self) -> None:
        """The diagnostics timer: values under the lock, the census of the loop topics'
        publishers, the hunting check and the message outside it, so a realtime step never
        waits for them."""
        self.census.update(
            self.get_publishers_info_by_topic(self.force_topic),
            self.get_publishers_info_by_topic(self.sensors_topic),
            pair=self.started,
        )
        with self.loop_lock:
            snapshot = self._diagnostics_snapshot()
        self._send_diagnostics(*snapshot)

    def _diagnostics_snapshot(self, error: str = ""):
        station = self.station
        intruders = self.census.intruders()
        errors = [
            text
            for text in (
                error,
                station.divergence is not None and self._divergence_text(),
                station.fail_safe_active
                and "current_driver silent: applying the off-state (0 A) damper force",
                station.driver_watchdog_active
                and "damper_ctrl silent: current_driver's watchdog holds the coils at 0 A "
                "(passive-off)",
                intruders,
            )
            if text
        ]
        level, message = ros.OK, "running"
        if errors:  # every fault at once: one can hide behind another
            level, message = ros.ERROR, "; ".join(errors)
        elif not self.started:
            level, message = ros.WARN, "waiting for damper_ctrl and current_driver"
        elif station.counters.rejected_total:
            level, message = ros.WARN, f"rejected {station.counters.rejected_total} force messages"
        schedule = self.schedule
        values = {
            "mode": self.values["mode"],
            "run_id": station.run_id,
            "paired_driver": self.census.paired_description(),
            "foreign_publishers": intruders,
            "step_index": station.step_index,
            "sim_time_s": f"{station.step_index * self.period_s:.6f}",
            "speed_kmh": f"{station.simulator.speed_mps * 3.6:.3f}",
            "fail_safe_active": station.fail_safe_active,
            "fail_safe_entries": station.fail_safe_entries,
            "longest_driver_silence_ms": round(station.longest_driver_silence_s * 1e3, 1),
            "longest_answer_lag_steps": station.longest_answer_lag_steps,
            "deadline_misses": schedule.misses if schedule else 0,
            "skipped_periods": schedule.skipped if schedule else 0,
            "worst_lateness_ms": f"{schedule.worst_lateness_s * 1e3 if schedule else 0.0:.3f}",
            "scheduling": self.scheduling,
            "driver_watchdog_active": station.driver_watchdog_active,
            "diverged": station.divergence is not None,
        }
        if station.divergence is not None:
            values["last_finite_step"] = station.divergence.last_finite_step
            values["last_finite_position"] = ",".join(
                f"{name}={value:.6g}"
                for name, value in zip(
                    station.simulator.dof_names,
                    station.divergence.last_finite_position,
                    strict=True,
                )
            )
        if self.recorders.expected:
            values["recorders_acknowledged"] = self.recorders.describe()
        values.update({f"force_{k}": v for k, v in station.counters.as_dict().items()})
        hunting = copy.deepcopy(station.hunting)  # checked outside the lock
        return level, message, values, hunting, station.simulator.speed_mps

    def _send_diagnostics(self, level, message, values, hunting_monitor, speed_mps) -> None:
        statuses = [
            ros.diagnostic_status(
                "rig_sim: loop", self.get_fully_qualified_name(), level, message, values
            )
        ]
        if hunting_monitor is not None:
            hunting = hunting_monitor.check(speed_mps)
            h_level = ros.ERROR if hunting.alarm else ros.OK
            h_message = (
                "HUNTING: bogie-frame lateral acceleration above the EN 14363 limit"
                if hunting.alarm
                else ("stable" if hunting.evaluated else "collecting 100 m of signal")
            )
            statuses.append(
                ros.diagnostic_status(
                    "rig_sim: hunting alarm",
                    self.get_fully_qualified_name(),
                    h_level,
                    h_message,
                    {
                        "alarm": hunting.alarm,
                        "evaluated": hunting.evaluated,
                        "worst_rms_mps2": f"{hunting.worst_rms_mps2:.4f}",
                        "limit_mps2": f"{hunting.limit_mps2:.4f}",
                        "f0_hz": f"{hunting.f0_hz:.3f}",
                        "location": hunting.location,
                    },
                )
            )
        self.diagnostics_pub.publish(ros.diagnostic_array(self, statuses))


def realtime_scheduling(priority: int) -> str:
    """(in the stepping thread) SCHED_FIFO at ``priority`` for every thread of this process
    (the lane and DDS's receive threads carry the forces in and hold the GIL the stepping
    thread needs) and ``priority + 1`` for the calling stepping thread, as ros2_control's
    controller manager does; returns what was set (``normal: reason`` where the OS refuses).
    """
    import os

    if priority <= 0:
        return "normal (realtime_priority 0)"
    try:
        me = threading.get_native_id()
        for tid in os.listdir("/proc/self/task"):
            os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(priority))
        os.sched_setscheduler(me, os.SCHED_FIFO, os.sched_param(priority + 1))
    except (OSError, AttributeError) as error:
        return f"normal: {error}"
    return f"SCHED_FIFO {priority}"


FRAME_ID = "rig"


def sensors_message(reading) -> RigSensors:
    """The RigSensors rig_sim fills every step, with the run's fixed layout (names) set."""
    sensors = RigSensors(
        bogie_frame_accel_locations=list(reading.bogie_frame_accel_locations),
        carbody_accel_locations=list(reading.carbody_accel_locations),
        damper_names=list(reading.damper_names),
    )
    sensors.header.frame_id = FRAME_ID
    return sensors


def fill_sensors(sensors: RigSensors, reading, run_id: int, stamp: tuple[int, int]) -> None:
    """A step's values into ``sensors`` (from :func:`sensors_message`); ``stamp`` (sec,
    nanosec) of its simulation time."""
    sensors.header.stamp.sec, sensors.header.stamp.nanosec = stamp
    sensors.run_id = run_id
    sensors.step_index = reading.step_index
    sensors.roller_speed = reading.roller_speed_mps
    sensors.bogie_frame_lateral_accel = ros.to_float_array(reading.bogie_frame_lateral_accel)
    sensors.carbody_lateral_accel = ros.to_float_array(reading.carbody_lateral_accel)
    sensors.damper_stroke = ros.to_float_array(reading.damper_stroke)
    sensors.damper_stroke_rate = ros.to_float_array(reading.damper_stroke_rate)


def step_stamp(step_index: int, period_s: float) -> tuple[int, int]:
    """Simulation time k·period as (sec, nanosec), exact in integer nanoseconds."""
    nanoseconds = step_index * round(period_s * 1e9)
    return nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000


def main(args: list[str] | None = None) -> int:
    return ros.run_node(RigSimNode, "rig_sim", args)


if __name__ == "__main__":
    sys.exit(main())
