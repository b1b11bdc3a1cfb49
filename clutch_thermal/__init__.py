"""clutch_thermal: axisymmetric (r, z) FE model of facing + pressure plate and its ROM.

Pure numpy/scipy/scikit-fem; no rclpy (only ``*_node`` modules may import it).
"""
