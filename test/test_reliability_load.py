"""
Promise: under load the stream delivers every sample once and in order, and the physics holds.

The three nodes run with the paper's setup; moves of 0.27 m go out and back, each waited for
(its report, then the beam at rest) before the next.  Three phases:

1. idle;
2. loaded: busy-loop processes of this test, one per core, saturate the machine for
   ``load_s`` seconds (4 s in CI, 30 s with ``-m slow``; at least one out-and-back pair runs
   under load);
3. loaded again with the three nodes and the probe under ``SCHED_FIFO`` priority 50
   (``chrt -a -f -p 50 <pid>``; the load stays ``SCHED_OTHER``).  Skipped when the scheduler
   refuses (no root / CAP_SYS_NICE).

Checked in every phase: every sample of every move arrives (in the stream's windows, every copy
with the same value), the servo answers each with its tip sample, the monitor reports each move
complete and settled, in agreement with the core's prediction; and over the whole run the tip
samples equal an exact replay of the recorded setpoints through ``core.plant.BeamPlant`` (the
physics depends on the samples only, not on when they arrived), so idle and loaded moves give
the same settling figures.  Measured: setpoint inter-arrival interval and arrival delay (arrival
minus the message's stamp, its first sample's time) at the probe, p50 / p99 / max per phase.

A separate test checks the documented way to start a node under SCHED_FIFO
(``chrt -f 50 profile_server --ros-args ...``): the process runs with policy FIFO and streams.
"""

import os
import shutil
import subprocess
import time

from ascurve_ros.core.beam import Beam, settling
from ascurve_ros.core.plant import BeamPlant
from ascurve_ros.core.profile import plan_move
from ascurve_ros.launching.processes import executable
from ascurve_ros.messages import to_ns
from ascurve_ros.nodes.runtime import values_of
from diagnostic_msgs.msg import DiagnosticStatus
import numpy as np
import pytest
from reliability_util import (by_id, figures, Load, move_samples, percentiles_ms, RATE_HZ,
                              samples_of, sched_policy, size, start_stack,
                              wait_monitor_hears_tips)
from std_msgs.msg import Float64
from trajectory_msgs.msg import JointTrajectory

BEAM = Beam(15.87, 0.015)
#: Monitor against the exact core prediction from rest [s]: one ring period plus a sample.
#: The move starts with up to QUIET m/s^2 of ringing left from the one before, which can move
#: the last exit from the +-0.1 band by a half period (seen: 30 ms).
SETTLING_TOL_S = 1.0 / 15.87 + 1.0 / 333.0
QUIET = 0.02
#: Wall time one out-and-back pair takes here (for planning the loaded phase) [s].
PAIR_S = 8.0


def chrt(pid, fifo):
    """Put every thread of ``pid`` under SCHED_FIFO 50, or back to SCHED_OTHER."""
    args = ['-f', '-p', '50'] if fifo else ['-o', '-p', '0']
    return subprocess.run(['chrt', '-a'] + args + [str(pid)], capture_output=True,
                          text=True, timeout=10)


class Run:
    """The stack, its recorders and the per-phase bookkeeping."""

    def __init__(self, launch, probe):
        self.probe = probe
        self.nodes, self.recs, self.goal = start_stack(launch, probe)
        self.recs['tip'].wait_for_count(10, timeout=10)
        # The probe hearing tips does not mean the monitor does: a goal sent before its
        # reader matched would be reported incomplete (tip samples starting after the move).
        wait_monitor_hears_tips(probe, self.recs)
        self.moves = []      # (phase, plan dict, report)
        self.position = 0.0

    def quiet(self):
        tips = self.recs['tip']
        after = to_ns(self.recs['setpoint'].messages[-1].header.stamp)
        n = int(0.5 * RATE_HZ)

        def still():
            msgs = tips.messages[-n:]
            return (len(msgs) == n and to_ns(msgs[0].header.stamp) > after
                    and max(abs(m.linear_acceleration.x) for m in msgs) < QUIET)
        self.probe.wait_until(still, 30, 'the beam at rest')

    def move(self, phase, target):
        n = len(self.recs['plan'].messages)
        self.goal.publish(Float64(data=target))
        plan = self.recs['plan'].wait_for_count(n + 1, 20)[n]
        assert plan.level == DiagnosticStatus.OK, plan.message
        v = values_of(plan)
        report = by_id(self.recs['report'], v['move_id'], timeout=30)
        self.moves.append((phase, v, report))
        self.position = target
        self.quiet()

    def pair(self, phase):
        self.move(phase, 0.27)
        self.move(phase, 0.0)


def jitter(recs, t_from, t_to, offset):
    """Inter-arrival interval and arrival delay of setpoints received in [t_from, t_to]."""
    rec = recs['setpoint']
    with rec._probe.cond:
        arr = np.array(rec.arrivals)
        stamps = np.array([to_ns(m.header.stamp) for m in rec.messages], dtype=np.int64)
    keep = (arr >= t_from) & (arr <= t_to)
    arr, stamps = arr[keep], stamps[keep]
    delay = arr + offset - stamps * 1e-9
    return {'samples': int(arr.size), 'interval': percentiles_ms(np.diff(arr)),
            'delay': percentiles_ms(delay)}


def replay(stamps, accelerations):
    """Tip acceleration of the exact plant driven by the recorded samples (from rest)."""
    beam = BeamPlant(15.87, 0.015, 3.003003e-3)
    beam.reset(0.0, 0.0, accelerations[0])
    out = [beam.tip_acc]
    for k in range(1, len(stamps)):
        out.append(beam.step(accelerations[k], dt=(stamps[k] - stamps[k - 1]) * 1e-9))
    return np.array(out)


def check_moves(run):
    setpoints = run.recs['setpoint'].snapshot()
    tips = run.recs['tip'].snapshot()
    samples = samples_of(setpoints)
    sp_stamps = samples['stamp_ns']
    steps = np.rint(np.diff(sp_stamps) * RATE_HZ / 1e9).astype(int)
    assert np.all(steps == 1), 'setpoints missing/repeated/out of order at %s' % (
        np.flatnonzero(steps != 1)[:10])
    tip_stamps = np.array([to_ns(m.header.stamp) for m in tips], dtype=np.int64)
    assert np.all(np.diff(tip_stamps) > 0), 'tip samples out of order'
    # The physics ran on sample time: the tips are an exact function of the setpoints.
    first = int(np.searchsorted(sp_stamps, tip_stamps[0]))
    common = sp_stamps[first:]
    common = common[np.isin(common, tip_stamps)]
    i0 = int(np.searchsorted(sp_stamps, common[0]))
    i1 = int(np.searchsorted(sp_stamps, common[-1]))
    sim = replay(sp_stamps[i0:i1 + 1], samples['a'][i0:i1 + 1])
    got = np.array([m.linear_acceleration.x for m in tips])[np.isin(tip_stamps, common)]
    assert got.size == sim.size, (got.size, sim.size)
    err = float(np.max(np.abs(got - sim)))
    assert err <= 1e-12, 'tip samples differ from the exact replay by %g m/s^2' % err
    for phase, plan, report in run.moves:
        k = move_samples(plan, setpoints)
        np.testing.assert_array_equal(k, np.arange(int(plan['samples'])),
                                      err_msg='%s move %s: samples missing, repeated or out '
                                      'of order' % (phase, plan['move_id']))
        lo, hi = int(plan['start_stamp_ns']), int(plan['last_sample_stamp_ns'])
        answered = tip_stamps[(tip_stamps >= lo) & (tip_stamps <= hi)]
        np.testing.assert_array_equal(answered, sp_stamps[(sp_stamps >= lo) & (sp_stamps <= hi)])
        r = values_of(report)
        assert report.level == DiagnosticStatus.OK and r['complete'] == 'True', report.message
        profile = plan_move(float(plan['start_position']), float(plan['target_position']),
                            vmax=float(plan['vmax']), amax=float(plan['amax']),
                            beta=float(plan['beta']), gamma=float(plan['gamma']))
        want = settling(profile, BEAM, 0.1)
        assert abs(float(r['settled_at_s']) - want.settled_at_s) <= SETTLING_TOL_S, (phase, r)
    return err


def settling_figures(run):
    """Settling figures of each move by phase and direction."""
    out = {}
    for phase, plan, report in run.moves:
        r = values_of(report)
        key = '%s %s' % (phase, 'out' if float(plan['target_position']) > 0.1 else 'back')
        out.setdefault(key, []).append([round(float(r['settling_time_s']), 6),
                                        round(float(r['settled_at_s']), 6),
                                        round(float(r['residual_peak']), 6)])
    return out


@pytest.mark.ros
@pytest.mark.parametrize('full', [False, pytest.param(True, marks=pytest.mark.slow)])
def test_every_sample_once_and_same_physics_under_load(launch, probe, full):
    load_s = size('load_s', full)
    offset = time.time() - time.monotonic()
    run = Run(launch, probe)
    results = {}

    t0 = time.monotonic()
    run.pair('idle')
    results['idle'] = jitter(run.recs, t0, time.monotonic(), offset)

    def loaded(phase):
        # The load ends with the phase (or by itself, a minute later at most).
        with Load(load_s + 60.0) as load:
            start = time.monotonic()
            run.pair(phase)
            while time.monotonic() - start + PAIR_S <= load_s:
                run.pair(phase)
            busy = load.cpu_seconds() / (time.monotonic() - start) / load.n
            was_running = load.running()
            end = time.monotonic()
        assert was_running, 'the load ended before the moves did'
        results[phase] = dict(jitter(run.recs, start, end, offset),
                              load_s=round(end - start, 1), load_cpu_share=round(busy, 2))

    loaded('loaded')
    fifo = None
    if shutil.which('chrt'):
        pids = [n.pid for n in run.nodes.values()] + [os.getpid()]
        done = [chrt(pid, True) for pid in pids]
        try:
            if all(r.returncode == 0 for r in done):
                assert all(sched_policy(pid) == 1 for pid in pids)
                loaded('loaded_fifo')
                fifo = True
            else:
                fifo = [r.stderr.strip() for r in done if r.returncode][0]
        finally:
            chrt(os.getpid(), False)
    err = check_moves(run)
    figures('load', load_s=load_s, replay_max_err=err, settling=settling_figures(run),
            **results)
    for node in run.nodes.values():
        assert node.running(), node.describe()
    if fifo is not True:
        pytest.skip('SCHED_FIFO not permitted here: %s' % fifo)


@pytest.mark.ros
def test_node_starts_under_sched_fifo(ros_domain, probe, tmp_path):
    if not shutil.which('chrt'):
        pytest.skip('chrt not installed')
    log = open(tmp_path / 'server.log', 'wb')
    proc = subprocess.Popen(['chrt', '-f', '50', executable('profile_server'), '--ros-args',
                             '-p', 'diagnostics_period_s:=0.2'], env=ros_domain.env,
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        rec = probe.subscribe(JointTrajectory, 'setpoint')
        try:
            rec.wait_for_count(50, timeout=20)
        except AssertionError:
            if proc.poll() is not None and 'Operation not permitted' in (
                    tmp_path / 'server.log').read_text():
                pytest.skip('SCHED_FIFO not permitted here')
            raise
        assert sched_policy(proc.pid) == 1
        with open('/proc/%d/stat' % proc.pid) as f:
            assert int(f.read().rsplit(')', 1)[1].split()[37]) == 50  # rt_priority
    finally:
        proc.send_signal(2)
        assert proc.wait(timeout=10) == 0
        log.close()
    assert 'Traceback' not in (tmp_path / 'server.log').read_text()
