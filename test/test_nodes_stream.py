"""
Three node processes: a goal's setpoint stream is complete, the monitor agrees with the core.

One run of the paper's setup (``config/paper_setup.yaml``): a crater move 0 -> 0.27 m, then the
server is switched to the S-curve (0.5, 1) by a parameter and moves back.  Checked:

- the recorded setpoint stream, in either mode (windows of upcoming samples, the default, or
  one sample per message), has no gap anywhere (idle or moving): the samples it carries are
  one grid period apart, every copy of a sample in overlapping windows has the same value, and
  it keeps up with its clock (median delay of a message's arrival after its stamp, its first
  sample's time, below ``MAX_MEDIAN_LAG_S``, so a late tick is caught up, not stretched);
- each move's samples are indices 0..K of its plan, each exactly once, equal to the core's
  profile sampled at ``k / rate_hz``, the last one the target at rest;
- the monitor's settling figures equal ``core.beam.settling`` of the same move within
  ``SETTLING_TOL_S`` (the servo samples at 3 ms and holds the base acceleration linear between
  samples, the core is exact; a crossing of the band edge moves by a fraction of a sample).
"""

from pathlib import Path

from ascurve_ros.cli.demo import monitor_hears_tips
from ascurve_ros.core.beam import Beam, settling
from ascurve_ros.core.profile import plan_move
from ascurve_ros.core.stream import flatten_windows
from ascurve_ros.messages import to_ns, window_of
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import numpy as np
import pytest
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory


CONFIG = Path(__file__).resolve().parents[1] / 'config' / 'paper_setup.yaml'
NODES = ('profile_server', 'servo_sim', 'vibration_monitor')
RATE_HZ = 333.0
#: Agreement of the monitor (sampled, 3 ms) with the exact core prediction [s].
SETTLING_TOL_S = 0.006
BEAM = Beam(15.87, 0.015)
#: Median delay of a sample's arrival after its stamp during the moves [s] (idle: about 1 ms;
#: a sender of one sample per tick falls behind by tenths of a second within a move).
MAX_MEDIAN_LAG_S = 0.02


def start_stack(launch, probe, params=None):
    params = params or {}
    nodes = [launch(n, params_file=CONFIG, params=params.get(n)) for n in NODES]
    recs = {
        'plan': probe.subscribe(DiagnosticStatus, 'move_plan', history=True),
        # A fresh monitor: history brings a report sent before its writer matched this reader.
        'report': probe.subscribe(DiagnosticStatus, 'vibration_report', history=True),
        'diag': probe.subscribe(DiagnosticArray, '/diagnostics'),
        'setpoint': probe.subscribe(JointTrajectory, 'setpoint'),
        # The batches, not tip_accel: an Imu per sample would cost servo_sim a message and this
        # probe a wake-up per sample, a load the stack does not carry for its users (a point-mode
        # stream fell seconds behind in CI with it).
        'tip': probe.subscribe(JointTrajectory, 'tip_accel_batch'),
    }
    goal = probe.publisher(Float64, 'move_goal')
    probe.wait_for_subscribers(goal, timeout=20)
    # The monitor must hear move_plan and tip_accel_batch before the first move (probe +
    # monitor).
    g = probe.node
    probe.wait_until(lambda: g.count_subscribers('tip_accel_batch') >= 2
                     and g.count_subscribers('move_plan') >= 2
                     and g.count_publishers('vibration_report') >= 1, 20,
                     'the monitor to match its topics')
    recs['tip'].wait_for_count(10, timeout=10)
    # The graph shows the monitor's tip subscription before the servo's writer has matched
    # it: wait until the monitor says it receives tip samples, or move 1 can start unheard.
    probe.wait_until(lambda: monitor_hears_tips(recs['diag'].messages), 20,
                     'the monitor to receive tip samples')
    return nodes, recs, goal


def move(probe, recs, goal, target, move_id):
    goal.publish(Float64(data=target))
    plan = recs['plan'].wait_for(lambda m: values_of(m).get('move_id') == str(move_id), 10)
    assert plan.level == DiagnosticStatus.OK, plan.message
    report = recs['report'].wait_for(lambda m: values_of(m).get('move_id') == str(move_id), 15)
    return values_of(plan), report


def _end_ns(msg):
    """Return the stamp of the last sample of a setpoint message [ns]."""
    offset = msg.points[-1].time_from_start
    return to_ns(msg.header.stamp) + offset.sec * 1_000_000_000 + offset.nanosec


def samples_of(setpoints):
    """Return the stream's samples: each once, copies checked equal (flatten_windows)."""
    return flatten_windows([window_of(m, 'stage')[0] for m in setpoints])


def check_samples(plan, samples):
    start = int(plan['start_stamp_ns'])
    last = int(plan['last_sample_stamp_ns'])
    stamps = samples['stamp_ns']
    inside = (stamps >= start) & (stamps <= last)
    k = np.rint((stamps[inside] - start) * RATE_HZ / 1e9).astype(int)
    n = int(plan['samples'])
    np.testing.assert_array_equal(k, np.arange(n), err_msg='move samples missing or repeated')
    profile = plan_move(float(plan['start_position']), float(plan['target_position']),
                        vmax=float(plan['vmax']), amax=float(plan['amax']),
                        beta=float(plan['beta']), gamma=float(plan['gamma']))
    got = np.column_stack([samples['p'][inside], samples['v'][inside], samples['a'][inside]])
    p, v, a, _ = profile.sample(np.minimum(k / RATE_HZ, profile.duration))
    np.testing.assert_allclose(got[:-1], np.column_stack([p, v, a])[:-1], rtol=0, atol=1e-12)
    assert tuple(got[-1]) == (profile.target, 0.0, 0.0)
    return profile


@pytest.mark.ros
@pytest.mark.parametrize('mode', ['window', 'point'])
def test_stream_complete_and_monitor_matches_core(launch, probe, mode):
    nodes, recs, goal = start_stack(launch, probe, {'profile_server': {'setpoint_mode': mode}})
    plan1, rep1 = move(probe, recs, goal, 0.27, 1)
    res = probe.set_parameters('profile_server', {'profile': 'scurve', 'beta': 0.5})
    assert all(r.successful for r in res), [r.reason for r in res]
    plan2, rep2 = move(probe, recs, goal, 0.0, 2)
    assert (plan1['tuning'], float(plan1['beta']), round(float(plan1['gamma']), 2)) == (
        'crater', 0.5, 1.26)
    assert (plan2['profile'], float(plan2['beta']), float(plan2['gamma'])) == (
        'scurve', 0.5, 1.0)

    # The report of move 2 can be taken before this probe has taken the last setpoints of the
    # move (its executor lags on a busy machine: in two runs of the suite the recording ended
    # 8 and 504 samples short): wait until it holds the move's last sample.
    last = int(plan2['last_sample_stamp_ns'])
    rec = recs['setpoint']
    probe.wait_until(lambda: rec.messages and _end_ns(rec.messages[-1]) >= last, 30,
                     'the last setpoint of move 2 at this probe')
    setpoints = recs['setpoint'].snapshot()
    # Reception by the middleware, not this probe's callback (its executor lags on a busy
    # machine, which says nothing of the stream).
    arrived = np.array(recs['setpoint'].received_ns[:len(setpoints)], dtype=np.int64)
    assert arrived.min() > 0, 'the middleware gave no reception timestamps'
    stamps = np.array([to_ns(m.header.stamp) for m in setpoints])
    # The stream keeps up with its clock: during the moves, samples arrive soon after their own
    # time (the start-up, when three processes load at once, may lag and is caught up).
    lag = (arrived - stamps)[stamps >= int(plan1['start_stamp_ns'])] * 1e-9
    assert np.median(lag) < MAX_MEDIAN_LAG_S, (np.median(lag), lag.max())
    samples = samples_of(setpoints)
    steps = np.rint(np.diff(samples['stamp_ns']) * RATE_HZ / 1e9).astype(int)
    # Both moves and the idle stream around them, gap-free (how much idle stream the
    # recording holds depends on how fast the machine runs the stack).
    n_moves = int(plan1['samples']) + int(plan2['samples'])
    assert steps.size >= n_moves and np.all(steps == 1), 'stream gaps/repeats at %s' % (
        np.flatnonzero(steps != 1)[:10])
    if mode == 'point':
        assert all(len(m.points) == 1 for m in setpoints)
        assert np.all(samples['copies'] == 1)
    else:
        # Windows reach about 0.1 s ahead and come every 30 ms: each sample about 3 times.
        assert min(len(m.points) for m in setpoints[5:]) >= 30
        assert 2.5 <= np.median(samples['copies']) <= 4.0
        assert len(setpoints) < steps.size / 5

    for plan, rep in ((plan1, rep1), (plan2, rep2)):
        profile = check_samples(plan, samples)
        assert rep.level == DiagnosticStatus.OK, rep.message
        r = values_of(rep)
        want = settling(profile, BEAM, 0.1)
        assert abs(float(r['settled_at_s']) - want.settled_at_s) <= SETTLING_TOL_S, (r, want)
        assert abs(float(r['settling_time_s']) - want.settling_time_s) <= SETTLING_TOL_S, (
            r, want)
        assert abs(float(r['fn_estimate_hz']) - 15.87) < 0.05
        assert float(r['tolerance']) == 0.1
    # The S-curve rings longer than the crater after the same distance (paper Table III).
    assert float(values_of(rep2)['settling_time_s']) > float(values_of(rep1)['settling_time_s'])
    for n in nodes:
        assert n.running(), n.describe()
