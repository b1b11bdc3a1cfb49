"""clutch_analysis: bag playback analysis and measured-data diagnosis (no rclpy)."""
