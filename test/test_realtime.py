"""Real-time priority: SCHED_FIFO for every thread where permitted, a reason where not."""

import os
import subprocess
import sys

from ascurve_ros.nodes.realtime import current_policy, raise_priority

CHILD = """
import threading, time
from ascurve_ros.nodes.realtime import current_policy, raise_priority
ev = threading.Event()
t = threading.Thread(target=ev.wait)
t.start()
ok, message = raise_priority(%d)
print(ok, message)
print(current_policy(0), current_policy(t.native_id))
ev.set()
"""


def test_off_and_out_of_range_change_nothing():
    before = current_policy()
    assert raise_priority(0) == (False, 'real-time priority off (realtime_priority 0)')
    ok, message = raise_priority(100)
    assert not ok and 'priority 100 is outside SCHED_FIFO [1, 99]' in message
    assert current_policy() == before


def test_every_thread_of_the_process_goes_fifo_or_the_reason_is_given():
    out = subprocess.run([sys.executable, '-c', CHILD % 10], capture_output=True, text=True,
                         timeout=60)
    assert out.returncode == 0, out.stderr
    first, second = out.stdout.strip().splitlines()[-2:]
    if os.geteuid() == 0:
        assert first.startswith('True running under SCHED_FIFO priority 10 ('), first
        assert second == "('SCHED_FIFO', 10) ('SCHED_FIFO', 10)", second
    else:
        assert first.startswith('False') and 'CAP_SYS_NICE' in first, first
        assert second == "('SCHED_OTHER', 0) ('SCHED_OTHER', 0)", second
