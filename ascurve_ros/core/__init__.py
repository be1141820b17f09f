"""Pure numpy/scipy core of ascurve_ros: planning, tuning, analysis, plant models (no rclpy)."""

# Importing the package registers every tuning mode, so ``tuning.TUNERS`` is complete for
# whoever reads it (parameter choices, CLI choices) whatever module they import first.
from . import robust  # noqa: F401
