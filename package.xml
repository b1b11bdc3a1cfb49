<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clutch_tcu</name>
  <version>0.1.0</version>
  <description>Virtual dry-clutch TCU: vehicle/driveline plant with the temperature-dependent clutch
    transmissibility model, an mMPC controller on OSQP, and an axisymmetric FE thermal observer,
    as rclpy nodes recording rosbag2 files.</description>
  <maintainer email="clutch-tcu@example.org">clutch_tcu developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- osqp, rosbags, scikit-fem are not rosdep keys on every platform: pip (requirements.txt) -->
  <exec_depend>python3-osqp-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
