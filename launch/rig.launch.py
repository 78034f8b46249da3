"""Start the roller-rig hardware loop as three processes on a full ROS 2 Jazzy install.

    ros2 launch roller_rig rig.launch.py [params_file:=FILE] [mode:=lockstep|realtime]
                                         [namespace:=/rig] [vehicle:=high_speed_train]
                                         [excitation:=startup_sinusoid]
                                         [start_rig_sim:=true] [start_damper_ctrl:=true]
                                         [start_current_driver:=true]
                                         [sensors_subscribers:=N]

rig_bringup (roller_rig's own, runs without the ros2 CLI) mirrors these choices:
the same parameter file, mode to rig_sim and current_driver, vehicle and excitation to
rig_sim, use_sim_time on damper_ctrl and current_driver. ``start_<node>:=false`` leaves
a node out for a hardware-in-the-loop substitute (docs/hil.md; rig_bringup
``--no-<node>``); rig_sim's lock-step start then waits for the started /rig/sensors
readers plus one substitute per left-out reader, or ``sensors_subscribers`` (e.g. 1 for
a substitute driver that measures its strokes itself). DDS discovery defaults to this
machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST unless already set). The namespace
default /rig is also the executables' own (``ros2 run roller_rig rig_sim`` publishes
/rig/sensors), so a node started by hand joins a launched loop.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from rig_loop.composition import (
    NODES,
    SENSOR_READERS,
    STARTUP_EXCITATION,
    sensors_subscribers,
)


def _switched_on(name: str, context) -> bool:
    return LaunchConfiguration(f"start_{name}").perform(context).lower() in ("true", "1")


def _sensors_subscribers(context) -> int | None:
    """rig_sim's lock-step wait (rig_loop.composition.sensors_subscribers): the argument if
    given; else, with a reader left out, the started readers plus a substitute for each
    left out; None (the parameter file's value) when all are started."""
    given = LaunchConfiguration("sensors_subscribers").perform(context)
    if given:
        return int(given)
    started = tuple(node for node in NODES if _switched_on(node, context))
    if all(node in started for node in SENSOR_READERS):
        return None
    return sensors_subscribers(started)


def generate_launch_description() -> LaunchDescription:
    default_params = os.path.join(get_package_share_directory("roller_rig"), "config", "rig.yaml")
    params_file = LaunchConfiguration("params_file")
    mode = LaunchConfiguration("mode")
    namespace = LaunchConfiguration("namespace")
    LaunchConfiguration("vehicle")
    LaunchConfiguration("excitation")
    switches = [
        DeclareLaunchArgument(
            f"start_{node}",
            default_value="true",
            description=f"start {node}; false leaves it out for a substitute (docs/hil.md)",
        )
        for node in NODES
    ]
    return LaunchDescription(
        [
            DeclareLaunchArgument(
                "params_file",
                default_value=default_params,
                description="ROS 2 parameter file for the three nodes",
            ),
            DeclareLaunchArgument(
                "mode", default_value="lockstep", description="lockstep (deterministic) or realtime"
            ),
            DeclareLaunchArgument(
                "namespace", default_value="/rig", description="namespace of the loop topics"
            ),
            DeclareLaunchArgument(
                "vehicle",
                default_value="high_speed_train",
                description="vehicle name (config/vehicles/) or YAML file",
            ),
            DeclareLaunchArgument(
                "excitation",
                default_value=STARTUP_EXCITATION,
                description="roller excitation (config/excitation/ name, file or inline "
                "mapping); the default is small and moves every signal; none: a still rig",
            ),
            DeclareLaunchArgument(
                "sensors_subscribers",
                default_value="",
                description="lock-step: /rig/sensors readers rig_sim waits for ('': the "
                "started readers plus one substitute per left-out reader)",
            ),
            *switches,
            SetEnvironmentVariable(
                "ROS_AUTOMATIC_DISCOVERY_RANGE",
                EnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", default_value="LOCALHOST"),
            ),
            Node(
                package="roller_rig",
                executable="current_driver",
                name="current_driver",
                namespace=namespace,
                output="screen",
                parameters=[params_file, {"mode": mode, "use_sim_time": True}],
                condition=IfCondition(LaunchConfiguration("start_current_driver")),
            ),
            Node(
                package="roller_rig",
                executable="damper_ctrl",
                name="damper_ctrl",
                namespace=namespace,
                output="screen",
                parameters=[params_file, {"use_sim_time": True}],
                condition=IfCondition(LaunchConfiguration("start_damper_ctrl")),
            ),
            OpaqueFunction(function=_rig_sim_node),
        ]
    )


def _rig_sim_node(context) -> list:
    """rig_sim, with sensors_subscribers only when the switches changed what it waits for."""
    if not _switched_on("rig_sim", context):
        return []
    overrides = {
        "mode": LaunchConfiguration("mode"),
        "vehicle": LaunchConfiguration("vehicle"),
        "excitation": LaunchConfiguration("excitation"),
    }
    wait = _sensors_subscribers(context)
    if wait is not None:
        overrides["sensors_subscribers"] = wait
    return [
        Node(
            package="roller_rig",
            executable="rig_sim",
            name="rig_sim",
            namespace=LaunchConfiguration("namespace"),
            output="screen",
            parameters=[LaunchConfiguration("params_file"), overrides],
        )
    ]
