"""clutch_ros: the ROS 2 layer, holding every rclpy import of the project.

Thin adapters between messages and the pure packages (message -> dataclass -> pure ``step()``
-> message): the three nodes (:mod:`.plant_node`, :mod:`.tcu_node`, :mod:`.thermal_node`),
message conversion (:mod:`.msgs`, raw CDR in :mod:`.cdr`), parameter declaration from the
dataclass schemas (:mod:`.params`, :mod:`.graph_params`), the lockstep wait set
(:mod:`.lockstep`), the rosbag2 recorder (:mod:`.recorder`), the process launcher
(:mod:`.launcher`) and the graph run of ``clutch run`` (:mod:`.graph_run`).

The per-period logic the nodes call lives below this layer, free of ROS: the plant and
observer cores in :mod:`clutch_sim.cores`, the TCU supervisor in :mod:`clutch_tcu.supervisor`.
"""
