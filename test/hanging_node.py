"""
Run a node through ``nodes.runtime.run`` that hangs once it is told to stop.

Usage: ``python hanging_node.py cleanup|callback|exit [--ros-args ...]``.  ``cleanup``: its
``destroy_node`` never returns.  ``callback``: its first timer callback prints ``ready`` and
never returns (so the spin can never see the context shut down).  ``exit``: its clean-up ends,
and then an at-exit handler never returns (the interpreter's exit hangs).
A test helper (``test/test_reliability_shutdown.py``), not an executable.
"""

import atexit
import sys
import threading

from ascurve_ros.nodes.runtime import run
from rclpy.node import Node


def hanging_node(where):
    """Return a node class that hangs in its clean-up or in a callback (``where``)."""

    class HangingNode(Node):
        NODE_NAME = 'hanging_node'

        def __init__(self):
            super().__init__(self.NODE_NAME)
            self.create_timer(0.05, self.tick)

        def tick(self):
            print('ready', flush=True)
            if where == 'callback':
                threading.Event().wait()

        def destroy_node(self):
            if where == 'cleanup':
                threading.Event().wait()
            super().destroy_node()

    return HangingNode


def hang_at_exit():
    """Never return (an at-exit handler of the ``exit`` case)."""
    threading.Event().wait()


if __name__ == '__main__':
    if sys.argv[1] == 'exit':
        atexit.register(hang_at_exit)
    sys.exit(run(hanging_node(sys.argv[1])))
