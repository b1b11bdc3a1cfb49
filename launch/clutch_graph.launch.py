"""``ros2 launch clutch_tcu clutch_graph.launch.py [scenario:=launch1] [engagements:=N]``

The node graph of issue #5 for users of a sourced ROS 2 Jazzy install (colcon build):
``plant_node`` (vehicle/driveline + FE truth, publishes /clock), ``tcu_node`` (mMPC) and
``thermal_node`` (ROM observer), each with its own YAML (``config/<node>.yaml``) and the
ROS-layer ``config/graph.yaml``.  ``composed:=true`` runs the three in one process instead
(``composed_graph``, :mod:`clutch_ros.composed`: one wait set, the same topics and messages);
the separate processes are the default (HIL).  ``record:=true`` adds ``ros2 bag record`` (MCAP) of
every topic; the plant then also waits for the recorder (``rosbag2_recorder``) before its
first step.  The
launch ends when the plant has run the manoeuvre.

The three are managed (lifecycle) nodes started with ``autostart: false`` and brought up
through their lifecycle services as ``clutch run`` does: configure thermal, TCU, plant (each
once the one before is ``inactive``), then activate them in the same order (the plant's
activation opens its start gate); each of these event handlers fires once, so a pause and
resume by hand later is the user's transitions only.  ``ros2 lifecycle set /plant_node deactivate`` pauses the
graph, ``activate`` resumes it.

Without ROS 2 installed (the pip ``.venv``), ``clutch run`` does the same with its own
process-group launcher and a rosbags writer (``clutch_ros/graph_run.py``).
"""

import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import (DeclareLaunchArgument, EmitEvent, ExecuteProcess, RegisterEventHandler,
                            SetEnvironmentVariable)
from launch.conditions import IfCondition, UnlessCondition
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown, matches_action
from launch.substitutions import EnvironmentVariable, LaunchConfiguration, PathJoinSubstitution, PythonExpression
from launch_ros.actions import LifecycleNode, Node
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from launch_ros.substitutions import FindPackageShare
from lifecycle_msgs.msg import Transition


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
    composed = LaunchConfiguration("composed")
    bag = LaunchConfiguration("bag")
    sim_time = PythonExpression(["'", realtime, "' != 'true'"])
    # launch_ros writes dict parameters as flat dotted keys under /** of a temporary params
    # file; the nodes take those like any other layer (clutch_ros/params.py).  The shipped
    # files are the nodes' defaults already; they are passed too, so a user's copy can be
    # swapped in here.
    run_params = {"scenario": scenario, "engagements": engagements, "autostart": False}
    readers = PythonExpression(["['tcu_node', 'thermal_node'] + (['rosbag2_recorder'] if '", record,
                                "' == 'true' else [])"])

    plant = LifecycleNode(
        package=pkg, executable="plant_node", name="plant_node", namespace="", output="screen", condition=UnlessCondition(composed),
        parameters=[PathJoinSubstitution([cfg, "plant.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"graph.realtime": realtime, "graph.measurement_readers": readers}])
    tcu = LifecycleNode(
        package=pkg, executable="tcu_node", name="tcu_node", namespace="", output="screen", condition=UnlessCondition(composed),
        parameters=[PathJoinSubstitution([cfg, "tcu.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"graph.realtime": realtime, "graph.controller": controller,
                                 "use_sim_time": sim_time}])
    thermal = LifecycleNode(
        package=pkg, executable="thermal_node", name="thermal_node", namespace="", output="screen", condition=UnlessCondition(composed),
        parameters=[PathJoinSubstitution([cfg, "thermal.yaml"]), PathJoinSubstitution([cfg, "graph.yaml"]),
                    run_params, {"use_sim_time": sim_time}])
    # composed:=true: the three nodes in one process (no `name`: a __node remap would rename all
    # three); it builds each node's parameters from the shipped files like `clutch run`
    one_process = Node(
        package=pkg, executable="composed_graph", output="screen", condition=IfCondition(composed),
        arguments=["--scenario", scenario, "--engagements", engagements, "--realtime", realtime,
                   "--controller", controller,
                   ["--measurement-readers-extra=", PythonExpression(["'rosbag2_recorder' if '", record,
                                                                      "' == 'true' else ''"])]])
    recorder = ExecuteProcess(
        cmd=["ros2", "bag", "record", "--all", "--storage", "mcap", "--output", bag],
        condition=IfCondition(record), output="screen")

    # Fast DDS writer heartbeat 100 ms (config/fastdds_profiles.xml explains why), unless the
    # user points FASTRTPS_DEFAULT_PROFILES_FILE elsewhere
    profiles = SetEnvironmentVariable("FASTRTPS_DEFAULT_PROFILES_FILE", EnvironmentVariable(
        "FASTRTPS_DEFAULT_PROFILES_FILE", default_value=PathJoinSubstitution([cfg, "fastdds_profiles.xml"])))

    separate = UnlessCondition(composed)   # composed_graph brings its nodes up itself

    def change(node, transition):
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node), transition_id=transition),
                         condition=separate)

    def when(node, state, then):
        # once: the bring-up only - a later pause by hand (`ros2 lifecycle set /plant_node
        # deactivate`) must not send the next node its bring-up transition again
        return RegisterEventHandler(OnStateTransition(target_lifecycle_node=node, goal_state=state, entities=[then],
                                                      handle_once=True),
                                    condition=separate)

    configure, activate = Transition.TRANSITION_CONFIGURE, Transition.TRANSITION_ACTIVATE
    bring_up = [
        when(thermal, "inactive", change(tcu, configure)),
        when(tcu, "inactive", change(plant, configure)),
        when(plant, "inactive", change(thermal, activate)),
        when(thermal, "active", change(tcu, activate)),
        when(tcu, "active", change(plant, activate)),
        change(thermal, configure),
    ]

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
        DeclareLaunchArgument("composed", default_value="false",
                              description="true: the three nodes in one process (composed_graph); "
                                          "false: a process per node (the HIL default)"),
        thermal, tcu, recorder, plant, one_process, *bring_up,
        RegisterEventHandler(OnProcessExit(target_action=plant, on_exit=[EmitEvent(event=Shutdown(
            reason="plant_node finished the manoeuvre"))])),
        RegisterEventHandler(OnProcessExit(target_action=one_process, on_exit=[EmitEvent(event=Shutdown(
            reason="composed_graph finished the manoeuvre"))])),
    ])
