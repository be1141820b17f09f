"""
Read rosbag2 bags (mcap or sqlite3), finished or cut off, into serialized messages per topic.

:func:`read_bag` reads a bag directory (or a single ``.mcap`` / ``.db3`` file) written by
``bag_recorder``, ``ros2 bag record`` or any rosbag2 writer.  A bag whose recording did not
finish (no ``metadata.yaml``, an mcap without its summary, a cut-off file) is read up to its last
complete record, with a warning; a path that holds no bag raises :class:`BagError` with a
one-line message.  Pure Python on ``rosbags`` (no rclpy).
"""

from pathlib import Path
import sqlite3
import struct

MCAP_MAGIC = b'\x89MCAP0\r\n'
SQLITE_MAGIC = b'SQLite format 3\x00'


class BagError(Exception):
    """The path holds no readable bag (message is one line, naming the path)."""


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
