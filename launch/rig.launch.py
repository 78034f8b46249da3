"""Start the roller-rig hardware loop as three processes on a full ROS 2 Jazzy install.

    ros2 launch roller_rig rig.launch.py [params_file:=FILE] [mode:=lockstep|realtime]
                                         [namespace:=/rig] [vehicle:=high_speed_train]
                                         [excitation:=startup_sinusoid]
                                         [start_rig_sim:=true] [start_damper_ctrl:=true]
                                         [start_current_driver:=true]
                                         [sensors_subscribers:=N]

rig_bringup (roller_rig's own, runs without the ros2 CLI) makes the same choices, both
from rig_loop.composition: the same parameter file, each loop-wide argument to the nodes
CHOICE_TARGETS names (mode to rig_sim and current_driver, vehicle and excitation to
rig_sim), then FIXED_PARAMETERS (use_sim_time on damper_ctrl and current_driver).
``start_<node>:=false`` leaves a node out for a hardware-in-the-loop substitute
(docs/hil.md; rig_bringup ``--no-<node>``); rig_sim's lock-step start then waits for the
started /rig/sensors readers plus one substitute per left-out reader, or
``sensors_subscribers`` (e.g. 1 for a substitute driver that measures its strokes
itself). DDS discovery defaults to this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
unless already set). The namespace default /rig is also the executables' own (``ros2 run
roller_rig rig_sim`` publishes /rig/sensors), so a node started by hand joins a launched
loop.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, SetEnvironmentVariable
from launch.substitutions import EnvironmentVariable, LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription
from rig_loop.composition import (
    CHOICE_TARGETS,
    FIXED_PARAMETERS,
    NODES,
    SENSOR_READERS,
    START_ORDER,
    STARTUP_EXCITATION,
    chosen_parameters,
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
            OpaqueFunction(function=_loop_nodes),
        ]
    )


def _loop_nodes(context) -> list:
    """The started nodes, in START_ORDER, each with the parameter file and then what the
    composition sets on it; rig_sim's sensors_subscribers only when the switches changed
    what it waits for."""
    choices = {key: LaunchConfiguration(key).perform(context) for key in CHOICE_TARGETS}
    actions = []
    for node in START_ORDER:
        if not _switched_on(node, context):
            continue
        overrides = {**chosen_parameters(node, choices), **FIXED_PARAMETERS.get(node, {})}
        wait = _sensors_subscribers(context) if node == "rig_sim" else None
        if wait is not None:
            overrides["sensors_subscribers"] = wait
        actions.append(
            Node(
                package="roller_rig",
                executable=node,
                name=node,
                namespace=LaunchConfiguration("namespace"),
                output="screen",
                parameters=[LaunchConfiguration("params_file"), overrides],
            )
        )
    return actions
