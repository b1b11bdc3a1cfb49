"""``ros2 launch clutch_tcu clutch_graph.launch.py [scenario:=launch1] [engagements:=N]``

The node graph of issue #5 for users of a sourced ROS 2 Jazzy install (colcon build):
``plant_node`` (vehicle/driveline + FE truth, publishes /clock), ``tcu_node`` (mMPC) and
``thermal_node`` (ROM observer), each with its own YAML (``config/<node>.yaml``) and the
ROS-layer ``config/graph.yaml``.  ``record:=true`` adds ``ros2 bag record`` (MCAP) of
every topic; the plant then also waits for the recorder (``rosbag2_recorder``) before its
first step.  The
launch ends when the plant has run the manoeuvre.

Without ROS 2 installed (the pip ``.venv``), ``clutch run`` does the same with its own
process-group launcher and a rosbags writer (``clutch_ros/graph_run.py``).
"""

import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, ExecuteProcess, RegisterEventHandler,
                            SetEnvironmentVariable)
from launch.conditions import IfCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import Node
from launch_ros.substitutions import FindPackageShare


def _run_defaults(cfg_dir):
    """``scenario`` and ``engagements`` of the shipped graph.yaml (``/**``): their one home."""
    with open(os.path.join(cfg_dir, "graph.yaml")) as f:
        run = yaml.safe_load(f)["/**"]["ros__parameters"]
    return str(run["scenario"]), str(run["engagements"])


def generate_launch_description():
    pkg = "clutch_tcu"
    cfg = PathJoinSubstitution([FindPackageShare(pkg), "config"])
    default_scenario, default_engagements = _run_defaults(os.path.join(get_package_share_directory(pkg), "config"))
    scenario = LaunchConfiguration("scenario")
    engagements = LaunchConfiguration("engagements")
    controller = LaunchConfiguration("controller")
    realtime = LaunchConfiguration("realtime")
    record = LaunchConfiguration("record")
    bag = LaunchConfiguration("bag")
    sim_time = PythonExpression(["'", realtime, "' != 'true'"])
    # launch_ros writes dict parameters as flat dotted keys under /** of a temporary params
    # file; the nodes take those like any other layer (clutch_ros/params.py).  The shipped
    # files are the nodes' defaults already; they are passed too, so a user's copy can be
    # swapped in here.
    run_params = {"scenario": scenario, "engagements": engagements}
    readers = PythonExpression(["['tcu_node', 'thermal_node'] + (['rosbag2_recorder'] if '", record,
                                "' == 'true' else [])"])

    plant = Node(
        package=pkg, executable="plant_node", name="plant_node", output="screen",
        parameters=[PathJoinSubstitution([cfg, "plant.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"graph.realtime": realtime, "graph.measurement_readers": readers}])
    tcu = Node(
        package=pkg, executable="tcu_node", name="tcu_node", output="screen",
        parameters=[PathJoinSubstitution([cfg, "tcu.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"graph.realtime": realtime, "graph.controller": controller,
                                 "use_sim_time": sim_time}])
    thermal = Node(
        package=pkg, executable="thermal_node", name="thermal_node", output="screen",
        parameters=[PathJoinSubstitution([cfg, "thermal.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"use_sim_time": sim_time}])
    recorder = ExecuteProcess(
        cmd=["ros2", "bag", "record", "--all", "--storage", "mcap", "--output", bag],
        condition=IfCondition(record), output="screen")

    # Fast DDS writer heartbeat 100 ms (config/fastdds_profiles.xml explains why), unless the
    # user points FASTRTPS_DEFAULT_PROFILES_FILE elsewhere
    profiles = SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", EnvironmentVariable(
        "FASTRTPS_DEFAULT_PROFILES_FILE", default_value=PathJoinSubstitution([cfg, "fastdds_profiles.xml"])))

    return LaunchDescription([
        profiles,
        DeclareLaunchArgument("scenario", default_value=default_scenario,
                              description="shipped scenario name or path to a scenario YAML (default: graph.yaml)"),
        DeclareLaunchArgument("engagements", default_value=default_engagements,
                              description="load cycles; 0: the scenario's load_cycles (default: graph.yaml)"),
        DeclareLaunchArgument("controller", default_value="default",
                              description="mmpc | baseline | mmpc_ambient | default (clutch_tcu.controllers.DEFAULT_CONTROLLER)"),
        DeclareLaunchArgument("realtime", default_value="false",
                              description="true: wall-clock 100 Hz HIL mode; false: sim-time lockstep"),
        DeclareLaunchArgument("record", default_value="false", description="record every topic with ros2 bag"),
        DeclareLaunchArgument("bag", default_value="clutch_graph_bag", description="bag directory for record:=true"),
        thermal, tcu, recorder, plant,
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[EmitEvent(event=Shutdown(
            reason="plant_node finished the manoeuvre"))])),
    ])
