"""
Recorded runs of the loop: read rosbag2 bags and recompute each move's vibration metrics.

Pure Python on ``rosbags`` and numpy (no rclpy), so it runs where no ROS 2 is installed:

- :mod:`.storage`: :func:`read_bag`, mcap or sqlite3, finished or cut off (:class:`RawBag`).
- :mod:`.loop`: :func:`load_loop` decodes the loop's topics into arrays (:class:`LoopData`).
- :mod:`.analyze`: :func:`find_moves`, :func:`analyze` (the monitor's observation of each
  move, recomputed from the raw samples) and :func:`compare`.
- :mod:`.report`: :func:`format_table`, :func:`write_csv`, :func:`summary`.

``ascurve analyze`` (:mod:`ascurve_ros.cli.analyze`) is the command line on top of these.
"""

from .analyze import analyze, compare, find_moves
from .loop import load_loop, LoopData, Series
from .report import format_table, summary, write_csv, write_json
from .storage import BagError, RawBag, read_bag

__all__ = ['BagError', 'RawBag', 'read_bag', 'LoopData', 'Series', 'load_loop', 'find_moves',
           'analyze', 'compare', 'format_table', 'write_csv', 'write_json', 'summary']
