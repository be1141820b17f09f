"""
Run ascurve_ros nodes as real processes in a ROS domain of their own.

Used by ``ascurve demo`` and by the process tests (``test/ros_harness.py``).  No rclpy here.

- :class:`DomainLease` takes a ``ROS_DOMAIN_ID`` no other cooperating process on this machine
  holds: an exclusive ``fcntl.flock`` on ``/tmp/ascurve_ros_domains/<id>.lock``, held until
  :meth:`DomainLease.release` (or the process dies, when the kernel drops the lock).  A domain
  released recently is reused only when no rested one is free.
- :func:`node_env` is the environment for a child process in that domain.
- :class:`NodeProcess` starts an executable (``<venv>/bin/<exe> --ros-args ...``) with its
  output captured to a log file (or its stdout read line by line, as :class:`RecorderHandle`
  does), and stops it with SIGINT, then SIGTERM, then SIGKILL, each with a bounded wait.
- :func:`start_recorder` runs ``bag_recorder`` as a :class:`RecorderHandle`, which waits on
  the recorder's status lines.
"""

import fcntl
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import threading
import time

LOCK_DIR = Path('/tmp/ascurve_ros_domains')
DOMAIN_RANGE_ENV = 'ASCURVE_ROS_DOMAINS'
DEFAULT_DOMAINS = (1, 100)
#: A domain released less than this ago is taken only when no other is free [s].
REST_S = 30.0


def _domain_range():
    """Return the (first, last) domain ids to choose from."""
    spec = os.environ.get(DOMAIN_RANGE_ENV, '')
    if spec:
        lo, _, hi = spec.partition('-')
        first, last = int(lo), int(hi or lo)
        if not 0 <= first <= last <= 232:
            raise ValueError('%s must be "lo-hi" within 0..232, got %r' % (DOMAIN_RANGE_ENV, spec))
        return first, last
    return DEFAULT_DOMAINS


class DomainLease:
    """
    An exclusively held ``ROS_DOMAIN_ID``.

    Parameters
    ----------
    timeout : float
        Seconds to keep trying when every domain is taken.

    Attributes
    ----------
    domain_id : int
        The domain held.

    """

    def __init__(self, timeout=30.0):
        # Set first: __del__ releases, and a bad domain range raises before the loop below.
        self._fd = None
        self.domain_id = None
        LOCK_DIR.mkdir(mode=0o777, exist_ok=True)
        try:
            os.chmod(LOCK_DIR, 0o1777)
        except OSError:
            pass
        first, last = _domain_range()
        ids = list(range(first, last + 1))
        # Start at a pid-dependent place so concurrent runs rarely contend for the same file.
        shift = os.getpid() % len(ids)
        ids = ids[shift:] + ids[:shift]
        deadline = time.monotonic() + timeout
        while self._fd is None:
            # First choice: a domain nobody used for REST_S (participants of killed processes
            # linger in DDS discovery for a while); then any free one.
            for fresh in (True, False):
                for domain in ids:
                    if fresh and not self._rested(domain):
                        continue
                    fd = self._try_lock(domain)
                    if fd is not None:
                        self._fd, self.domain_id = fd, domain
                        break
                if self._fd is not None:
                    break
            else:
                if time.monotonic() > deadline:
                    raise RuntimeError('no free ROS domain in %d..%d after %.0f s (locks in %s)'
                                       % (first, last, timeout, LOCK_DIR))
                time.sleep(0.2)  # polling for a lock to free up, not synchronisation

    @staticmethod
    def _rested(domain):
        try:
            return time.time() - (LOCK_DIR / ('%d.lock' % domain)).stat().st_mtime > REST_S
        except OSError:
            return True

    @staticmethod
    def _try_lock(domain):
        path = LOCK_DIR / ('%d.lock' % domain)
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError:
            return None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            return None
        os.ftruncate(fd, 0)
        os.write(fd, ('%d\n' % os.getpid()).encode())
        return fd

    def release(self):
        """Give the domain back (idempotent)."""
        if self._fd is not None:
            os.utime(self._fd)  # marks the release time (see REST_S)
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.release()

    def __del__(self):
        self.release()


def node_env(domain_id, base=None):
    """
    Return the environment for a node process in ``domain_id``.

    Parameters
    ----------
    domain_id : int
        The ``ROS_DOMAIN_ID`` to use.
    base : dict, optional
        Starting environment (default ``os.environ``).

    Returns
    -------
    dict
        Environment with the domain set, unbuffered and uncoloured output.

    """
    env = dict(os.environ if base is None else base)
    env['ROS_DOMAIN_ID'] = str(int(domain_id))
    env.pop('ROS_LOCALHOST_ONLY', None)
    env.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    env['PYTHONUNBUFFERED'] = '1'
    env['RCUTILS_COLORIZED_OUTPUT'] = '0'
    env.setdefault('RCUTILS_CONSOLE_OUTPUT_FORMAT', '[{severity}] [{name}]: {message}')
    return env


def executable(name):
    """
    Return the path of a console script of this environment.

    Parameters
    ----------
    name : str
        Executable name, e.g. ``'profile_server'``.

    Returns
    -------
    str
        Path next to the running interpreter, else found on ``PATH``.

    """
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if found is None:
        raise FileNotFoundError('executable %r not found next to %s or on PATH'
                                % (name, sys.executable))
    return found


def _format_value(value):
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, (list, tuple)):
        # Strings quoted: the parameter is read as YAML, where a bare y is the boolean true.
        return '[' + ', '.join("'%s'" % v if isinstance(v, str) else _format_value(v)
                               for v in value) + ']'
    return str(value)


def ros_args(params=None, params_file=None, name=None, remaps=None, extra=None):
    """
    Return a ``--ros-args`` argument list.

    Parameters
    ----------
    params : dict, optional
        Parameter overrides (``-p name:=value``), applied after the file.
    params_file : str or Path, optional
        A ``--params-file``.
    name : str, optional
        Node name remap (``-r __node:=name``).
    remaps : dict, optional
        Topic remaps (``-r from:=to``).
    extra : list of str, optional
        More arguments appended as given.

    Returns
    -------
    list of str
        Arguments starting with ``--ros-args``.

    """
    args = ['--ros-args']
    if name:
        args += ['-r', '__node:=%s' % name]
    for src, dst in (remaps or {}).items():
        args += ['-r', '%s:=%s' % (src, dst)]
    if params_file is not None:
        args += ['--params-file', str(params_file)]
    for key, value in (params or {}).items():
        args += ['-p', '%s:=%s' % (key, _format_value(value))]
    return args + list(extra or [])


class NodeProcess:
    """
    One node executable running as a child process.

    Parameters
    ----------
    exe : str or list of str
        Console script name (``'servo_sim'``), a path, or a command (``[python, '-m', mod]``).
    domain_id : int or None
        ``ROS_DOMAIN_ID`` of the child (None: the one of ``env``, unchanged).
    log_path : str or Path
        File receiving the child's output (its stderr only with ``read_lines``).
    params, params_file, name, remaps, extra
        As for :func:`ros_args`.
    env : dict, optional
        Base environment (default ``os.environ``).
    args : list of str, optional
        The executable's own arguments, before ``--ros-args``.
    read_lines : bool
        Read the child's stdout line by line into :attr:`lines` (see :meth:`wait_for_line`).

    Attributes
    ----------
    lines : list of str
        The child's stdout lines so far (with ``read_lines``).

    """

    def __init__(self, exe, domain_id, log_path, params=None, params_file=None, name=None,
                 remaps=None, extra=None, env=None, args=(), read_lines=False):
        self.exe = exe if isinstance(exe, str) else ' '.join(exe)
        self.log_path = Path(log_path)
        self.log_path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(exe, str):
            command = [exe if os.sep in exe else executable(exe)]
        else:
            command = list(exe)
        self.argv = command + list(args) + ros_args(params, params_file, name, remaps, extra)
        if domain_id is None:
            child_env = dict(os.environ if env is None else env)
            child_env['PYTHONUNBUFFERED'] = '1'
        else:
            child_env = node_env(domain_id, env)
        self._log = open(self.log_path, 'wb')
        self.lines = []
        self._cond = threading.Condition()
        self._reader = None
        self.proc = subprocess.Popen(
            self.argv, stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE if read_lines else self._log,
            stderr=self._log if read_lines else subprocess.STDOUT, env=child_env,
            start_new_session=True, text=read_lines, bufsize=1 if read_lines else -1)
        if read_lines:
            self._reader = threading.Thread(target=self._read, daemon=True)
            self._reader.start()
        self.returncode = None

    def _read(self):
        """Collect the child's stdout lines (reader thread)."""
        for line in self.proc.stdout:
            with self._cond:
                self.lines.append(line.rstrip('\n'))
                self._cond.notify_all()
        with self._cond:
            self._cond.notify_all()

    @property
    def pid(self):
        """Process id of the child."""
        return self.proc.pid

    def running(self):
        """Return True while the child has not exited."""
        return self.proc.poll() is None

    def log(self):
        """Return the captured output so far as text."""
        if not self._log.closed:
            self._log.flush()
        try:
            return self.log_path.read_text(errors='replace')
        except OSError:
            return ''

    def wait_for_line(self, predicate, timeout):
        """
        Wait until a stdout line satisfies ``predicate`` (with ``read_lines``).

        Parameters
        ----------
        predicate : callable
            ``predicate(line) -> bool``.
        timeout : float
            Seconds.

        Returns
        -------
        str or None
            The first matching line, None on timeout or when the child exited.

        Raises
        ------
        RuntimeError
            The process was started without ``read_lines`` (no line would ever arrive).

        """
        if self._reader is None:
            raise RuntimeError('%s was started without read_lines: its output goes to %s'
                               % (self.exe, self.log_path))
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for line in self.lines:
                    if predicate(line):
                        return line
                left = deadline - time.monotonic()
                reading = self._reader is not None and self._reader.is_alive()
                done = self.proc.poll() is not None and not reading
                if left <= 0 or done:
                    return None
                self._cond.wait(min(left, 0.5))

    def stop(self, sigint_wait=5.0, sigterm_wait=3.0, sigkill_wait=3.0, first=signal.SIGINT):
        """
        Stop the child: SIGINT, then SIGTERM, then SIGKILL, each with a bounded wait.

        Parameters
        ----------
        sigint_wait, sigterm_wait, sigkill_wait : float
            Seconds to wait after each signal.
        first : int
            Signal to start from (``SIGTERM`` skips SIGINT, ``SIGKILL`` kills at once).

        Returns
        -------
        int or None
            The exit code (negative: killed by that signal), None if it could not be reaped.

        """
        steps = ((signal.SIGINT, sigint_wait), (signal.SIGTERM, sigterm_wait),
                 (signal.SIGKILL, sigkill_wait))
        steps = steps[[sig for sig, _ in steps].index(first):]
        for sig, wait in steps:
            if self.proc.poll() is not None:
                break
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                break
            try:
                self.proc.wait(timeout=wait)
            except subprocess.TimeoutExpired:
                if sig == signal.SIGINT:
                    self._dump_stacks('did not end %g s after SIGINT' % wait)
                continue
        self.returncode = self.proc.poll()
        if self._reader is not None:
            self._reader.join(timeout=sigkill_wait)
        if not self._log.closed:
            self._log.close()
        return self.returncode

    def _dump_stacks(self, why):
        """Append the child's thread stacks (``py-spy dump``, where installed) to its log."""
        spy = shutil.which('py-spy', path=os.path.dirname(sys.executable)) or shutil.which(
            'py-spy')
        if spy is None or self._log.closed:
            return
        try:
            done = subprocess.run([spy, 'dump', '--native', '--pid', str(self.proc.pid)],
                                  capture_output=True, text=True, timeout=20)
            text = done.stdout + done.stderr
        except (OSError, subprocess.TimeoutExpired) as exc:
            text = 'py-spy dump failed: %s\n' % exc
        self._log.write(('--- %s; its stacks (py-spy dump --native):\n%s'
                         % (why, text)).encode())
        self._log.flush()

    def describe(self, tail=4000):
        """
        Return a failure message: command, state and the end of the log.

        Parameters
        ----------
        tail : int
            Characters of the log to include.

        Returns
        -------
        str
            Multi-line description.

        """
        state = 'running' if self.running() else 'exited %s' % self.proc.returncode
        text = self.log()
        return '--- %s (%s): %s\n%s' % (self.exe, state, ' '.join(self.argv), text[-tail:])

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


class RecorderHandle(NodeProcess):
    """
    A running ``bag_recorder``, waited on through its status lines.

    Parameters
    ----------
    out_dir : str or Path
        The bag being written.
    argv : list of str
        The recorder's arguments (before ``--ros-args``).
    env : dict
        Its environment (with its ``ROS_DOMAIN_ID``).
    log_path : str or Path
        File for its stderr (ROS log output).
    ros_args_extra : list of str, optional
        Arguments after ``--ros-args``.

    Attributes
    ----------
    out_dir : pathlib.Path
        The bag being written.
    lines : list of str
        Its status lines so far (``bag_recorder: ...``).

    """

    def __init__(self, out_dir, argv, env, log_path, ros_args_extra=None):
        self.out_dir = Path(out_dir)
        super().__init__([sys.executable, '-m', 'ascurve_ros.nodes.bag_recorder'], None,
                         log_path, env=env, args=argv, extra=ros_args_extra, read_lines=True)

    def wait_subscribed(self, topics, timeout=10.0):
        """
        Wait until the recorder has subscribed to every one of ``topics``.

        Parameters
        ----------
        topics : iterable of str
            Fully resolved names (``'/tip_accel'``).
        timeout : float
            Seconds for all of them.

        Returns
        -------
        bool
            True when all were subscribed in time.

        """
        deadline = time.monotonic() + timeout
        for topic in topics:
            if self.wait_for_line(lambda ln, t=topic: ln.startswith(
                    'bag_recorder: subscribed %s ' % t), max(0.0, deadline - time.monotonic())) \
                    is None:
                return False
        return True

    def counts(self):
        """
        Return the message counts of the last progress (or closing) line.

        Returns
        -------
        dict
            Topic -> messages written so far (empty before the first progress line).

        """
        with self._cond:
            lines = list(self.lines)
        for line in reversed(lines):
            if line.startswith(_COUNT_LINES):
                return _parse_counts(line)
        return {}

    def wait_for_count(self, topic, count, timeout=10.0):
        """
        Wait until the recorder reports at least ``count`` messages written on ``topic``.

        Parameters
        ----------
        topic : str
            Fully resolved name.
        count : int
            Messages.
        timeout : float
            Seconds (progress lines come once a second).

        Returns
        -------
        bool
            True when reached in time.

        """
        return self.wait_for_line(
            lambda ln: ln.startswith(_COUNT_LINES) and _parse_counts(ln).get(topic, 0) >= count,
            timeout) is not None

    def stop(self, sig=signal.SIGINT, timeout=10.0):
        """
        Stop the recorder with ``sig`` (the bag is closed and readable), harder if it hangs.

        Parameters
        ----------
        sig : int
            Signal to send first (SIGINT or SIGTERM; SIGKILL leaves an unfinished bag).
        timeout : float
            Seconds to wait after each signal.

        Returns
        -------
        int
            The exit code (negative when killed).

        """
        return super().stop(timeout, timeout, timeout, first=sig)


#: Status lines that carry message counts.
_COUNT_LINES = ('bag_recorder: recorded ', 'bag_recorder: closed ')


def _parse_counts(line):
    """Parse ``... N messages (/a n, /b m)`` into ``{'/a': n, '/b': m}``."""
    inner = line[line.find('(') + 1:line.rfind(')')]
    out = {}
    for part in inner.split(', '):
        name, _, num = part.rpartition(' ')
        if name and num.isdigit():
            out[name] = int(num)
    return out


def start_recorder(out_dir, storage='mcap', topics=None, env=None, log_path=None,
                   ros_args=None):
    """
    Start ``bag_recorder`` as a child process recording into ``out_dir``.

    ``ascurve demo --bag DIR`` calls this with the demo's environment (its ``ROS_DOMAIN_ID``)
    before starting the nodes, waits with :meth:`RecorderHandle.wait_subscribed` before the
    first goal (so the plans are recorded), with :meth:`RecorderHandle.wait_for_count` for the
    last report, and calls :meth:`RecorderHandle.stop` at the end, which closes the bag.

    Parameters
    ----------
    out_dir : str or Path
        Bag directory to create (must not exist).
    storage : str
        ``'mcap'`` (default) or ``'sqlite3'``.
    topics : list of str, optional
        Topics to record (default: the loop's topics, ``messages.LOOP_TOPICS``).
    env : dict, optional
        Environment of the child (default ``os.environ``).
    log_path : str or Path, optional
        File for the recorder's stderr (ROS log output; default: discarded).
    ros_args : list of str, optional
        Extra arguments after ``--ros-args``.

    Returns
    -------
    RecorderHandle
        The running recorder.

    Raises
    ------
    FileExistsError
        ``out_dir`` exists already.

    """
    out_dir = Path(out_dir)
    if out_dir.exists():
        raise FileExistsError('bag output %s already exists' % out_dir)
    if storage not in ('mcap', 'sqlite3'):
        raise ValueError("storage must be 'mcap' or 'sqlite3', got %r" % (storage,))
    argv = ['-o', str(out_dir), '-s', storage, '--progress'] + list(topics or [])
    return RecorderHandle(out_dir, argv, env, os.devnull if log_path is None else log_path,
                          ros_args)
