"""The stall watchdog of the setpoint stream, with a stand-in node (no rclpy, no processes)."""

import threading

from ascurve_ros.nodes import watchdog as wd


class FakeNode:
    """What StreamWatchdog uses of a node: a logger and a guard condition."""

    def __init__(self):
        self.lines = []
        self.triggered = threading.Event()
        node = self

        class Logger:
            def error(self, text):
                node.lines.append(('ERROR', text))

            def warning(self, text):
                node.lines.append(('WARN', text))

        class Guard:
            def trigger(self):
                node.triggered.set()

        self.logger, self.guard = Logger(), Guard()

    def get_logger(self):
        return self.logger

    def create_guard_condition(self, callback):
        self.callback = callback
        return self.guard


def test_a_stall_is_logged_once_restarted_and_its_end_logged():
    node, restarts = FakeNode(), []
    dog = wd.StreamWatchdog(node, 0.05, lambda: 'move 3 runs', lambda: restarts.append(1))
    try:
        dog.sent()
        assert node.triggered.wait(5.0), 'no stall detected'
        assert dog.stalls == 1
        level, text = node.lines[0]
        assert level == 'ERROR' and 'limit 0.05 s) while move 3 runs' in text
        node.callback()  # what the executor runs for the guard condition
        assert restarts == [1] and dog.restarts == 1
        dog.sent()
        assert node.lines[-1][0] == 'WARN' and 'setpoint stream resumed' in node.lines[-1][1]
        assert dog.stalls == 1 and dog.max_gap_s > 0.05
    finally:
        dog.close()


def test_a_gap_the_thread_did_not_see_is_counted_when_the_stream_resumes(monkeypatch):
    node = FakeNode()
    dog = wd.StreamWatchdog(node, 0.2, lambda: 'idle', lambda: None)
    dog.close()  # the thread does not run (as in a stopped process)
    now = [10**12]
    monkeypatch.setattr(wd.time, 'monotonic_ns', lambda: now[0])
    dog.sent()
    now[0] += 10**8  # 0.1 s: no stall
    dog.sent()
    assert dog.stalls == 0 and node.lines == []
    now[0] += 1_300_000_000
    dog.sent()
    assert dog.stalls == 1 and abs(dog.max_gap_s - 1.3) < 1e-9
    assert [lv for lv, _ in node.lines] == ['ERROR', 'WARN']
    assert 'no message for 1.300 s (limit 0.2 s), seen only when it resumed' in node.lines[0][1]


def test_a_limit_lowered_at_run_time_is_watched_at_its_own_pace():
    # Started at 60 s, the thread's wait was 15 s: a limit lowered to 0.05 s was watched only
    # when that wait ended.  set_limit ends the wait under way.
    node = FakeNode()
    dog = wd.StreamWatchdog(node, 60.0, lambda: 'idle', lambda: None)
    try:
        dog.sent()
        dog.set_limit(0.05)
        assert node.triggered.wait(5.0), 'the stall against the new limit was not seen'
        assert dog.stalls == 1 and 'limit 0.05 s' in node.lines[0][1]
    finally:
        dog.close()
    dog._thread.join(5.0)
    assert not dog._thread.is_alive()
