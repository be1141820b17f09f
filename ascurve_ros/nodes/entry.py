"""
The node executables' entry points: Ctrl-C while a node is still importing ends it quietly.

A node's module imports numpy and rclpy, which takes a second or more on a busy machine;
with Python's default handler a Ctrl-C in that second (``ros2 launch`` stopped as soon as it
started) raised ``KeyboardInterrupt`` inside an import, printed a traceback and killed the node
by the signal.  Each entry point here records SIGINT and SIGTERM first, imports its node's
module, and exits 0 without starting the node when a signal came meanwhile; otherwise it runs
the module's ``main`` (:func:`ascurve_ros.nodes.runtime.run` takes the signals over from there).
"""

import importlib
import signal


def record_signals():
    """Make SIGINT and SIGTERM append their number to a list instead of acting; return it."""
    received = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda signum, frame: received.append(signum))
    return received


def _entry(module):
    """Import ``ascurve_ros.nodes.<module>`` with signals recorded, then run its ``main``."""
    received = record_signals()
    node_module = importlib.import_module('ascurve_ros.nodes.' + module)
    if received:
        return 0
    return node_module.main()


def profile_server():
    """Run the ``profile_server`` executable."""
    return _entry('profile_server')


def servo_sim():
    """Run the ``servo_sim`` executable."""
    return _entry('servo_sim')


def vibration_monitor():
    """Run the ``vibration_monitor`` executable."""
    return _entry('vibration_monitor')


def bag_recorder():
    """Run the ``bag_recorder`` executable."""
    return _entry('bag_recorder')
