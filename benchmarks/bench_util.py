"""
Helpers shared by the benchmark scripts: the paper's plant, Ruckig, machine facts, progress.

Ruckig is a benchmark-only dependency (``pip install ruckig``); it is imported lazily so the
rest of the benchmarks still explain what is missing.
"""

import argparse
from dataclasses import dataclass
import json
import os
from pathlib import Path
import platform
import sys
import time

from ascurve_ros.core.shapers import SegmentedMotion
import numpy as np

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class PaperSetup:
    """
    The paper's experiment (Table II, Section VI), the default benchmark case.

    Attributes
    ----------
    distance, vmax, amax, jmax : float
        Move length [m], limits [m/s, m/s^2] and the jerk limit used for Ruckig [m/s^3]
        (the S-curve's ``amax / (beta tau_m)`` with beta 0.5).
    fn_model, zeta : float
        Model natural frequency [Hz] and damping ratio.
    tolerance : float
        Settling band on the tip's relative acceleration [m/s^2].
    band : float
        Relative uncertainty of fn for the worst case (and the robust tuning), +-10 %.
    rate_hz : float
        Rate of the setpoint stream [Hz] (the server's 333 Hz, a 3 ms period).

    """

    distance: float = 0.27
    vmax: float = 0.14
    amax: float = 1.4
    jmax: float = 28.0
    fn_model: float = 15.87
    zeta: float = 0.015
    tolerance: float = 0.1
    band: float = 0.1
    rate_hz: float = 333.0

    @property
    def dt(self):
        """
        Return the sampling period of the setpoint stream, ``1 / rate_hz`` [s].

        Returns
        -------
        float
            The period.

        """
        return 1.0 / self.rate_hz

    @property
    def rigid_limit(self):
        """
        Rigid-body lower bound on the motion time, ``d/vmax + vmax/amax`` [s].

        Returns
        -------
        float
            The bound.

        """
        return self.distance / self.vmax + self.vmax / self.amax


PAPER = PaperSetup()


def robust_tuner():
    """
    Return the core's robust tuner, or None while it is not there.

    Returns
    -------
    callable or None
        ``core.robust.tune_robust``.

    """
    try:
        from ascurve_ros.core.robust import tune_robust
    except ImportError:
        return None
    return tune_robust


def tune_robust_for(setup):
    """
    Tune robustly for the setup's move, band, damping, jerk limit and tolerance.

    Parameters
    ----------
    setup : PaperSetup
        Plant and move.

    Returns
    -------
    Tuning
        The robust tuning (``beta``, ``gamma``).

    """
    return robust_tuner()(setup.fn_model, setup.vmax, setup.amax, setup.distance,
                          band=setup.band, damping_ratio=setup.zeta, jmax=setup.jmax,
                          tol=setup.tolerance)


def ruckig_module():
    """
    Import Ruckig or explain how to get it.

    Returns
    -------
    module
        The ``ruckig`` module.

    """
    try:
        import ruckig
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise SystemExit('the benchmarks need the ruckig package: pip install ruckig (%s)'
                         % exc) from None
    return ruckig


class RuckigMove:
    """
    One rest-to-rest 1-DOF Ruckig trajectory, ready to recompute and to sample.

    Parameters
    ----------
    start, target : float
        Start and end position [m].
    vmax, amax, jmax : float
        Kinematic limits.

    """

    def __init__(self, start, target, vmax, amax, jmax):
        rk = ruckig_module()
        self.otg = rk.Ruckig(1)
        self.inp = rk.InputParameter(1)
        self.inp.current_position = [float(start)]
        self.inp.target_position = [float(target)]
        self.inp.max_velocity = [float(vmax)]
        self.inp.max_acceleration = [float(amax)]
        self.inp.max_jerk = [float(jmax)]
        self.trajectory = rk.Trajectory(1)
        self._working = rk.Result.Working
        self.start, self.target = float(start), float(target)
        self.vmax, self.amax, self.jmax = float(vmax), float(amax), float(jmax)
        self.calculate()

    def calculate(self):
        """
        Recompute the trajectory offline (the call the planning benchmark times).

        Returns
        -------
        float
            Trajectory duration [s].

        """
        result = self.otg.calculate(self.inp, self.trajectory)
        if result != self._working:
            raise RuntimeError('ruckig calculate() failed: %s' % result)
        return self.trajectory.duration

    def motion(self):
        """
        Return the trajectory as exact piecewise-constant-jerk segments.

        Ruckig's ``Trajectory.profiles`` exposes the seven phase lengths ``t`` and the jerk,
        and the state at each phase start, so no sampling is needed.

        Returns
        -------
        SegmentedMotion
            The same motion (checked against ``at_time`` in the tests).

        """
        prof = self.trajectory.profiles[0][0]
        t = np.asarray(prof.t, dtype=float)
        n = t.size
        return SegmentedMotion.from_segments(
            self.start, t, np.asarray(prof.p[:n]), np.asarray(prof.v[:n]),
            np.asarray(prof.a[:n]), np.asarray(prof.j, dtype=float), self.vmax, self.amax,
            label='ruckig')


def ruckig_version():
    """
    Return the installed Ruckig version.

    Returns
    -------
    str
        Version string, or ``'missing'``.

    """
    try:
        from importlib.metadata import version
        return version('ruckig')
    except Exception:  # noqa: B902 - any failure means "not available"
        return 'missing'


def cpu_model():
    """
    Return the CPU model name from ``/proc/cpuinfo`` (else ``platform.processor()``).

    Returns
    -------
    str
        Model name.

    """
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown'


def machine():
    """
    Describe the machine and software the benchmarks ran on.

    Returns
    -------
    dict
        ``cpu, cores, os, python, numpy, scipy, ruckig`` and the load average (the machine
        may be shared, which shows in the timings).

    """
    import scipy
    return {
        'cpu': cpu_model(),
        'cores': os.cpu_count(),
        'os': '%s %s' % (platform.system(), platform.release()),
        'python': platform.python_version(),
        'numpy': np.__version__,
        'scipy': scipy.__version__,
        'ruckig': ruckig_version(),
        'load average (1/5/15 min) at the start': '%.2f / %.2f / %.2f' % os.getloadavg(),
    }


class Progress:
    """
    A plain progress line on stderr (one line per step when stderr is not a terminal).

    Parameters
    ----------
    total : int
        Number of steps.
    what : str
        Label.
    quiet : bool
        Print nothing.

    """

    def __init__(self, total, what, quiet=False):
        self.total = max(int(total), 1)
        self.what = what
        self.quiet = quiet
        self.done = 0
        self.t0 = time.monotonic()
        self._tty = sys.stderr.isatty()
        self._last = -1

    def step(self, note=''):
        """
        Advance by one step and report.

        Parameters
        ----------
        note : str
            Shown after the counter.

        """
        self.done += 1
        self.total = max(self.total, self.done)
        if self.quiet:
            return
        pct = int(100 * self.done / self.total)
        if not self._tty and pct // 10 == self._last // 10 and self.done != self.total:
            return
        self._last = pct
        elapsed = time.monotonic() - self.t0
        line = '[%s] %d/%d (%d%%) %.1fs %s' % (
            self.what, self.done, self.total, pct, elapsed, note)
        end = '\r' if self._tty and self.done != self.total else '\n'
        sys.stderr.write(line.ljust(79) + end)
        sys.stderr.flush()


def percentiles(values, qs=(50, 99)):
    """
    Return percentiles and the maximum of a sample.

    Parameters
    ----------
    values : array_like
        The sample.
    qs : sequence of float
        Percentiles wanted.

    Returns
    -------
    dict
        ``{'p50': ..., 'p99': ..., 'max': ...}`` (NaN for an empty sample).

    """
    v = np.asarray(values, dtype=float)
    out = {}
    for q in qs:
        out['p%g' % q] = float(np.percentile(v, q)) if v.size else float('nan')
    out['max'] = float(v.max()) if v.size else float('nan')
    return out


def bench_main(argv, description, add_arguments, run, texts, unavailable=(), what='benchmark'):
    """
    Run a benchmark from the command line: options, run, then JSON or its text blocks.

    Parameters
    ----------
    argv : list of str or None
        Arguments (default ``sys.argv[1:]``).
    description : str
        The command's description (its module docstring's summary).
    add_arguments : callable
        ``add_arguments(parser)`` declares the benchmark's own options (``--json`` and
        ``--quiet`` are added here).
    run : callable
        ``run(args) -> result`` (a JSON-able dict).
    texts : callable
        ``texts(result) -> list of str``, printed separated by blank lines without ``--json``.
    unavailable : type or tuple of type
        Exceptions meaning the benchmark cannot run here (reported in one line, exit code 2).
    what : str
        Name of the benchmark in that line.

    Returns
    -------
    int
        Exit status.

    """
    ap = argparse.ArgumentParser(description=description)
    add_arguments(ap)
    ap.add_argument('--json', action='store_true', help='print the result as JSON')
    ap.add_argument('--quiet', action='store_true', help='no progress lines')
    args = ap.parse_args(argv)
    try:
        result = run(args)
    except unavailable as exc:
        print('%s unavailable: %s' % (what, exc), file=sys.stderr)
        return 2
    if args.json:
        json.dump(result, sys.stdout, default=str)
        sys.stdout.write('\n')
    else:
        print('\n\n'.join(texts(result)))
    return 0


def require_nodes(nodes, error):
    """Raise ``error`` unless rclpy imports and every executable in ``nodes`` is installed."""
    try:
        from ascurve_ros.launching import processes
        import rclpy  # noqa: F401
    except ImportError as exc:
        raise error('rclpy is not importable (%s)' % exc) from None
    for exe in nodes:
        try:
            processes.executable(exe)
        except FileNotFoundError as exc:
            raise error(str(exc)) from None
