"""One hop of the raw rclpy floor: relay messages between topics, nothing else.

    python -m bench.ros_relay IN_TYPE IN_TOPIC OUT_TYPE OUT_TOPIC [--origin N]
        [--rate-hz R] [--priority P] [--cpus LIST]

Three relays in a ring carry the same message types as the roller_rig loop
(RigSensors → DamperCurrent → DamperForce → RigSensors), with the same QoS and
executor; the origin starts the ring and stops after N round trips, printing the rate.
With ``--rate-hz`` the origin instead publishes N messages paced like rig_sim's realtime
stepping thread (same RealtimeSchedule, switch interval, scheduling) and prints the same
``realtime:`` line: the raw rclpy floor of realtime mode. ``--cpus`` pins the relay's
process as the nodes' ``cpu_affinity`` does. ``--fan-out`` adds the loop's other
deliveries per step (issue 18): the origin also publishes ``/b/clock`` after each
message, every relay takes it, and the DamperCurrent relay (the driver's place) also
takes the origin's RigSensors, so each step makes the loop's six deliveries, not three.
``--like-loop`` (with ``--fan-out``) also gives the origin rig_sim's work and message
sizes: each step ticks a real rig station (rig_loop.composition.build_rig, the default
parameters) under a lock and sends its reading with the names rig_sim sends, and the
force callback reads the force from its CDR bytes under the same lock, as rig_sim does.
What then remains between this ring and the loop is our nodes' own structure.
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import sys
import threading
import time

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.task import Future
from roller_rig_msgs import msg as rig_msgs

from rig_ros_common import ros_support as ros


def _sample(type_name: str):
    out = getattr(rig_msgs, type_name)()
    for name in (
        "bogie_frame_lateral_accel",
        "damper_stroke",
        "damper_stroke_rate",
        "current",
        "force",
        "coil_current",
    ):
        if hasattr(out, name):
            setattr(out, name, [0.1] * 4)
    if hasattr(out, "carbody_lateral_accel"):
        out.carbody_lateral_accel = [0.1] * 3
    return out


CLOCK_TOPIC = "/b/clock"


def _fan_out(node, args):
    """(--fan-out) The loop's extra readers: /b/clock everywhere, the sensors at the
    driver's relay; returns the origin's clock publisher (else None)."""
    from rosgraph_msgs.msg import Clock

    if not args.fan_out:
        return None
    node.create_subscription(Clock, CLOCK_TOPIC, lambda _msg: None, ros.CLOCK_QOS)
    if args.in_type == "DamperCurrent":
        node.create_subscription(rig_msgs.RigSensors, "/b/sensors", lambda _m: None, ros.LOOP_QOS)
    return node.create_publisher(Clock, CLOCK_TOPIC, ros.CLOCK_QOS) if args.origin else None


def _start_paced(node, publisher, outgoing, args, finished, clock_publisher=None) -> None:
    """Once the ring is matched: a stepping thread as rig_sim's realtime loop, publishing."""
    readers = 2 if clock_publisher else 1  # (--fan-out: the driver's relay reads it too)
    if getattr(node, "paced", None) or publisher.get_subscription_count() < readers:
        return
    if clock_publisher and clock_publisher.get_subscription_count() < 2:
        return
    if node.count_publishers(args.in_topic) < 1:
        return

    def run() -> None:
        from rig_sim.core.rig_station import RealtimeSchedule
        from rig_sim.node import realtime_scheduling

        sys.setswitchinterval(2e-4)
        gc.freeze()
        realtime_scheduling(args.priority)
        schedule = RealtimeSchedule(1.0 / args.rate_hz, time.monotonic())
        publisher.publish(outgoing)
        clock = clock_publisher.msg_type() if clock_publisher else None
        step = node.loop_step if args.like_loop else (lambda _now: None)
        lock = node.loop_lock if args.like_loop else contextlib.nullcontext()
        while schedule.steps < args.origin:
            schedule.sleep_until_due()
            with lock:  # (--like-loop) as rig_sim: step and publish under its loop lock
                started = time.monotonic()
                step(started)
                publisher.publish(outgoing)
                if clock is not None:
                    clock_publisher.publish(clock)
            schedule.record(started, time.monotonic())
        print(schedule.summary(args.rate_hz), flush=True)
        finished.set_result(0)

    node.paced = threading.Thread(target=run, daemon=True)
    node.paced.start()


def _like_loop(node, args):
    """(--like-loop) The origin's step and force callback doing rig_sim's work; returns
    the sensors message it sends, filled as rig_sim fills its own."""
    from rig_common.resources import config_dir
    from rig_loop.composition import build_rig, node_parameters
    from rig_sim.node import fill_sensors, sensors_message, step_stamp

    values = node_parameters(config_dir() / "rig.yaml", mode="realtime")["rig_sim"]
    station = build_rig(values | {"control_period_s": 1.0 / args.rate_hz})
    outgoing = sensors_message(station.reading)
    lock = threading.Lock()

    def step(now: float) -> None:  # (loop lock held)
        station.tick(now)
        reading = station.reading
        stamp = step_stamp(reading.step_index, station.simulator.control_period_s)
        fill_sensors(outgoing, reading, station.run_id, stamp)

    def on_force(serialized: bytes) -> None:
        fields = ros.damper_force_fields(serialized)
        with lock:  # a force came: the station holds its force, no fail-safe
            if fields is not None:
                station.start_clock(time.monotonic())

    node.loop_step, node.loop_lock = step, lock
    station.start_clock(time.monotonic())
    node.create_subscription(rig_msgs.DamperForce, args.in_topic, on_force, ros.LOOP_QOS, raw=True)
    return outgoing


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("in_type")
    parser.add_argument("in_topic")
    parser.add_argument("out_type")
    parser.add_argument("out_topic")
    parser.add_argument("--origin", type=int, default=0, help="start the ring, N round trips")
    parser.add_argument("--rate-hz", type=float, default=0.0, help="origin: paced, not a ring")
    parser.add_argument("--priority", type=int, default=0, help="paced: SCHED_FIFO priority")
    parser.add_argument("--cpus", default="", help="pin the process (taskset list syntax)")
    parser.add_argument("--fan-out", action="store_true", help="the loop's six deliveries")
    parser.add_argument("--like-loop", action="store_true", help="origin: rig_sim's work")
    args = parser.parse_args()
    if args.like_loop and args.origin and not (args.rate_hz and args.fan_out):
        parser.error("--like-loop (the origin's) needs --rate-hz and --fan-out")
    ros.default_to_localhost()
    ros.init_ros()  # as the nodes: SIGTERM ends the spin between callbacks
    ros.pin_process(args.cpus)
    node = rclpy.create_node(f"relay_{args.out_topic.strip('/').replace('/', '_')}")
    publisher = node.create_publisher(
        getattr(rig_msgs, args.out_type), args.out_topic, ros.LOOP_QOS
    )
    outgoing = _sample(args.out_type)
    finished = Future()
    state = {"count": 0, "start": 0.0}

    def relay(_msg) -> None:
        if args.rate_hz:
            return  # paced: the stepping thread publishes, the ring only carries
        if args.origin:
            state["count"] += 1
            if state["count"] == 1:
                state["start"] = time.monotonic()
            if state["count"] > args.origin:
                wall = time.monotonic() - state["start"]
                print(
                    f"raw floor: {args.origin} round trips in {wall:.3f} s = "
                    f"{args.origin / wall:.1f} steps/s",
                    flush=True,
                )
                finished.set_result(0)
                return
        publisher.publish(outgoing)

    if args.like_loop and args.origin:  # (the relays take it as the ring's option, unused)
        outgoing = _like_loop(node, args)
    else:
        node.create_subscription(
            getattr(rig_msgs, args.in_type), args.in_topic, relay, ros.LOOP_QOS
        )
    clock_publisher = _fan_out(node, args)
    if args.origin and args.rate_hz:
        node.create_timer(
            0.5,
            lambda: _start_paced(node, publisher, outgoing, args, finished, clock_publisher),
        )
    elif args.origin:

        def kick() -> None:
            if (
                state["count"] == 0
                and publisher.get_subscription_count() >= 1
                and node.count_publishers(args.in_topic) >= 1
            ):
                publisher.publish(outgoing)

        node.create_timer(0.5, kick)
    try:
        ros.spin_node(node, finished)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
