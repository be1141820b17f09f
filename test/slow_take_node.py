"""
Run a node executable whose message takes are slow, so that a signal lands inside one.

Usage: ``python slow_take_node.py <node> [--ros-args ...]``.  Converting a taken message of a
type in :data:`SLOWED` to Python sleeps first, inside rclpy's ``take_message``: a
``JointTrajectory`` (servo_sim's setpoints, the monitor's tip batches) 20 ms, a
``DiagnosticStatus`` (the server's vibration_report) 0.2 s, so that the nodes spend most of
their time there.  A ``KeyboardInterrupt`` raised in one is reported with
:data:`INTERRUPTED`.  A test helper (``test/test_reliability_shutdown.py``), not an
executable.
"""

import importlib
import sys
import time

#: Printed when a KeyboardInterrupt is raised inside a take (what the nodes must prevent).
INTERRUPTED = 'slow_take_node: KeyboardInterrupt inside take_message'

#: The message classes whose takes are slowed: (module, class) -> seconds.
SLOWED = {('trajectory_msgs.msg', 'JointTrajectory'): 0.02,
          ('diagnostic_msgs.msg', 'DiagnosticStatus'): 0.2}


def slow_takes():
    """Make the conversion of each taken message of :data:`SLOWED` sleep first."""
    for (module, name), delay_s in SLOWED.items():
        cls = getattr(importlib.import_module(module), name)
        original = cls.__init__

        def init(self, *args, _original=original, _delay_s=delay_s, **kwargs):
            # rclpy's C++ take_message constructs the message from the executor's frame.
            if sys._getframe(1).f_code.co_name != '_take_subscription':
                _original(self, *args, **kwargs)
                return
            try:
                time.sleep(_delay_s)
                _original(self, *args, **kwargs)
            except KeyboardInterrupt:
                print(INTERRUPTED, file=sys.stderr, flush=True)
                raise

        cls.__init__ = init


def main():
    """Run the node named by the first argument with slow takes."""
    node = sys.argv.pop(1)
    slow_takes()
    module = importlib.import_module('ascurve_ros.nodes.%s' % node)
    return module.main()


if __name__ == '__main__':
    sys.exit(main())
