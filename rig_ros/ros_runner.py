"""Run the real three-node loop in lock-step and record it like direct mode does.

``run_lockstep`` brings the three nodes up in this process (rig_bringup's default)
on a private ROS domain (so parallel campaign runs never see each other) with
loopback-only discovery, records /rig/state, /rig/sensors and /rig/damper_force
through a subscriber node, and returns the same Recording as DirectLoop.run: row k
is step k. Optionally writes every loop topic to an MCAP file.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from rig_common.parameter_spec import DEFAULT_NAMESPACE
from rig_loop.direct import Recording
from rig_ros.bringup import run_in_process
from rig_ros.mcap_io import RosMcapWriter
from rig_ros.ros_domains import release_domain_id, reserve_domain_id
from rig_ros_common.ros_support import LOOP_QOS, STATE_QOS

NAMESPACE = DEFAULT_NAMESPACE


def run_lockstep(
    parameters: dict[str, dict[str, Any]],
    n_steps: int,
    mcap_path: str | Path | None = None,
    timeout_s: float = 600.0,
) -> Recording:
    """Run ``n_steps`` through rig_sim → damper_ctrl → current_driver over DDS."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from roller_rig_msgs.msg import DamperForce, RigSensors, RigState

    values = {node: dict(params) for node, params in parameters.items()}
    values["rig_sim"].update(
        mode="lockstep",
        max_steps=n_steps,
        state_publish_every=1,
        sensors_subscribers=3,
        state_subscribers=1,
    )
    values["current_driver"]["mode"] = "lockstep"
    values["damper_ctrl"]["use_sim_time"] = values["current_driver"]["use_sim_time"] = True

    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    domain_id = reserve_domain_id(101, 200)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=domain_id)
    states: dict[int, RigState] = {}
    sensors: dict[int, RigSensors] = {}
    forces: dict[int, DamperForce] = {}
    writer = RosMcapWriter(mcap_path) if mcap_path else None
    if writer:  # the QoS the nodes publish these topics with (ros_support)
        for topic, offered in (
            ("state", STATE_QOS),
            ("sensors", LOOP_QOS),
            ("damper_force", LOOP_QOS),
        ):
            writer.offer(f"{NAMESPACE}/{topic}", [offered])
    try:
        recorder = rclpy.create_node("rig_recorder", namespace=NAMESPACE, context=context)
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

        def keep(store, key, topic):
            def callback(msg):
                store[getattr(msg, key)] = msg
                if writer:
                    writer.write(topic, msg)

            return callback

        recorder.create_subscription(
            RigState, "state", keep(states, "step_index", f"{NAMESPACE}/state"), qos
        )
        recorder.create_subscription(
            RigSensors, "sensors", keep(sensors, "step_index", f"{NAMESPACE}/sensors"), qos
        )
        recorder.create_subscription(
            DamperForce,
            "damper_force",
            keep(forces, "answers_step_index", f"{NAMESPACE}/damper_force"),
            qos,
        )
        code = run_in_process(
            values,
            NAMESPACE,
            context=context,
            extra_nodes=(recorder,),
            drained=lambda: len(states) > n_steps and len(sensors) > n_steps,
        )
        if code != 0:
            raise RuntimeError(f"the ROS loop ended with exit code {code}")
        recorder.destroy_node()
    finally:
        if writer:
            writer.close()
        rclpy.try_shutdown(context=context)
        release_domain_id(domain_id)
    return _as_recording(
        states, sensors, forces, n_steps, values["rig_sim"].get("control_period_s", 0.001)
    )


def _as_recording(states, sensors, forces, n_steps: int, period_s: float) -> Recording:
    missing = [k for k in range(n_steps) if k not in states or k not in sensors]
    if missing:
        raise RuntimeError(
            f"recorder missed {len(missing)} of {n_steps} steps (first: {missing[0]})"
        )
    first = states[0]
    record = Recording(period_s, tuple(first.dof_names), tuple(first.damper_names))
    n_dampers = len(first.damper_names)
    for k in range(n_steps):
        state, reading = states[k], sensors[k]
        record.positions.append(np.array(state.position))
        record.velocities.append(np.array(state.velocity))
        record.bogie_frame_lateral_accel.append(np.array(reading.bogie_frame_lateral_accel))
        record.carbody_lateral_accel.append(np.array(reading.carbody_lateral_accel))
        record.damper_force.append(np.array(state.damper_force))
        answer = forces.get(k - 1)
        record.coil_current.append(
            np.array(answer.coil_current) if answer is not None else np.zeros(n_dampers)
        )
        record.lateral_contact_force.append(np.array(state.lateral_contact_force))
        record.speed_mps.append(state.speed)
    return record
