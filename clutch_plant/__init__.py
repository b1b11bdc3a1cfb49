"""clutch_plant: vehicle, engine, actuator, driveline and the dry-clutch torque model.

Pure numpy/scipy; no rclpy (only ``*_node`` modules may import it).
"""
