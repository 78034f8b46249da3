"""One fully populated sample of each roller_rig_msgs type, shared by publisher and checker."""

from __future__ import annotations

from roller_rig_msgs.msg import DamperCurrent, DamperForce, RecorderProgress, RigSensors, RigState

DAMPERS = ["front_bogie_left", "front_bogie_right", "rear_bogie_left", "rear_bogie_right"]


def sample(type_name: str):
    """A message of ``type_name`` with every field set to a distinctive value."""
    if type_name == "RigSensors":
        msg = RigSensors()
        msg.run_id = 9_000_000_000_000_000_001
        msg.step_index = 12345678901
        msg.roller_speed = 88.8888
        msg.bogie_frame_accel_locations = [
            "front_bogie_front_end",
            "front_bogie_rear_end",
            "rear_bogie_front_end",
            "rear_bogie_rear_end",
        ]
        msg.bogie_frame_lateral_accel = [1.5, -2.25, 3.125, -4.0625]
        msg.carbody_accel_locations = ["front", "centre", "rear"]
        msg.carbody_lateral_accel = [0.1, -0.2, 0.3]
        msg.damper_names = DAMPERS
        msg.damper_stroke = [0.001, -0.002, 0.003, -0.004]
        msg.damper_stroke_rate = [0.01, -0.02, 0.03, -0.04]
    elif type_name == "RigState":
        msg = RigState()
        msg.run_id = 9_000_000_000_000_000_002
        msg.step_index = 42
        msg.speed = 97.2
        msg.distance = 1234.5
        msg.dof_names = ["carbody.lateral", "carbody.yaw"]
        msg.position = [0.004, -0.0002]
        msg.velocity = [0.05, -0.001]
        msg.wheelset_names = ["wheelset_1", "wheelset_2"]
        msg.excitation_lateral = [0.001, 0.0005]
        msg.excitation_cross_level = [0.0001, -0.0001]
        msg.lateral_contact_force = [1500.0, -900.0]
        msg.damper_names = DAMPERS
        msg.damper_force = [100.0, -200.0, 300.0, -400.0]
    elif type_name == "DamperCurrent":
        msg = DamperCurrent()
        msg.run_id = 9_000_000_000_000_000_003
        msg.answers_step_index = 7
        msg.mode = "hybrid/on_off"
        msg.damper_names = DAMPERS
        msg.current = [0.0, 0.5, 1.0, 1.5]
    elif type_name == "DamperForce":
        msg = DamperForce()
        msg.run_id = 9_000_000_000_000_000_004
        msg.answers_step_index = 8
        msg.damper_names = DAMPERS
        msg.force = [1200.5, -3400.25, 0.0, 15000.0]
        msg.coil_current = [0.0, 0.49, 0.98, 1.47]
        msg.watchdog_active = True
    elif type_name == "RecorderProgress":
        msg = RecorderProgress()
        msg.run_id = 9_000_000_000_000_000_005
        msg.step_index = 99
        msg.recorder = "/rig/rigctl_record"
    else:
        raise ValueError(f"unknown message type {type_name!r}")
    msg.header.frame_id = "rig"
    msg.header.stamp.sec = 3
    msg.header.stamp.nanosec = 250_000_000
    return msg


MESSAGE_TYPES = {
    "RigSensors": RigSensors,
    "RigState": RigState,
    "DamperCurrent": DamperCurrent,
    "DamperForce": DamperForce,
    "RecorderProgress": RecorderProgress,
}
