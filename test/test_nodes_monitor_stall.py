"""
A monitor held up by its own work during a move still reports that move complete.

The monitor judges the tip stream stopped when no sample has come for ``stream_timeout_s``.
Its first report with a frequency fit imports scipy (0.6-0.9 s here, more beside a busy
loop), inside the tip callback of the next move's first samples. The samples sent meanwhile
wait in its queue, and rclpy runs the check's timer before them, so the running move was
reported incomplete: "no tip_accel_batch sample for 2.24 s (the servo or the server
stopped)", seen beside a busy loop with the default 2 s. Here the timeout is set below that
import's time, and a long move starts while a short one still rings (0.1-0.2 s after its
end), so the short move's report and its fit fall inside the long move's stream. Where that
fit takes less than the monitor's HELD_UP_S (a faster machine), nothing holds it up and the
test says so (skip).
"""

from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
import pytest
from reliability_util import by_id, monitor_values, start_stack, wait_monitor_hears_tips
from std_msgs.msg import Float64

#: Below the time of the monitor's first scipy import here (0.6-0.9 s, quiet).
STREAM_TIMEOUT_S = 0.5


@pytest.mark.ros
def test_the_monitor_s_own_first_fit_does_not_cut_the_running_move(launch, probe):
    nodes, recs, goal = start_stack(launch, probe,
                                    monitor_params={'stream_timeout_s': STREAM_TIMEOUT_S})
    wait_monitor_hears_tips(probe, recs)
    goal.publish(Float64(data=0.05))
    plan = values_of(recs['plan'].wait_for_count(1, 20)[0])
    # Enough samples after its end for a fit (16 at 3 ms), then the next goal.
    after = int(plan['last_sample_stamp_ns']) + 60_000_000
    probe.wait_until(lambda: any(to_ns(m.header.stamp) > after
                                 for m in recs['setpoint'].snapshot()[-3:]), 20,
                     'the first move to end')
    goal.publish(Float64(data=0.27))
    ids = [values_of(p)['move_id'] for p in recs['plan'].wait_for_count(2, 20)[:2]]
    first = by_id(recs['report'], ids[0], timeout=20)
    # Cut by the next move (before settle_hold_s, 1 s), its frequency fitted (the import).
    v = values_of(first)
    assert float(v['observed_after_end_s']) < 1.0 and float(v['fn_estimate_hz']) > 0.0, v
    second = by_id(recs['report'], ids[1], timeout=30)
    assert values_of(second)['complete'] == 'True', second.message
    # The monitor's own count says whether it was held up (its start-up is not counted: the
    # first check has none before it).
    n = len(recs['diag'].messages)
    probe.wait_until(lambda: monitor_values(recs['diag'].snapshot()[n:]), 20,
                     'the monitor diagnostics after the report')
    if not int(monitor_values(recs['diag'].snapshot())[-1]['hold_ups']):
        pytest.skip('the first fit did not hold the monitor up for more than HELD_UP_S here')
