"""
A watchdog of a node's periodic stream, on a thread of its own and the steady clock.

The stream's callback calls :meth:`StreamWatchdog.sent` after each message.  The watchdog's
thread looks every quarter of the limit; when no message went out for longer than the limit it
counts a stall, logs it at ERROR with the numbers, and triggers a guard condition whose callback
(on the executor, where the stream's state lives) restarts the stream, e.g. recreates its timer.
A thread still runs when the stream's timer has stopped firing or the executor is stuck in a
callback; it cannot make a stuck executor run, but it says so once the limit is passed, and the
restart runs as soon as the executor is free.  The next message after a stall is logged with
the stall's length; a gap the thread did not see (the whole process was stopped or starved) is
counted and logged then.
"""

import threading
import time


class StreamWatchdog:
    """
    Detect a stream that stopped sending, log it and ask the executor to restart it.

    Parameters
    ----------
    node : rclpy.node.Node
        The node (its logger; the guard condition is created on it).
    limit_s : float
        A gap between messages longer than this is a stall [s].
    describe : callable
        ``describe() -> str``: what the stream was doing (for the log line).
    restart : callable
        Called on the executor thread after a stall is detected.

    Attributes
    ----------
    stalls, restarts : int
        Stalls detected; restarts run.
    max_gap_s : float
        Longest gap between two messages seen [s].

    """

    def __init__(self, node, limit_s, describe, restart):
        self.node = node
        self.limit_ns = int(limit_s * 1e9)
        self.describe = describe
        self.restart_stream = restart
        self.stalls = 0
        self.restarts = 0
        self.max_gap_s = 0.0
        self._last_ns = None
        self._stalled_since = None
        self._lock = threading.Lock()
        # Set to wake the thread early: on close, and when the limit changes.
        self._wake = threading.Event()
        self._closed = False
        self._gc = node.create_guard_condition(self._restart)
        self._thread = threading.Thread(target=self._watch, name='stream-watchdog', daemon=True)
        self._thread.start()

    def sent(self):
        """Note that the stream sent a message now (call it after each one)."""
        now = time.monotonic_ns()
        with self._lock:
            last, stalled, self._last_ns = self._last_ns, self._stalled_since, now
            self._stalled_since = None
            unseen = stalled is None and last is not None and now - last > self.limit_ns
            if unseen:
                self.stalls += 1
        if last is None:
            return
        gap_s = (now - last) * 1e-9
        self.max_gap_s = max(self.max_gap_s, gap_s)
        if unseen:
            # The watchdog's thread did not run either (the whole process was held up, e.g.
            # stopped or starved): the stall is seen only now.
            self.node.get_logger().error(
                'setpoint stream stalled: no message for %.3f s (limit %g s), seen only when it '
                'resumed: the whole process was held up' % (gap_s, self.limit_ns * 1e-9))
        if stalled is not None or unseen:
            self.node.get_logger().warning('setpoint stream resumed: %.3f s without a message '
                                           '(stall limit %g s)' % (gap_s, self.limit_ns * 1e-9))

    def _period_s(self):
        # A quarter of the limit, read on every wait: a limit lowered at run time is watched
        # at its own pace from then on (set_limit also ends the wait under way).
        return max(self.limit_ns * 0.25e-9, 0.005)

    def _watch(self):
        while True:
            self._wake.wait(self._period_s())
            self._wake.clear()
            if self._closed:
                return
            now = time.monotonic_ns()
            with self._lock:
                last = self._last_ns
                if last is None or self._stalled_since is not None:
                    continue
                if now - last <= self.limit_ns:
                    continue
                self._stalled_since = last
                self.stalls += 1
            self.node.get_logger().error(
                'setpoint stream stalled: no message for %.3f s (limit %g s) while %s; '
                'restarting its timer' % ((now - last) * 1e-9, self.limit_ns * 1e-9,
                                          self.describe()))
            self._gc.trigger()

    def _restart(self):
        self.restarts += 1
        self.restart_stream()

    def set_limit(self, limit_s):
        """Change the stall limit [s]; the thread watches at the new limit's pace at once."""
        self.limit_ns = int(limit_s * 1e9)
        self._wake.set()

    def close(self):
        """Stop the thread (before the node is destroyed)."""
        self._closed = True
        self._wake.set()
        self._thread.join(timeout=1.0)
