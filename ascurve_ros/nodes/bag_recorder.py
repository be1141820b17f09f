"""
Record topics to a rosbag2 bag without a ROS 2 install (the ``bag_recorder`` executable).

``bag_recorder [-o DIR] [-s mcap|sqlite3] [TOPIC ...] [--ros-args ...]`` subscribes to each
topic as soon as its type is seen on the graph, with a generic (raw) subscription, and writes
the serialized CDR bytes as received, stamped with the receive time, into a rosbag2 directory
through the ``rosbags`` library. The bag (metadata version 9, the one Jazzy's rosbag2 writes)
is readable by ``ros2 bag info`` / ``ros2 bag play`` of a full install and by
``ascurve analyze``.

Status lines on stdout (one per event, flushed) let scripts and tests wait for the recorder::

    bag_recorder: recording to DIR (mcap)
    bag_recorder: subscribed /tip_accel [sensor_msgs/msg/Imu]
    bag_recorder: recorded 1200 messages (/setpoint 600, /tip_accel 600)   (with --progress)
    bag_recorder: topic /move_goal never appeared
    bag_recorder: closed DIR: 1234 messages (/setpoint 600, /tip_accel 600, ...)
"""

import argparse
import datetime
import importlib
import os
from pathlib import Path
import sys

from ascurve_ros.messages import LOOP_TOPICS
from ascurve_ros.nodes.runtime import run
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.utilities import remove_ros_args
from rclpy.validate_topic_name import validate_topic_name
from rosbags.interfaces import (
    Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import get_types_from_msg, get_typestore, Stores

DEFAULT_TOPICS = LOOP_TOPICS
STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
# rosbag2 metadata version written by Jazzy (0.26.x); Jazzy also reads 8.
BAG_VERSION = 9
# Messages kept per subscription while the writer is busy: 3 s of a 333 Hz stream.
QUEUE_DEPTH = 1000
DISCOVERY_PERIOD_S = 0.2
FLUSH_PERIOD_S = 1.0
PREFIX = 'bag_recorder: '


def say(text, closing=False):
    """
    Print one status line on stdout, flushed at once.

    While recording, a closed stdout (the parent that reads it is gone) raises, which ends
    the spin and closes the bag; once closing, it is ignored.

    Parameters
    ----------
    text : str
        The line, without the ``bag_recorder:`` prefix.
    closing : bool
        True for the lines printed after the bag is closed.

    """
    try:
        print(PREFIX + text, flush=True)
    except (BrokenPipeError, ValueError):
        if not closing:
            raise


def parse_args(argv):
    """
    Parse the command line (ROS arguments already removed).

    Parameters
    ----------
    argv : list of str
        Arguments after the program name.

    Returns
    -------
    argparse.Namespace
        ``output``, ``storage`` and ``topics``.

    """
    parser = argparse.ArgumentParser(
        prog='bag_recorder',
        description='Record topics to a rosbag2 bag (mcap or sqlite3) with the rosbags '
                    'library; stop with Ctrl-C or SIGTERM.')
    parser.add_argument('-o', '--output', default=None,
                        help='bag directory to create (default: rosbag2_YYYY_MM_DD-HH_MM_SS); '
                             'an existing path is refused')
    parser.add_argument('-s', '--storage', choices=sorted(STORAGES), default='mcap',
                        help='storage format (default: mcap)')
    parser.add_argument('--progress', action='store_true',
                        help='print the message counts after every flush (once a second) '
                             'when they changed')
    parser.add_argument('topics', nargs='*', metavar='TOPIC',
                        help='topics to record, resolved in the node namespace (default: %s)'
                             % ' '.join(DEFAULT_TOPICS))
    args = parser.parse_args(argv)
    if args.output is None:
        args.output = datetime.datetime.now().strftime('rosbag2_%Y_%m_%d-%H_%M_%S')
    if not args.topics:
        args.topics = list(DEFAULT_TOPICS)
    for topic in args.topics:
        try:
            validate_topic_name(topic)
        except NameValidationException as exc:
            # rcl's message spans three lines (the name and a caret); the first says why.
            parser.error('topic %r: %s' % (topic, str(exc).splitlines()[0].rstrip(':')))
    return args


def _rosbags_time(duration):
    """Convert an rclpy Duration to the (sec, nsec) pair rosbag2 stores."""
    ns = int(duration.nanoseconds)
    return QosTime(ns // 1_000_000_000, ns % 1_000_000_000)


def _enum(cls, value):
    """Map an rclpy QoS policy enum onto the rosbags enum of the same name."""
    name = getattr(value, 'name', str(value)).upper()
    return cls.__members__.get(name, cls.UNKNOWN)


def offered_qos(profile):
    """
    Convert a publisher's offered rclpy QoS profile for the bag's metadata.

    Parameters
    ----------
    profile : rclpy.qos.QoSProfile
        As reported by ``get_publishers_info_by_topic``.

    Returns
    -------
    rosbags.interfaces.Qos
        The same policies as rosbags stores them (v9 serialises them by name).

    """
    return Qos(
        _enum(QosHistory, profile.history), int(profile.depth),
        _enum(QosReliability, profile.reliability), _enum(QosDurability, profile.durability),
        _rosbags_time(profile.deadline), _rosbags_time(profile.lifespan),
        _enum(QosLiveliness, profile.liveliness),
        _rosbags_time(profile.liveliness_lease_duration),
        bool(profile.avoid_ros_namespace_conventions))


def subscription_qos(publisher_profiles):
    """
    Choose a QoS compatible with every publisher and deep enough to lose nothing.

    Reliable only when all publishers offer reliable, transient-local only when all offer it
    (as ``ros2 bag record`` adapts), with a queue of ``QUEUE_DEPTH`` messages.

    Parameters
    ----------
    publisher_profiles : list of rclpy.qos.QoSProfile
        Offered profiles (may be empty).

    Returns
    -------
    rclpy.qos.QoSProfile
        The subscription's profile.

    """
    reliable = bool(publisher_profiles) and all(
        p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=QUEUE_DEPTH,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def import_message(msgtype):
    """
    Import the Python class of a ROS message type.

    Parameters
    ----------
    msgtype : str
        ``pkg/msg/Name``.

    Returns
    -------
    type
        The generated message class.

    """
    pkg, kind, name = msgtype.split('/')
    return getattr(importlib.import_module('%s.%s' % (pkg, kind)), name)


def _share_dirs():
    """Yield the ``share`` directories where .msg definitions are installed."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    for prefix in prefixes:
        yield Path(prefix) / 'share'


def register_type(typestore, msgtype, _depth=0):
    """
    Make ``typestore`` know ``msgtype``, loading installed .msg files when it does not.

    Parameters
    ----------
    typestore : rosbags.typesys.store.Typestore
        Store to extend (the Jazzy store knows common_interfaces already).
    msgtype : str
        ``pkg/msg/Name``.

    Returns
    -------
    bool
        True when the type (and what it refers to) is known afterwards.

    """
    if msgtype in typestore.types:
        return True
    if _depth > 20:
        return False
    pkg, _, name = msgtype.split('/')
    for share in _share_dirs():
        path = share / pkg / 'msg' / (name + '.msg')
        if path.is_file():
            types = get_types_from_msg(path.read_text(), msgtype)
            typestore.register(types)
            break
    else:
        return False
    try:
        typestore.generate_msgdef(msgtype, ros_version=2)
        return True
    except Exception as exc:  # a referenced type is missing: load it, then retry
        missing = [w.strip('\'".,:') for w in str(exc).split() if w.count('/') == 2]
        return bool(missing) and all(
            register_type(typestore, m, _depth + 1) for m in missing) and msgtype in \
            typestore.types


class BagRecorder(Node):
    """
    Node that records the requested topics into an open rosbags ``Writer``.

    Parameters
    ----------
    writer : rosbags.rosbag2.Writer
        Opened writer; the node adds connections and writes, the caller closes it.
    topics : list of str
        Topic names (relative ones are resolved in the node's namespace).
    progress : bool
        Print the counts after each flush that changed them.

    """

    def __init__(self, writer, topics, progress=False):
        super().__init__('bag_recorder')
        self._writer = writer
        self._progress = progress
        self._reported = None
        self._typestore = get_typestore(Stores.ROS2_JAZZY)
        self._wanted = []
        for topic in topics:
            name = self.resolve_topic_name(topic)
            if name not in self._wanted:
                self._wanted.append(name)
        self._subs = {}
        self._connections = {}
        self._counts = {}
        self._failed = {}
        self.dropped_types = {}
        self._discover()
        self.create_timer(DISCOVERY_PERIOD_S, self._discover)
        self.create_timer(FLUSH_PERIOD_S, self.flush)

    @property
    def counts(self):
        """Return the number of messages written per topic (dict topic -> int)."""
        return dict(self._counts)

    @property
    def missing(self):
        """Return the requested topics not recorded, with the reason (dict topic -> str)."""
        out = {}
        for name in self._wanted:
            if name not in self._subs:
                out[name] = self._failed.get(name, 'never appeared')
        return out

    def _discover(self):
        """Subscribe to every wanted topic once a publisher of it has appeared on the graph."""
        if len(self._subs) == len(self._wanted):
            return
        graph = dict(self.get_topic_names_and_types())
        for name in self._wanted:
            if name in self._subs or name not in graph or name in self._failed:
                continue
            # A topic can show up through its subscribers alone; subscribing then would fix
            # the QoS without knowing the publishers' (a reliable stream recorded best effort).
            if not self.get_publishers_info_by_topic(name):
                continue
            types = graph[name]
            msgtype = types[0]
            if len(types) > 1:
                self.get_logger().warning(
                    'topic %s has several types %s, recording %s' % (name, types, msgtype))
            self._subscribe(name, msgtype)

    def _subscribe(self, name, msgtype):
        """Add the bag connection and the raw subscription of one topic."""
        try:
            msg_class = import_message(msgtype)
        except (ImportError, AttributeError, ValueError) as exc:
            self._failed[name] = 'type %s cannot be imported (%s)' % (msgtype, exc)
            return
        if not register_type(self._typestore, msgtype):
            self._failed[name] = 'no message definition found for %s' % msgtype
            return
        infos = self.get_publishers_info_by_topic(name)
        profiles = [i.qos_profile for i in infos]
        conn = self._writer.add_connection(
            name, msgtype, typestore=self._typestore,
            offered_qos_profiles=[offered_qos(p) for p in profiles])
        self._connections[name] = conn
        self._counts[name] = 0
        self._subs[name] = self.create_subscription(
            msg_class, name, lambda data, n=name: self._on_message(n, data),
            subscription_qos(profiles), raw=True)
        say('subscribed %s [%s]' % (name, msgtype))

    def _on_message(self, name, data):
        """Write one serialized message with its receive time."""
        stamp = self.get_clock().now().nanoseconds
        self._writer.write(self._connections[name], stamp, data)
        self._counts[name] += 1

    def flush(self):
        """
        Push what the writer holds in memory to disk.

        rosbags writes an mcap chunk only when it reaches 1 MiB and commits sqlite3 only on
        close; flushing every second means a recorder that is killed (not signalled) leaves a
        truncated bag holding all but the last second, which ``ascurve analyze`` recovers.
        """
        storage = getattr(self._writer, 'storage', None)
        if storage is None:
            return
        try:
            if hasattr(storage, 'close_chunk') and storage.chunk.bio.tell():
                storage.close_chunk()
                storage.bio.flush()
            elif hasattr(storage, 'conn'):
                storage.conn.commit()
        except Exception as exc:  # never let a best-effort flush stop the recording
            self.get_logger().warning('flush failed: %s' % exc)
        if self._progress and self._counts != self._reported:
            self._reported = dict(self._counts)
            say('recorded %s' % format_counts(self._reported))


def format_counts(counts):
    """
    Format message counts as ``N messages (/a n, /b m)``.

    Parameters
    ----------
    counts : dict
        Topic -> messages written.

    Returns
    -------
    str
        The summary.

    """
    return '%d messages (%s)' % (sum(counts.values()),
                                 ', '.join('%s %d' % kv for kv in counts.items()) or 'no topic')


def main(args=None):
    """
    Run the ``bag_recorder`` executable.

    The node runs as every node does (``nodes.runtime.run``): Ctrl-C or SIGTERM ends the spin
    through the context and the recording with exit 0; the bag is then closed (what was
    written flushed and its metadata written) and the closing lines printed.  Exit 2 when it
    cannot start, 1 when whoever read the status lines went away.
    """
    argv = sys.argv[1:] if args is None else list(args)
    opts = parse_args(remove_ros_args(args=['bag_recorder'] + argv)[1:])
    out = Path(opts.output)
    if out.exists():
        print('bag_recorder: output %s already exists, not overwriting (choose another -o)'
              % out, file=sys.stderr)
        return 2
    writer = Writer(out, version=BAG_VERSION, storage_plugin=STORAGES[opts.storage])
    writer.set_custom_data('recorder', 'ascurve_ros bag_recorder')
    node = None

    def recorder():
        # Called by run once rclpy is initialised, so a signal from then on ends the spin.
        nonlocal node
        writer.open()
        say('recording to %s (%s)' % (out, opts.storage))
        node = BagRecorder(writer, opts.topics, progress=opts.progress)
        return node

    recorder.NODE_NAME = 'bag_recorder'
    code = 0
    try:
        code = run(recorder, ['bag_recorder'] + argv)
    except BrokenPipeError:
        # Whoever read our status lines is gone: close the bag and leave quietly.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        code = 1
    finally:
        if writer.storage is not None:  # opened (rosbags sets it in open, clears it in close)
            counts = node.counts if node is not None else {}
            missing = node.missing if node is not None else {}
            writer.close()
            for name, reason in missing.items():
                say('topic %s %s' % (name, reason), closing=True)
            say('closed %s: %s' % (out, format_counts(counts)), closing=True)
    return code


if __name__ == '__main__':
    sys.exit(main())
