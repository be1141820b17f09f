"""Vibration-free motion profiles for lightly damped systems (ROS 2 package)."""
