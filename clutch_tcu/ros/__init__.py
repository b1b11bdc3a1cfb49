"""ROS 2 layer of the virtual TCU (issue #5): thin adapters between messages and the pure packages.

Pure modules (no rclpy, importable and testable without a ROS context):

* :mod:`clutch_tcu.ros.cores`    - per-period step logic of the three nodes (plant + truth
  thermal, TCU supervisor around the controller, thermal observer) and an in-process
  reference run of the same lockstep protocol.
* :mod:`clutch_tcu.ros.graph_params` - the ROS-layer parameter schema (``config/graph.yaml``).
* :mod:`clutch_tcu.ros.launcher` - process-group launcher, private ``ROS_DOMAIN_ID``.
* :mod:`clutch_tcu.ros.topics`   - topic names and message layout (no message classes).

rclpy modules: :mod:`.msgs` (dataclass <-> message), :mod:`.qos`, :mod:`.params` (parameter
declaration from the dataclass schemas), :mod:`.lockstep` (WaitSet poller), :mod:`.recorder`
(rosbag2 writer from serialized messages), :mod:`.run_cli` (``clutch run``).
"""
