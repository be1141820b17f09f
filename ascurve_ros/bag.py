"""
Read rosbag2 bags of the loop and recompute each move's vibration metrics (``ascurve analyze``).

Pure Python on ``rosbags`` and numpy (no rclpy): it runs where no ROS 2 is installed.

- :func:`read_bag` reads a bag directory (or a single ``.mcap`` / ``.db3`` file), mcap or
  sqlite3, written by ``bag_recorder``, ``ros2 bag record`` or any rosbag2 writer.  A bag whose
  recording did not finish (no ``metadata.yaml``, an mcap without its summary, a cut-off file)
  is read up to its last complete record, with a warning; a path that holds no bag raises
  :class:`BagError` with a one-line message.
- :func:`load_loop` decodes the loop's topics into arrays (:class:`LoopData`).
- :func:`find_moves` takes the moves from ``move_plan``, or from the ``setpoint`` stream when
  the plans were not recorded; :func:`analyze` recomputes each move's settling metrics from the
  raw ``tip_accel`` samples with :func:`ascurve_ros.core.measure.settling_from_samples` and puts
  the monitor's ``vibration_report`` beside them.
- :func:`add_analyze_arguments` / :func:`run_analyze` are the ``ascurve analyze`` command.
"""

import csv
import json
import math
from pathlib import Path
import sqlite3
import struct
import sys

from ascurve_ros.core.measure import observe_move
from ascurve_ros.messages import (DIAGNOSTICS, JOINT_STATES, LOOP_TOPICS, MOVE_PLAN, MovePlan,
                                  REPORT_METRICS, SETPOINT, TIP_ACCEL, to_ns, TOPIC_TYPES,
                                  VIBRATION_REPORT)
import numpy as np

DEFAULT_TOLERANCE = 0.1
MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'
# Metrics compared between the bag analysis and the monitor's report.
REPORT_KEYS = REPORT_METRICS


class BagError(Exception):
    """The path holds no readable bag (message is one line, naming the path)."""


# ----------------------------------------------------------------------------- reading


class RawBag:
    """
    Serialized messages of a bag, per topic.

    Attributes
    ----------
    path : pathlib.Path
        What was read.
    storage : str
        ``'mcap'`` or ``'sqlite3'``.
    types : dict
        Topic name -> message type name (``'sensor_msgs/msg/Imu'``).
    messages : dict
        Topic name -> list of ``(receive_time_ns, cdr_bytes)`` in time order.
    warnings : list of str
        Problems found while reading (truncated file, missing metadata, ...).
    complete : bool
        False when the bag was recovered from an unfinished or cut-off recording.

    """

    def __init__(self, path, storage):
        self.path = Path(path)
        self.storage = storage
        self.types = {}
        self.messages = {}
        self.warnings = []
        self.complete = True

    def add(self, topic, msgtype, stamp, data):
        """Append one message (``stamp`` in ns)."""
        self.types.setdefault(topic, msgtype)
        self.messages.setdefault(topic, []).append((int(stamp), bytes(data)))

    def sort(self):
        """Order each topic's messages by receive time."""
        for msgs in self.messages.values():
            msgs.sort(key=lambda m: m[0])

    @property
    def message_count(self):
        """Total number of messages read."""
        return sum(len(m) for m in self.messages.values())

    def counts(self):
        """Return ``{topic: count}`` including topics without messages."""
        return {t: len(self.messages.get(t, ())) for t in self.types}


def _read_complete(directory):
    """Read a finished bag directory through ``rosbags.rosbag2.Reader``."""
    from rosbags.rosbag2 import Reader
    files = _storage_files(directory)
    storage = 'mcap' if any(f.suffix == '.mcap' for f in files) else 'sqlite3'
    with Reader(directory) as reader:
        raw = RawBag(directory, storage)
        for conn in reader.connections:
            raw.types.setdefault(conn.topic, conn.msgtype)
        for conn, stamp, data in reader.messages():
            raw.add(conn.topic, conn.msgtype, stamp, data)
    raw.sort()
    return raw


class _Cursor:
    """Little-endian reader over a bytes buffer (MCAP primitives)."""

    def __init__(self, data):
        self.data = data
        self.pos = 0

    def remaining(self):
        return len(self.data) - self.pos

    def take(self, n):
        if n < 0 or self.pos + n > len(self.data):
            raise EOFError('record runs past the end of the data')
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self):
        return struct.unpack('<H', self.take(2))[0]

    def u32(self):
        return struct.unpack('<I', self.take(4))[0]

    def u64(self):
        return struct.unpack('<Q', self.take(8))[0]

    def string(self):
        return self.take(self.u32()).decode('utf-8', 'replace')


def _decompress(compression, data, size):
    """Decompress an MCAP chunk's records."""
    if compression == '':
        return data
    if compression == 'zstd':
        try:
            from compression import zstd
        except ImportError:
            from backports import zstd
        return zstd.decompress(data)
    if compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    raise ValueError('unsupported chunk compression %r' % compression)


def _scan_mcap_records(cur, state, raw, top_level):
    """Walk MCAP records; schema, channel and message records fill ``raw``."""
    while cur.remaining() > 0:
        if cur.remaining() < 9:
            raise EOFError('record header cut off')
        opcode = cur.take(1)[0]
        body = _Cursor(cur.take(cur.u64()))
        if opcode == 0x02 and top_level:  # footer: the file is complete
            state['footer'] = True
            return
        if opcode == 0x03:
            sid = body.u16()
            state['schemas'][sid] = body.string()
        elif opcode == 0x04:
            cid = body.u16()
            sid = body.u16()
            topic = body.string()
            body.string()  # message encoding
            state['channels'][cid] = (topic, state['schemas'].get(sid, ''))
            raw.types.setdefault(topic, state['schemas'].get(sid, ''))
        elif opcode == 0x05:
            cid = body.u16()
            body.u32()  # sequence
            log_time = body.u64()
            body.u64()  # publish time
            if cid in state['channels']:
                topic, msgtype = state['channels'][cid]
                raw.add(topic, msgtype, log_time, body.take(body.remaining()))
        elif opcode == 0x06 and top_level:
            body.u64()
            body.u64()
            size = body.u64()
            body.u32()  # crc
            compression = body.string()
            records = body.take(body.u64())
            _scan_mcap_records(_Cursor(_decompress(compression, records, size)), state, raw,
                               top_level=False)


def _read_mcap_file(path):
    """Read an MCAP file record by record, keeping everything before a cut-off."""
    data = Path(path).read_bytes()
    if not data:
        raise BagError('%s is empty' % path)
    if not data.startswith(MCAP_MAGIC):
        raise BagError('%s is not an MCAP file (bad magic)' % path)
    raw = RawBag(path, 'mcap')
    state = {'schemas': {}, 'channels': {}, 'footer': False}
    cur = _Cursor(data)
    cur.take(len(MCAP_MAGIC))
    try:
        _scan_mcap_records(cur, state, raw, top_level=True)
    except (EOFError, ValueError, struct.error, UnicodeError) as exc:
        raw.complete = False
        raw.warnings.append('%s is cut off (%s): read the %d messages before that point'
                            % (path, exc, raw.message_count))
    else:
        if not state['footer']:
            raw.complete = False
            raw.warnings.append('%s ends without its MCAP footer (recording did not finish): '
                                'read %d messages' % (path, raw.message_count))
    if not state['channels'] and not raw.messages:
        if not raw.complete:
            raise BagError('%s is damaged: no channel or message could be read' % path)
    raw.sort()
    return raw


def _sqlite_messages(raw, db, label):
    """Read topics and messages of one sqlite3 file into ``raw``; return the error, if any."""
    try:
        conn = sqlite3.connect('file:%s?mode=rw' % db, uri=True)
    except sqlite3.Error as exc:
        return exc
    try:
        try:
            topics = {tid: (name, msgtype) for tid, name, msgtype in
                      conn.execute('SELECT id, name, type FROM topics')}
        except sqlite3.Error as exc:
            return exc
        for name, msgtype in topics.values():
            raw.types.setdefault(name, msgtype)
        try:
            for tid, stamp, data in conn.execute(
                    'SELECT topic_id, timestamp, data FROM messages ORDER BY id'):
                if tid in topics:
                    raw.add(topics[tid][0], topics[tid][1], stamp, data)
        except sqlite3.Error as exc:
            raw.complete = False
            raw.warnings.append('%s is damaged after %d messages (%s): read what came before'
                                % (label, raw.message_count, exc))
    finally:
        conn.close()
    return None


def _repaired_copy(path, workdir):
    """
    Copy a cut-off sqlite3 file, trimmed to whole pages and its page count set to match.

    SQLite refuses a file shorter than the page count its header claims; with the count
    corrected, every page that is still there can be read.
    """
    data = bytearray(Path(path).read_bytes())
    page = struct.unpack('>H', data[16:18])[0]
    page = 65536 if page == 1 else page
    if page < 512 or len(data) < page:
        return None
    pages = len(data) // page
    del data[pages * page:]
    data[28:32] = struct.pack('>I', pages)
    copy = Path(workdir) / 'repaired.db3'
    copy.write_bytes(bytes(data))
    return copy


def _read_sqlite_file(path):
    """Read a rosbag2 sqlite3 database row by row, keeping what is readable."""
    raw = RawBag(path, 'sqlite3')
    try:
        with open(path, 'rb') as f:
            head = f.read(len(SQLITE_MAGIC))
    except OSError as exc:
        raise BagError('cannot read %s: %s' % (path, exc.strerror)) from None
    if not head:
        raise BagError('%s is empty' % path)
    if head != SQLITE_MAGIC:
        raise BagError('%s is not an SQLite database' % path)
    error = _sqlite_messages(raw, path, path)
    if error is not None:
        import tempfile
        with tempfile.TemporaryDirectory() as workdir:
            copy = _repaired_copy(path, workdir)
            raw = RawBag(path, 'sqlite3')
            if copy is None or _sqlite_messages(raw, copy, path) is not None or \
                    not raw.types:
                raise BagError('%s is damaged or not a rosbag2 database: %s'
                               % (path, error)) from None
        raw.complete = False
        raw.warnings.insert(0, '%s is cut off (%s): read the %d messages still in it'
                            % (path, error, raw.message_count))
    raw.sort()
    return raw


def _read_storage_file(path):
    """Read one storage file, choosing the format from its first bytes."""
    path = Path(path)
    try:
        with open(path, 'rb') as f:
            head = f.read(16)
    except OSError as exc:
        raise BagError('cannot read %s: %s' % (path, exc.strerror)) from None
    if not head:
        raise BagError('%s is empty' % path)
    if head.startswith(MCAP_MAGIC):
        return _read_mcap_file(path)
    if head.startswith(SQLITE_MAGIC):
        return _read_sqlite_file(path)
    raise BagError('%s is not a rosbag2 storage file (neither MCAP nor SQLite)' % path)


def _storage_files(directory):
    """Return the mcap / db3 files of a bag directory, in name order."""
    return sorted(p for p in Path(directory).iterdir()
                  if p.is_file() and p.suffix in ('.mcap', '.db3'))


def _merge(parts, path):
    """Merge the RawBags of several storage files of one bag."""
    out = RawBag(path, parts[0].storage)
    for part in parts:
        out.warnings += part.warnings
        out.complete = out.complete and part.complete
        for topic, msgtype in part.types.items():
            out.types.setdefault(topic, msgtype)
        for topic, msgs in part.messages.items():
            out.messages.setdefault(topic, []).extend(msgs)
    out.sort()
    return out


def read_bag(path):
    """
    Read every message of a rosbag2 bag.

    Parameters
    ----------
    path : str or Path
        A bag directory (with or without ``metadata.yaml``) or a single ``.mcap`` / ``.db3``.

    Returns
    -------
    RawBag
        Serialized messages per topic; ``warnings`` says what was wrong with an unfinished or
        cut-off recording.

    Raises
    ------
    BagError
        The path does not exist, is empty, holds no bag, or the bag is damaged beyond reading.

    """
    path = Path(path)
    if not path.exists():
        raise BagError('%s: no such file or directory' % path)
    if path.is_file():
        return _read_storage_file(path)
    if not path.is_dir():
        raise BagError('%s is neither a bag directory nor a storage file' % path)
    files = _storage_files(path)
    meta = path / 'metadata.yaml'
    if not files:
        if meta.exists():
            raise BagError('%s: metadata.yaml names no readable .mcap or .db3 file' % path)
        if not any(path.iterdir()):
            raise BagError('%s is an empty directory, not a bag' % path)
        raise BagError('%s is not a rosbag2 bag (no metadata.yaml, .mcap or .db3 file)' % path)
    problem = None
    if meta.exists():
        try:
            raw = _read_complete(path)
        except Exception as exc:  # rosbags raises several kinds; fall back to a raw scan
            problem = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        else:
            return raw
    parts = [_read_storage_file(f) for f in files]
    raw = _merge(parts, path)
    if problem is not None:
        raw.warnings.insert(0, 'rosbags could not read %s (%s); scanned the storage files'
                            % (path, problem))
    else:
        raw.warnings.insert(0, '%s has no metadata.yaml (recording did not finish); scanned '
                            'the storage files' % path)
    raw.complete = False
    return raw


# ----------------------------------------------------------------------------- decoding


def _find_topic(raw, base):
    """Return the bag topic whose last name component is ``base`` (prefer ``/base``)."""
    if '/' + base in raw.types:
        return '/' + base
    for name in sorted(raw.types):
        if name.rsplit('/', 1)[-1] == base:
            return name
    return None


def _first(seq, default=math.nan):
    return float(seq[0]) if len(seq) else default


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
        ``setpoint``: position / velocity / acceleration; ``tip_accel``: ``x``;
        ``joint_states``: position / velocity.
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
        pts = [(r, m, m.points[0] if len(m.points) else None) for r, m in rows]
        pts = [(r, m, p) for r, m, p in pts if p is not None]
        data.setpoint = Series(
            [to_ns(m.header.stamp) for _, m, _ in pts], [r for r, _, _ in pts],
            position=[_first(p.positions) for _, _, p in pts],
            velocity=[_first(p.velocities) for _, _, p in pts],
            acceleration=[_first(p.accelerations) for _, _, p in pts])
    if data.topics[TIP_ACCEL]:
        rows = _decode_all(store, raw, data.topics[TIP_ACCEL], data.warnings)
        data.tip_accel = Series([to_ns(m.header.stamp) for _, m in rows], [r for r, _ in rows],
                                x=[m.linear_acceleration.x for _, m in rows])
    if data.topics[JOINT_STATES]:
        rows = _decode_all(store, raw, data.topics[JOINT_STATES], data.warnings)
        data.joint_states = Series([to_ns(m.header.stamp) for _, m in rows], [r for r, _ in rows],
                                   position=[_first(m.position) for _, m in rows],
                                   velocity=[_first(m.velocity) for _, m in rows])
    for base in (MOVE_PLAN, VIBRATION_REPORT):
        if data.topics[base]:
            rows = _decode_all(store, raw, data.topics[base], data.warnings)
            setattr(data, base, [_status_dict(m, r) for r, m in rows])
    diagnostics = data.topics[DIAGNOSTICS.lstrip('/')]
    if diagnostics:
        data.diagnostics_count = len(raw.messages.get(diagnostics, ()))
    return data


# ----------------------------------------------------------------------------- moves


def _plan_window(plan):
    """Return the ``(start_ns, end_ns)`` of an accepted plan, None when it has no usable one."""
    try:
        parsed = MovePlan.from_values(plan['values'])
    except ValueError:
        return None
    return parsed.start_stamp_ns, parsed.end_stamp_ns


def _moves_from_setpoints(sp, tol=1e-12):
    """Find moves as runs of setpoint samples that are not a hold at rest."""
    if sp is None or len(sp) < 2:
        return []
    p, v, a = sp['position'], sp['velocity'], sp['acceleration']
    v = np.nan_to_num(v)
    a = np.nan_to_num(a)
    moving = np.zeros(len(sp), dtype=bool)
    moving[1:] = (np.abs(np.diff(p)) > tol) | (np.abs(v[1:]) > tol) | (np.abs(a[1:]) > tol)
    moving[0] = (abs(v[0]) > tol) or (abs(a[0]) > tol)
    moves = []
    idx = np.flatnonzero(moving)
    if not len(idx):
        return moves
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    for n, run in enumerate(runs, start=1):
        first, last = int(run[0]), int(run[-1])
        start = first - 1 if first > 0 else first
        moves.append({'move_id': n, 'source': 'setpoint',
                      'start_ns': int(sp.stamp_ns[start]), 'end_ns': int(sp.stamp_ns[last]),
                      'start_position': float(p[start]), 'target_position': float(p[last]),
                      'truncated': last == len(sp) - 1 or (first == 0 and moving[0]),
                      'plan': None})
    return moves


def find_moves(data):
    """
    List the moves of a recorded run.

    From the accepted ``move_plan`` statuses (start/end stamps on the sample clock), or, when no
    plan was recorded, from the ``setpoint`` stream (a move is a run of samples that differ from
    a hold at rest; start and end are then known to one sample period).

    Parameters
    ----------
    data : LoopData
        Decoded bag.

    Returns
    -------
    list of dict
        ``move_id, source, start_ns, end_ns, start_position, target_position, plan``; rejected
        plans come with ``rejected=True`` and no window.

    """
    moves = []
    for plan in data.move_plan:
        values = plan['values']
        move = {'move_id': values.get('move_id', len(moves) + 1), 'source': 'move_plan',
                'start_position': values.get('start_position'),
                'target_position': values.get('target_position'), 'plan': plan,
                'rejected': plan['level'] >= 2, 'truncated': False}
        window = _plan_window(plan)
        if window is None:
            move['rejected'] = True
        else:
            move['start_ns'], move['end_ns'] = window
        moves.append(move)
    if not moves:
        moves = _moves_from_setpoints(data.setpoint)
    return moves


# ----------------------------------------------------------------------------- metrics


def _reports_by_id(data):
    out = {}
    for rep in data.vibration_report:
        key = rep['values'].get('move_id')
        if key is not None:
            out[str(key)] = rep
    return out


def analyze(data, tolerance=None, window_s=None):
    """
    Recompute every move's settling metrics from the raw tip acceleration.

    Each accepted move is observed from its start to the next move's start (or the end of the
    recorded ``tip_accel``), cut to ``window_s`` after its end when given, with the monitor's
    observation logic, :func:`ascurve_ros.core.measure.observe_move`, on the samples' own
    stamps.

    Parameters
    ----------
    data : LoopData
        Decoded bag.
    tolerance : float, optional
        Settling band [m/s^2]; default: the one in the recorded report, else 0.1.
    window_s : float, optional
        Seconds after each move's end to observe at most.

    Returns
    -------
    list of dict
        One row per move: the plan's parameters, the recomputed metrics, and the monitor's
        values under ``monitor`` (empty when no report was recorded for it).

    """
    moves = find_moves(data)
    reports = _reports_by_id(data)
    tip = data.tip_accel
    rows = []
    accepted = [m for m in moves if not m.get('rejected')]
    for move in moves:
        plan_values = move['plan']['values'] if move['plan'] else {}
        row = {'move_id': move['move_id'], 'source': move['source'],
               'status': 'rejected' if move.get('rejected') else 'ok'}
        for key in ('profile', 'tuning', 'beta', 'gamma', 'natural_frequency_hz', 'amax',
                    'duration_s'):
            if key in plan_values:
                row[key] = plan_values[key]
        row['start_position'] = move.get('start_position')
        row['target_position'] = move.get('target_position')
        report = reports.get(str(move['move_id']))
        row['monitor'] = ({k: report['values'].get(k) for k in REPORT_KEYS + ('tolerance',)}
                          if report else {})
        if report:
            row['monitor']['level'] = report['level']
        if move.get('rejected'):
            row['reason'] = move['plan']['message'] if move['plan'] else ''
            rows.append(row)
            continue
        tol = tolerance
        if tol is None:
            tol = float(report['values'].get('tolerance', DEFAULT_TOLERANCE)) if report else \
                DEFAULT_TOLERANCE
        row['tolerance'] = tol
        start, end = move['start_ns'], move['end_ns']
        later = [m['start_ns'] for m in accepted if m['start_ns'] > start]
        stop = min(later) if later else None
        if window_s is not None:
            cut = end + int(round(window_s * 1e9))
            stop = cut if stop is None else min(stop, cut)
        row['start_ns'], row['end_ns'] = start, end
        row['move_time_s'] = (end - start) / 1e9
        if tip is None or not len(tip):
            row['status'] = 'no tip_accel'
            rows.append(row)
            continue
        amax = plan_values.get('amax')
        amax = float(amax) if isinstance(amax, (int, float)) and amax > 0 else None
        fn = plan_values.get('natural_frequency_hz')
        seen = observe_move(tip.stamp_ns, tip['x'], start, end, tol, stop_ns=stop, amax=amax,
                            model_fn_hz=fn if isinstance(fn, (int, float)) else None)
        row['samples'] = seen.samples
        if not seen.complete:
            row['status'] = 'incomplete'
            rows.append(row)
            continue
        row.update({k: _plain(v) for k, v in seen.metrics.items()})
        row['samples'] = seen.samples
        row['observed_s'] = seen.observed_after_end_s
        if move.get('truncated') or not row['settled']:
            row['status'] = 'incomplete'
        rows.append(row)
    return rows


def _plain(value):
    """Make numpy scalars JSON-friendly."""
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def compare(rows):
    """
    Return the largest |bag - monitor| difference of each compared metric.

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.

    Returns
    -------
    dict
        Metric -> max absolute difference over the moves that have both values.

    """
    out = {}
    for key in REPORT_KEYS:
        diffs = []
        for row in rows:
            mine, theirs = row.get(key), row.get('monitor', {}).get(key)
            if isinstance(mine, (int, float)) and isinstance(theirs, (int, float)) \
                    and math.isfinite(mine) and math.isfinite(theirs):
                diffs.append(abs(mine - theirs))
        if diffs:
            out[key] = max(diffs)
    return out


# ----------------------------------------------------------------------------- output

TABLE_COLUMNS = (
    ('move', 'move_id', '{}'), ('profile', 'profile', '{}'), ('beta', 'beta', '{:.3f}'),
    ('gamma', 'gamma', '{:.3f}'), ('target', 'target_position', '{:.4f}'),
    ('move_s', 'move_time_s', '{:.3f}'), ('settle_s', 'settling_time_s', '{:.3f}'),
    ('monitor_s', ('monitor', 'settling_time_s'), '{:.3f}'),
    ('peak', 'residual_peak', '{:.4f}'), ('monitor_peak', ('monitor', 'residual_peak'), '{:.4f}'),
    ('fn_hz', 'fn_estimate_hz', '{:.2f}'), ('status', 'status', '{}'))


def _cell(row, key, fmt):
    value = row.get(key[0], {}).get(key[1]) if isinstance(key, tuple) else row.get(key)
    if value is None or value == '':
        return '-'
    try:
        return fmt.format(value)
    except (ValueError, TypeError):
        return str(value)


def format_table(rows):
    """
    Render the per-move metrics as a fixed-width text table.

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.

    Returns
    -------
    str
        Header and one line per move.

    """
    cells = [[c[0] for c in TABLE_COLUMNS]]
    for row in rows:
        cells.append([_cell(row, key, fmt) for _, key, fmt in TABLE_COLUMNS])
    widths = [max(len(r[i]) for r in cells) for i in range(len(TABLE_COLUMNS))]
    return '\n'.join('  '.join(c.rjust(w) for c, w in zip(r, widths)) for r in cells)


CSV_FIELDS = ('move_id', 'source', 'status', 'profile', 'tuning', 'beta', 'gamma',
              'natural_frequency_hz', 'start_position', 'target_position', 'start_ns', 'end_ns',
              'move_time_s', 'tolerance', 'settling_time_s', 'settled_at_s', 'residual_peak',
              'settled', 'fn_estimate_hz', 'samples', 'monitor_settling_time_s',
              'monitor_settled_at_s', 'monitor_residual_peak', 'monitor_fn_estimate_hz')


def write_csv(rows, fileobj):
    """
    Write the per-move metrics as CSV (monitor values in ``monitor_*`` columns).

    Parameters
    ----------
    rows : list of dict
        Output of :func:`analyze`.
    fileobj : file
        Text file open for writing.

    """
    writer = csv.DictWriter(fileobj, fieldnames=CSV_FIELDS, extrasaction='ignore')
    writer.writeheader()
    for row in rows:
        flat = dict(row)
        for key, value in row.get('monitor', {}).items():
            flat['monitor_' + key] = value
        writer.writerow(flat)


def summary(data, rows, path):
    """
    Return the JSON-able summary of an analysis.

    Parameters
    ----------
    data : LoopData
        Decoded bag.
    rows : list of dict
        Output of :func:`analyze`.
    path : str
        The bag path as given.

    Returns
    -------
    dict
        ``bag, storage, complete, topics, warnings, moves, max_difference``.

    """
    return {'bag': str(path), 'storage': data.raw.storage, 'complete': data.raw.complete,
            'topics': {t: {'type': data.raw.types[t], 'count': c}
                       for t, c in data.raw.counts().items()},
            'warnings': data.warnings, 'moves': rows, 'max_difference': compare(rows)}


def add_analyze_arguments(parser):
    """
    Add the ``ascurve analyze`` arguments to an argparse parser.

    Parameters
    ----------
    parser : argparse.ArgumentParser
        The (sub)command parser.

    """
    parser.add_argument('bag', metavar='BAG',
                        help='rosbag2 bag directory (mcap or sqlite3), or one .mcap/.db3 file')
    parser.add_argument('--json', action='store_true', help='print the result as JSON')
    parser.add_argument('--csv', metavar='FILE', help='also write the per-move table as CSV')
    parser.add_argument('--png', metavar='DIR',
                        help='write one figure per move (base acceleration, tip vibration, '
                             'tolerance band, settling instant) into DIR')
    parser.add_argument('--tolerance', type=float, default=None,
                        help="settling band [m/s^2] (default: the recorded report's, else 0.1)")
    parser.add_argument('--window', type=float, default=None, metavar='S',
                        help="observe at most S seconds after each move's end "
                             '(default: until the next move)')


def run_analyze(args, out=None, err=None):
    """
    Run ``ascurve analyze`` on parsed arguments.

    Parameters
    ----------
    args : argparse.Namespace
        From a parser set up by :func:`add_analyze_arguments`.
    out, err : file, optional
        Streams for results and messages (default stdout / stderr).

    Returns
    -------
    int
        0 on success, 2 when the path holds no readable bag or a bad option was given.

    """
    out = sys.stdout if out is None else out
    err = sys.stderr if err is None else err
    if args.tolerance is not None and not (math.isfinite(args.tolerance) and args.tolerance > 0):
        print('ascurve analyze: --tolerance must be finite and > 0, got %r' % args.tolerance,
              file=err)
        return 2
    if args.window is not None and not (math.isfinite(args.window) and args.window > 0):
        print('ascurve analyze: --window must be finite and > 0, got %r' % args.window,
              file=err)
        return 2
    try:
        data = load_loop(args.bag)
    except BagError as exc:
        print('ascurve analyze: %s' % exc, file=err)
        return 2
    rows = analyze(data, tolerance=args.tolerance, window_s=args.window)
    for warning in data.warnings:
        print('ascurve analyze: warning: %s' % warning, file=err)
    try:
        if args.png:
            from ascurve_ros.bag_plots import plot_moves
            written = plot_moves(data, rows, args.png)
            if not args.json:
                for p in written:
                    print('wrote %s' % p, file=err)
        if args.csv:
            with open(args.csv, 'w', newline='') as f:
                write_csv(rows, f)
    except OSError as exc:
        print('ascurve analyze: cannot write %s: %s' % (exc.filename, exc.strerror), file=err)
        return 2
    if args.json:
        json.dump(summary(data, rows, args.bag), out, indent=2, default=_plain)
        out.write('\n')
        return 0
    counts = data.raw.counts()
    print('bag %s (%s%s): %d messages on %d topics' % (
        args.bag, data.raw.storage, '' if data.raw.complete else ', incomplete',
        data.raw.message_count, len(counts)), file=out)
    for topic, count in sorted(counts.items()):
        print('  %-22s %-40s %d' % (topic, data.raw.types[topic], count), file=out)
    if not rows:
        print('no moves found', file=out)
        return 0
    print(format_table(rows), file=out)
    diffs = compare(rows)
    if diffs:
        print('largest |bag - monitor| difference: ' + ', '.join(
            '%s %.4g' % kv for kv in diffs.items()), file=out)
    return 0


def main(argv=None):
    """Run the analysis as ``python -m ascurve_ros.bag BAG ...``."""
    import argparse
    parser = argparse.ArgumentParser(prog='ascurve analyze',
                                     description='Analyse a rosbag2 bag of the loop.')
    add_analyze_arguments(parser)
    return run_analyze(parser.parse_args(argv))


if __name__ == '__main__':
    sys.exit(main())


__all__ = ['BagError', 'RawBag', 'LoopData', 'Series', 'read_bag', 'load_loop', 'find_moves',
           'analyze', 'compare', 'format_table', 'write_csv', 'summary',
           'add_analyze_arguments', 'run_analyze']
