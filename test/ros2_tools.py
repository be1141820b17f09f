"""
The real ``ros2`` CLI and ``ros2 launch`` for tests that use them as a user would.

``../shared/ros2-tools/install.sh`` (beside the clone) installs them from their jazzy sources
into this venv; without that folder the tests that use them skip, so a user's clone still
passes.  :func:`ros2_workspace` (the session fixture ``ros2`` of ``conftest.py``) installs
them (idempotent: ``scripts/setup --test`` usually has already) and builds the package with
colcon into a temporary workspace, since ``ros2 run`` / ``ros2 launch`` find packages through
the ament index of an install space.

``ros2.command(*args)`` returns the argv of ``ros2 <args>`` in a shell that sourced the
workspace's ``setup.bash``; :meth:`Ros2.run` runs one to completion, :meth:`Ros2.start` starts
one in a process group of its own, and :func:`interrupt` sends SIGINT to that whole group,
which is what Ctrl-C in a terminal does.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

ROOT = Path(__file__).resolve().parents[1]
TOOLS = ROOT.parent / 'shared' / 'ros2-tools' / 'install.sh'


class Ros2:
    """The installed ``ros2`` CLI with a colcon workspace of this package."""

    def __init__(self, venv, install):
        self.venv = Path(venv)
        self.install = Path(install)

    def env(self, base):
        """Return ``base`` (a node environment) with the venv's tools and ament index first."""
        env = dict(base)
        env['PATH'] = '%s:%s' % (self.venv / 'bin', env.get('PATH', '/usr/bin:/bin'))
        env['AMENT_PREFIX_PATH'] = str(self.venv)
        env.pop('VIRTUAL_ENV', None)
        return env

    def command(self, *args):
        """Return the argv of ``ros2 <args>`` in a shell that sourced the workspace."""
        script = 'source "%s" && exec ros2 "$@"' % (self.install / 'setup.bash')
        return ['bash', '-c', script, 'ros2'] + [str(a) for a in args]

    def run(self, base_env, *args, timeout=60):
        """Run ``ros2 <args>`` to completion; return the CompletedProcess (text output)."""
        return subprocess.run(self.command(*args), env=self.env(base_env), capture_output=True,
                              text=True, timeout=timeout)

    def start(self, base_env, log_path, *args):
        """Start ``ros2 <args>`` in a new process group, output to ``log_path``."""
        log = open(log_path, 'w')
        try:
            return subprocess.Popen(self.command(*args), env=self.env(base_env), stdout=log,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        finally:
            log.close()


def interrupt(proc):
    """Send SIGINT to the process group of ``proc``, as Ctrl-C in its terminal would."""
    os.killpg(proc.pid, signal.SIGINT)


def stop_group(proc, timeout=20.0):
    """Make sure the process group of ``proc`` is gone (SIGINT, then SIGKILL); return rc."""
    if proc.poll() is None:
        try:
            interrupt(proc)
            return proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            pass
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    return proc.wait(timeout=timeout)


def wait_for_text(path, texts, timeout):
    """Wait until the file contains every text (bounded); return its content."""
    deadline = time.monotonic() + timeout
    while True:
        content = Path(path).read_text() if Path(path).exists() else ''
        if all(t in content for t in texts):
            return content
        assert time.monotonic() < deadline, 'waited %g s for %r in:\n%s' % (
            timeout, texts, content[-3000:])
        time.sleep(0.1)


def ros2_workspace(tmp_path_factory):
    """Install the ros2 tools into this venv and build the package; a :class:`Ros2`."""
    if not TOOLS.is_file():
        pytest.skip('%s is absent: the real ros2 tools are not available' % TOOLS)
    venv = Path(sys.prefix)
    done = subprocess.run(['bash', str(TOOLS), str(venv)], capture_output=True, text=True,
                          timeout=900)
    assert done.returncode == 0, done.stdout + done.stderr
    ws = tmp_path_factory.mktemp('ros2ws')
    colcon = venv / 'bin' / 'colcon'
    cmd = [str(colcon), '--log-base', str(ws / 'log'), 'build', '--base-paths', str(ROOT),
           '--build-base', str(ws / 'build'), '--install-base', str(ws / 'install')]
    done = subprocess.run(cmd, cwd=ws, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    return Ros2(venv, ws / 'install')
