"""
Decode the loop's topics of a bag into arrays: setpoints, tip samples, plans and reports.

:func:`load_loop` finds each topic of :data:`ascurve_ros.messages.LOOP_TOPICS` (also under a
namespace), checks its type and decodes it with the Jazzy type store of ``rosbags``.
"""

import math

from ascurve_ros.messages import (DIAGNOSTICS, JOINT_STATES, LOOP_TOPICS, MOVE_PLAN, SETPOINT,
                                  TIP_ACCEL, to_ns, TOPIC_TYPES, VIBRATION_REPORT)
import numpy as np

from .storage import BagError, read_bag


def _find_topic(raw, base):
    """Return the bag topic whose last name component is ``base`` (prefer ``/base``)."""
    if '/' + base in raw.types:
        return '/' + base
    for name in sorted(raw.types):
        if name.rsplit('/', 1)[-1] == base:
            return name
    return None


def _values(seq, n):
    """Return ``n`` floats of ``seq`` (NaN where it has fewer)."""
    out = [float(x) for x in seq[:n]]
    return out + [math.nan] * (n - len(out))


def _joint_names(name_lists):
    """Return the longest list of joint names among the messages' (the first of equals)."""
    best = []
    for names in name_lists:
        if len(names) > len(best):
            best = list(names)
    return best


def _joint_series(stamps, recv, n, columns):
    """
    Return a :class:`Series` of per-joint values.

    ``columns`` are ``(field, plural, rows of n values)``; the series has ``field`` (the first
    joint, as for one joint) and ``plural`` (shape ``(samples, n)``, every joint).
    """
    fields = {}
    for name, plural, rows in columns:
        every = np.asarray(rows, dtype=float).reshape(-1, n)
        fields[name] = every[:, 0]
        fields[plural] = every
    return Series(stamps, recv, **fields)


def _status_dict(msg, recv_ns):
    """Flatten a DiagnosticStatus into a dict with its key/values parsed."""
    values = {}
    for kv in msg.values:
        values[kv.key] = _parse_value(kv.value)
    level = msg.level if isinstance(msg.level, int) else int.from_bytes(bytes(msg.level), 'little')
    return {'level': int(level), 'name': msg.name, 'message': msg.message,
            'recv_ns': int(recv_ns), 'values': values}


def _parse_value(text):
    """Turn a DiagnosticStatus value string into int / float / str."""
    for kind in (int, float):
        try:
            return kind(text)
        except (TypeError, ValueError):
            pass
    return text


class Series:
    """
    Samples of one topic as arrays (``stamp_ns`` = header stamp, ``recv_ns`` = bag time).

    Attributes
    ----------
    stamp_ns, recv_ns : numpy.ndarray of int64
        Sample time and receive time.
    fields : dict
        Field name -> numpy.ndarray of float.

    """

    def __init__(self, stamp_ns, recv_ns, **fields):
        order = np.argsort(np.asarray(stamp_ns, dtype=np.int64), kind='stable')
        self.stamp_ns = np.asarray(stamp_ns, dtype=np.int64)[order]
        self.recv_ns = np.asarray(recv_ns, dtype=np.int64)[order]
        self.fields = {k: np.asarray(v, dtype=float)[order] for k, v in fields.items()}

    def __len__(self):
        return len(self.stamp_ns)

    def __getitem__(self, key):
        return self.fields[key]


class LoopData:
    """
    The loop's topics decoded from a bag.

    Attributes
    ----------
    raw : RawBag
        What was read.
    topics : dict
        Loop topic base name -> bag topic name (or None when absent).
    setpoint, tip_accel, joint_states : Series or None
        ``setpoint``: ``position`` / ``velocity`` / ``acceleration`` of the first joint and
        ``positions`` / ``velocities`` / ``accelerations`` of every joint (shape ``(samples,
        joints)``, in :attr:`setpoint_joints` order; NaN where a message has fewer values);
        ``tip_accel``: ``x`` (and ``y``, ``z``: the further joints of a move of several);
        ``joint_states``: ``position`` / ``velocity`` (first joint) and ``positions`` /
        ``velocities`` (every joint, :attr:`joint_states_joints` order).
    setpoint_joints, joint_states_joints : list of str
        The joint names of those topics' messages (the longest list seen).
    move_plan, vibration_report : list of dict
        Each status as ``{level, name, message, recv_ns, values}``.
    diagnostics_count : int
        Messages on ``/diagnostics``.
    warnings : list of str
        Reading and decoding problems.

    """

    def __init__(self, raw):
        self.raw = raw
        self.topics = {}
        self.setpoint = None
        self.tip_accel = None
        self.joint_states = None
        self.setpoint_joints = []
        self.joint_states_joints = []
        self.move_plan = []
        self.vibration_report = []
        self.diagnostics_count = 0
        self.warnings = list(raw.warnings)


def _decoder():
    from rosbags.typesys import get_typestore, Stores
    return get_typestore(Stores.ROS2_JAZZY)


def _decode_all(store, raw, topic, warnings):
    """Decode one topic's messages; undecodable ones are skipped and counted."""
    msgtype = raw.types[topic]
    out = []
    bad = 0
    for recv, data in raw.messages.get(topic, ()):
        try:
            out.append((recv, store.deserialize_cdr(data, msgtype)))
        except Exception:
            bad += 1
    if bad:
        warnings.append('%d of the %d messages on %s (%s) could not be decoded'
                        % (bad, bad + len(out), topic, msgtype))
    return out


def load_loop(path):
    """
    Read a bag and decode the loop's topics.

    Parameters
    ----------
    path : str or Path
        Bag directory or storage file.

    Returns
    -------
    LoopData
        Arrays per topic (see :class:`LoopData`).

    Raises
    ------
    BagError
        No readable bag at ``path``, or it holds no message.

    """
    raw = read_bag(path)
    if raw.message_count == 0:
        raise BagError('%s holds no messages' % path)
    data = LoopData(raw)
    store = _decoder()
    for name in LOOP_TOPICS:
        base = name.lstrip('/')
        topic = _find_topic(raw, base)
        if topic is not None and raw.types[topic] != TOPIC_TYPES[name]:
            data.warnings.append('%s has type %s, expected %s: ignored'
                                 % (topic, raw.types[topic], TOPIC_TYPES[name]))
            topic = None
        data.topics[base] = topic
    if data.topics[SETPOINT]:
        rows = _decode_all(store, raw, data.topics[SETPOINT], data.warnings)
        # One sample per message, or windows of upcoming samples that overlap: each sample
        # once, at its stamp + time_from_start, received when its first copy was; every
        # joint's values (a point of several joints has one per joint, in joint_names order).
        data.setpoint_joints = _joint_names(m.joint_names for _, m in rows)
        n = max([len(data.setpoint_joints), 1] + [len(m.points[0].positions)
                                                  for _, m in rows if m.points])
        samples = {}
        for r, m in rows:
            base = to_ns(m.header.stamp)
            for pt in m.points:
                stamp = base + to_ns(pt.time_from_start)
                if stamp not in samples:
                    samples[stamp] = (r, _values(pt.positions, n), _values(pt.velocities, n),
                                      _values(pt.accelerations, n))
        stamps = sorted(samples)
        data.setpoint = _joint_series(stamps, [samples[t][0] for t in stamps], n, (
            ('position', 'positions', [samples[t][1] for t in stamps]),
            ('velocity', 'velocities', [samples[t][2] for t in stamps]),
            ('acceleration', 'accelerations', [samples[t][3] for t in stamps])))
    if data.topics[TIP_ACCEL]:
        rows = _decode_all(store, raw, data.topics[TIP_ACCEL], data.warnings)
        # x for one joint; x, y, z are the joints of a move of several, in order.
        data.tip_accel = Series([to_ns(m.header.stamp) for _, m in rows], [r for r, _ in rows],
                                x=[m.linear_acceleration.x for _, m in rows],
                                y=[m.linear_acceleration.y for _, m in rows],
                                z=[m.linear_acceleration.z for _, m in rows])
    if data.topics[JOINT_STATES]:
        rows = _decode_all(store, raw, data.topics[JOINT_STATES], data.warnings)
        data.joint_states_joints = _joint_names(m.name for _, m in rows)
        n = max([len(data.joint_states_joints), 1] + [len(m.position) for _, m in rows])
        data.joint_states = _joint_series(
            [to_ns(m.header.stamp) for _, m in rows], [r for r, _ in rows], n,
            (('position', 'positions', [_values(m.position, n) for _, m in rows]),
             ('velocity', 'velocities', [_values(m.velocity, n) for _, m in rows])))
    for base in (MOVE_PLAN, VIBRATION_REPORT):
        if data.topics[base]:
            rows = _decode_all(store, raw, data.topics[base], data.warnings)
            setattr(data, base, [_status_dict(m, r) for r, m in rows])
    diagnostics = data.topics[DIAGNOSTICS.lstrip('/')]
    if diagnostics:
        data.diagnostics_count = len(raw.messages.get(diagnostics, ()))
    return data
