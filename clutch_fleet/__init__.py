"""clutch_fleet: sweeps over the closed loop and fleet diagnosis, on Dask distributed (between analysis and ROS)."""
