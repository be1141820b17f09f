"""Pure numpy/scipy core of ascurve_ros: planning, tuning, analysis, plant models (no rclpy)."""
