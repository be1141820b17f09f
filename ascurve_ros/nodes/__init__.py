"""ROS 2 nodes of ascurve_ros (thin wrappers around the core)."""
