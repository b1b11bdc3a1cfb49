<?xml version="1.0" encoding="UTF-8" ?>
<!--
  Fast DDS (2.14, the rmw_fastrtps_cpp of ROS 2 Jazzy) defaults for the clutch node graph.
  `clutch run` points FASTRTPS_DEFAULT_PROFILES_FILE at this file for every node and for the
  recorder unless the variable is already set (then the user's file wins).  For `ros2 run` /
  `ros2 launch`, export it yourself:
      export FASTRTPS_DEFAULT_PROFILES_FILE=<share>/clutch_tcu/config/fastdds_profiles.xml

  Why: a reliable reader delivers in order, so one lost sample holds every later sample of
  that writer until the writer's next HEARTBEAT lets the reader ask for the repair.  The
  Fast DDS default heartbeat period is 3 s (WriterTimes::heartbeatPeriod) - 300 control
  periods at 100 Hz, and longer than the TCU's lockstep estimate timeout (1 s), so one lost
  observer estimate put the TCU on conservative friction for the rest of a short run
  (seen in CI after an observer restart).  100 ms bounds the repair to 10 control periods.
  Only the writer times change; ROS QoS (reliability, depth, durability) still comes from
  the nodes (clutch_ros.msgs), since rmw applies it on top of this default profile.
-->
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <data_writer profile_name="clutch_graph_writer" is_default_profile="true">
      <times>
        <heartbeatPeriod>
          <sec>0</sec>
          <nanosec>100000000</nanosec>
        </heartbeatPeriod>
      </times>
    </data_writer>
  </profiles>
</dds>
