"""Start ascurve_ros nodes as processes and talk to them from outside (demo, tests)."""
