"""clutch_tcu: the multiple-model predictive TCU (mMPC, OSQP) and the ``clutch`` CLI.

Pure numpy/scipy/osqp: only ``clutch_ros`` and ``*_node`` modules import rclpy.
"""
