"""
Discrete-time models of the stage and the beam for the simulated servo (exact discretisation).

:class:`BeamPlant` advances the beam ``x2'' + 2 zeta wn x2' + wn^2 x2 = -x1''`` from one sample
of the base acceleration to the next with ``x1''`` linear in between (first-order hold). That is
exact for a piecewise-linear acceleration whose kinks fall on samples; a kink inside a sample
interval is replaced by the chord. The transition matrices come from one augmented matrix
exponential per distinct step length, cached, so a gap of several samples costs one ``expm``
the first time and nothing after.

:class:`StageModel` turns the setpoint stream into the base motion: ``'ideal'`` follows it
exactly; ``'servo'`` is a second-order tracking loop with acceleration and velocity
feed-forward, ``x'' = a_r + 2 zeta_c wc (v_r - x') + wc^2 (p_r - x)``, whose reference between
two setpoints is the constant-jerk cubic through the earlier setpoint's position, velocity and
acceleration and the later one's acceleration (exactly discretised the same way).
"""

from collections import OrderedDict
import math

import numpy as np

from .validation import AscurveValueError, check_damping, check_positive

#: Step lengths are cached by their value rounded to this many seconds (1 ns).
_DT_QUANTUM = 1e-9
_CACHE_SIZE = 64


class _ExpmCache:
    """Least-recently-used cache of discretisations keyed by the step length."""

    def __init__(self, build, size=_CACHE_SIZE):
        self._build = build
        self._size = size
        self._items = OrderedDict()
        self.misses = 0

    def get(self, dt):
        """
        Return the matrices for a step of ``dt`` seconds (building them on a miss).

        Parameters
        ----------
        dt : float
            Step length [s], > 0.

        Returns
        -------
        object
            Whatever ``build(dt)`` returned.

        """
        key = int(round(dt / _DT_QUANTUM))
        item = self._items.get(key)
        if item is None:
            self.misses += 1
            item = self._build(dt)
            self._items[key] = item
            if len(self._items) > self._size:
                self._items.popitem(last=False)
        else:
            self._items.move_to_end(key)
        return item


def _check_dt(name, dt):
    """Validate a step length."""
    return check_positive(name, dt)


class BeamPlant:
    """
    Exact sampled-data model of the beam with the base acceleration linear between samples.

    Parameters
    ----------
    fn : float
        Natural frequency [Hz], > 0.
    zeta : float
        Damping ratio in [0, 0.99].
    dt : float
        Default sample time [s], > 0 (the setpoint period).

    Examples
    --------
    >>> plant = BeamPlant(15.87, 0.015, 0.003)
    >>> round(plant.step(1.4), 4)
    -1.373

    """

    def __init__(self, fn, zeta, dt):
        self.fn = check_positive('fn', fn)
        self.zeta = check_damping('zeta', zeta)
        self.dt = _check_dt('dt', dt)
        wn = 2.0 * math.pi * self.fn
        self._a = np.array([[0.0, 1.0], [-wn * wn, -2.0 * self.zeta * wn]])
        self._out = self._a[1].copy()
        self._cache = _ExpmCache(self._discretise)
        self._cache.get(self.dt)
        self.reset()

    def _discretise(self, dt):
        """Return ``(Phi, G0, G1)`` of the first-order-hold step of length ``dt``."""
        # ``z+ = Phi z + G0 u0 + G1 (u1 - u0) / dt`` from the augmented exponential of
        # ``[[A, B, 0], [0, 0, 1], [0, 0, 0]] dt``.
        m = np.zeros((4, 4))
        m[:2, :2] = self._a
        m[:2, 2] = [0.0, -1.0]
        m[2, 3] = 1.0
        from scipy.linalg import expm  # on first use (see ascurve_ros.core)
        e = expm(m * dt)
        return e[:2, :2], e[:2, 2], e[:2, 3]

    @property
    def expm_evaluations(self):
        """Return how many matrix exponentials were computed (one per new step length)."""
        return self._cache.misses

    @property
    def state(self):
        """Relative position and velocity of the tip ``(x2, x2')`` [m, m/s]."""
        return float(self._z[0]), float(self._z[1])

    @property
    def base_acc(self):
        """Return the base acceleration of the last sample [m/s^2]."""
        return self._u

    @property
    def tip_acc(self):
        """Tip acceleration relative to the base at the last sample [m/s^2]."""
        return float(self._out @ self._z - self._u)

    def reset(self, x2=0.0, x2_dot=0.0, base_acc=0.0):
        """
        Set the state (default: the beam at rest on a base at rest).

        Parameters
        ----------
        x2, x2_dot : float
            Relative position and velocity of the tip [m, m/s].
        base_acc : float
            Base acceleration at this sample [m/s^2].

        """
        self._z = np.array([float(x2), float(x2_dot)])
        self._u = float(base_acc)
        if not (np.all(np.isfinite(self._z)) and math.isfinite(self._u)):
            raise AscurveValueError('beam state must be finite, got x2=%r, x2_dot=%r, '
                                    'base_acc=%r' % (x2, x2_dot, base_acc))

    def step(self, base_acc_next, dt=None):
        """
        Advance one sample interval and return the new tip acceleration.

        Parameters
        ----------
        base_acc_next : float
            Base acceleration at the end of the interval [m/s^2].
        dt : float or None
            Length of the interval [s]; default the plant's ``dt`` (a gap of several samples
            passes its length; each distinct length costs one ``expm``, then it is cached).

        Returns
        -------
        float
            Tip acceleration relative to the base at the end of the interval [m/s^2].

        """
        h = self.dt if dt is None else _check_dt('dt', dt)
        u1 = float(base_acc_next)
        if not math.isfinite(u1):
            raise AscurveValueError('base_acc_next must be finite, got %r' % (base_acc_next,))
        phi, g0, g1 = self._cache.get(h)
        self._z = phi @ self._z + g0 * self._u + g1 * ((u1 - self._u) / h)
        self._u = u1
        return self.tip_acc

    def simulate(self, base_acc):
        """
        Run the plant over a sequence of base accelerations at the default sample time.

        Parameters
        ----------
        base_acc : array_like
            Base acceleration at samples ``1, 2, ...`` after the current one [m/s^2].

        Returns
        -------
        numpy.ndarray
            Tip acceleration at the same samples.

        """
        return np.array([self.step(u) for u in np.asarray(base_acc, dtype=float).ravel()])


STAGE_MODES = ('ideal', 'servo')


class StageModel:
    """
    The stage (the beam's base) tracking the streamed setpoints.

    Parameters
    ----------
    mode : str
        ``'ideal'`` (the base is exactly at the setpoint) or ``'servo'`` (second-order loop
        with feed-forward, see the module docstring).
    dt : float
        Default sample time [s], > 0.
    bandwidth_hz : float
        Natural frequency of the loop's error dynamics [Hz], > 0 (servo only).
    damping : float
        Damping ratio of the loop's error dynamics, > 0 (servo only).

    Examples
    --------
    >>> StageModel('ideal', 0.003).step(0.1, 0.0, 0.0)
    (0.1, 0.0, 0.0)

    """

    def __init__(self, mode='ideal', dt=0.003, bandwidth_hz=20.0, damping=0.7):
        if mode not in STAGE_MODES:
            raise AscurveValueError('mode must be one of %s, got %r'
                                    % (', '.join(STAGE_MODES), mode))
        self.mode = mode
        self.dt = _check_dt('dt', dt)
        self.bandwidth_hz = check_positive('bandwidth_hz', bandwidth_hz)
        self.damping = check_positive('damping', damping)
        wc = 2.0 * math.pi * self.bandwidth_hz
        self._kp = wc * wc
        self._kd = 2.0 * self.damping * wc
        self._cache = _ExpmCache(self._discretise)
        if mode == 'servo':
            self._cache.get(self.dt)
        self.reset()

    def _discretise(self, dt):
        """Return the transition matrix of the loop and its cubic reference over ``dt``."""
        # The augmented state is ``[x, x', p_r, v_r, a_r, j_r]`` with the reference a chain of
        # integrators driven by the constant jerk ``j_r``.
        kp, kd = self._kp, self._kd
        m = np.zeros((6, 6))
        m[0, 1] = 1.0
        m[1, :5] = [-kp, -kd, kp, kd, 1.0]
        m[2, 3] = m[3, 4] = m[4, 5] = 1.0
        from scipy.linalg import expm  # on first use (see ascurve_ros.core)
        return expm(m * dt)[:2, :]

    @property
    def expm_evaluations(self):
        """Return how many matrix exponentials were computed (one per new step length)."""
        return self._cache.misses

    @property
    def state(self):
        """Stage position, velocity and acceleration at the last sample [m, m/s, m/s^2]."""
        return self._pos, self._vel, self._acc

    def reset(self, position=0.0, velocity=0.0, acceleration=0.0):
        """
        Put the stage at the given state, with the reference equal to it.

        Parameters
        ----------
        position, velocity, acceleration : float
            Stage state [m, m/s, m/s^2].

        """
        vals = [float(position), float(velocity), float(acceleration)]
        if not all(math.isfinite(v) for v in vals):
            raise AscurveValueError('stage state must be finite, got %r' % (vals,))
        self._pos, self._vel, self._acc = vals
        self._ref = list(vals)

    def step(self, p, v, a, dt=None):
        """
        Advance to the next setpoint and return the stage state there.

        Parameters
        ----------
        p, v, a : float
            Setpoint position, velocity and acceleration at the end of the interval.
        dt : float or None
            Length of the interval [s]; default the model's ``dt``.

        Returns
        -------
        tuple of float
            Stage ``(position, velocity, acceleration)`` at the end of the interval.

        """
        h = self.dt if dt is None else _check_dt('dt', dt)
        ref = [float(p), float(v), float(a)]
        if not all(math.isfinite(x) for x in ref):
            raise AscurveValueError('setpoint must be finite, got p=%r, v=%r, a=%r' % (p, v, a))
        if self.mode == 'ideal':
            self._pos, self._vel, self._acc = ref
        else:
            rows = self._cache.get(h)
            pr, vr, ar = self._ref
            jr = (ref[2] - ar) / h
            z = np.array([self._pos, self._vel, pr, vr, ar, jr])
            x, xd = rows @ z
            # The loop sees the new setpoint from this instant on (a step if it is not the
            # continuation of the cubic), so the acceleration is the right-hand value.
            acc = ref[2] + self._kd * (ref[1] - xd) + self._kp * (ref[0] - x)
            self._pos, self._vel, self._acc = float(x), float(xd), float(acc)
        self._ref = ref
        return self._pos, self._vel, self._acc


class ModalBeamPlant:
    """
    A beam with several bending modes: the tip acceleration is the sum of the modal responses.

    Each mode ``i`` obeys ``x_i'' + 2 zeta_i wn_i x_i' + wn_i^2 x_i = -w_i x1''`` (participation
    ``w_i``, default 1) and is discretised exactly as :class:`BeamPlant`; the tip acceleration
    relative to the base is ``sum_i x_i''``. With one mode of weight 1 it is :class:`BeamPlant`.

    Parameters
    ----------
    modes : sequence of (fn, zeta) or (fn, zeta, weight)
        Natural frequency [Hz], damping ratio and participation of each mode (at least one).
    dt : float
        Default sample time [s], > 0.

    Examples
    --------
    >>> plant = ModalBeamPlant([(15.87, 0.015), (12.5, 0.01)], 0.003)
    >>> round(plant.step(1.0), 6) == round(BeamPlant(15.87, 0.015, 0.003).step(1.0)
    ...                                    + BeamPlant(12.5, 0.01, 0.003).step(1.0), 6)
    True

    """

    def __init__(self, modes, dt):
        items = list(modes)
        if not items:
            raise AscurveValueError('modes must name at least one mode, got an empty list')
        self.modes = []
        self.weights = []
        for i, m in enumerate(items):
            m = tuple(m)
            if len(m) not in (2, 3):
                raise AscurveValueError('mode %d must be (fn, zeta) or (fn, zeta, weight), got %r'
                                        % (i + 1, m))
            self.modes.append(BeamPlant(m[0], m[1], dt))
            weight = 1.0 if len(m) == 2 else float(m[2])
            if not math.isfinite(weight):
                raise AscurveValueError('mode %d weight must be finite, got %r' % (i + 1, weight))
            self.weights.append(weight)
        self.dt = self.modes[0].dt

    @property
    def tip_acc(self):
        """Tip acceleration relative to the base at the last sample [m/s^2]."""
        return float(sum(w * m.tip_acc for w, m in zip(self.weights, self.modes)))

    @property
    def base_acc(self):
        """Return the base acceleration of the last sample [m/s^2]."""
        return self.modes[0].base_acc

    @property
    def expm_evaluations(self):
        """Return how many matrix exponentials were computed."""
        return sum(m.expm_evaluations for m in self.modes)

    @property
    def state(self):
        """Relative position and velocity of the first mode ``(x2, x2')`` [m, m/s]."""
        return self.modes[0].state

    @property
    def states(self):
        """Return ``(x2, x2')`` of every mode."""
        return [m.state for m in self.modes]

    def reset(self, x2=0.0, x2_dot=0.0, base_acc=0.0, others=None):
        """Set the first mode to ``(x2, x2_dot)``, the others to ``others`` (default at rest)."""
        others = list(others or [])
        for i, m in enumerate(self.modes):
            z = (x2, x2_dot) if i == 0 else (others[i - 1] if i - 1 < len(others) else (0, 0))
            m.reset(z[0], z[1], base_acc)

    def step(self, base_acc_next, dt=None):
        """Advance one sample interval and return the new tip acceleration."""
        for m in self.modes:
            m.step(base_acc_next, dt)
        return self.tip_acc

    def simulate(self, base_acc):
        """Run the plant over base accelerations at the default sample time (tip acc)."""
        return np.array([self.step(u) for u in np.asarray(base_acc, dtype=float).ravel()])


class AxisPlant:
    """
    One joint: a stage (:class:`StageModel`) carrying its beam, as :class:`MultiAxisPlant` has.

    The same ``place`` / ``reset`` / ``step`` / ``state`` as :class:`MultiAxisPlant` for one
    joint, with floats in place of arrays, so the simulated servo steps one joint or several
    the same way.  ``stage`` and ``beam`` may be replaced (a changed parameter).

    Parameters
    ----------
    stage : StageModel
        The stage.
    beam : BeamPlant or ModalBeamPlant
        Its beam.

    Examples
    --------
    >>> plant = AxisPlant(StageModel('ideal', 0.003), BeamPlant(15.87, 0.015, 0.003))
    >>> round(plant.step(0.0, 0.0, 1.0), 6)
    -0.980745

    """

    def __init__(self, stage, beam):
        self.stage = stage
        self.beam = beam

    @property
    def state(self):
        """Return the stage's position, velocity and acceleration."""
        return self.stage.state

    def place(self, p, v, a):
        """Put the stage at the setpoint, the beam at rest under that acceleration (tip)."""
        self.stage.reset(p, v, a)
        self.beam.reset(0.0, 0.0, a)
        return self.beam.tip_acc

    def reset(self, position):
        """Put the stage at rest at ``position``, the beam at rest (tip)."""
        return self.place(position, 0.0, 0.0)

    def step(self, p, v, a, dt=None):
        """Advance the stage to the setpoint and the beam with it; return the tip acceleration."""
        _, _, acc = self.stage.step(p, v, a, dt)
        return self.beam.step(acc, dt)


#: Most bending modes a joint's beam has in :class:`MultiAxisPlant`.
MAX_AXIS_MODES = 2


def axis_beam(modes, dt):
    """
    Return the beam of one joint: a :class:`BeamPlant`, or a :class:`ModalBeamPlant` for two.

    Parameters
    ----------
    modes : sequence of (fn, zeta)
        One or two modes.
    dt : float
        Default sample time [s], > 0.

    Returns
    -------
    BeamPlant or ModalBeamPlant
        The beam.

    Examples
    --------
    >>> type(axis_beam([(15.87, 0.015)], 0.003)).__name__
    'BeamPlant'

    """
    items = [tuple(m) for m in modes]
    if not 1 <= len(items) <= MAX_AXIS_MODES:
        raise AscurveValueError("a joint's beam has 1 to %d modes, got %d"
                                % (MAX_AXIS_MODES, len(items)))
    for i, m in enumerate(items):
        if len(m) != 2:
            raise AscurveValueError('mode %d must be (fn, zeta), got %r' % (i + 1, m))
    if len(items) == 1:
        return BeamPlant(items[0][0], items[0][1], dt)
    return ModalBeamPlant(items, dt)


class MultiAxisPlant:
    """
    Several joints, each a stage (:class:`StageModel`) carrying its own beam along its axis.

    Joint ``i``'s beam is driven by that stage's acceleration alone (the axes are decoupled:
    an XY stage whose tool tip bends along X and Y independently), so each axis is exactly the
    one-joint plant; ``step`` advances all of them by one sample interval.

    Parameters
    ----------
    joint_modes : sequence of sequences of (fn, zeta)
        Per joint, one or two beam modes (see :func:`axis_beam`).
    dt : float
        Default sample time [s], > 0.
    tracking, bandwidth_hz, damping
        The stage model of every joint (see :class:`StageModel`).

    Examples
    --------
    >>> plant = MultiAxisPlant([[(15.87, 0.015)], [(12.5, 0.015)]], 0.003)
    >>> plant.step([0.0, 0.0], [0.0, 0.0], [1.0, 0.5]).round(6).tolist()
    [-0.980745, -0.49364]

    """

    def __init__(self, joint_modes, dt, tracking='ideal', bandwidth_hz=20.0, damping=0.7):
        per_joint = [list(m) for m in joint_modes]
        if not per_joint:
            raise AscurveValueError('joint_modes must name at least one joint, got none')
        self.beams = []
        for i, modes in enumerate(per_joint):
            try:
                self.beams.append(axis_beam(modes, dt))
            except AscurveValueError as exc:
                raise AscurveValueError('joint %d: %s' % (i, exc)) from None
        self.stages = [StageModel(tracking, dt, bandwidth_hz, damping) for _ in per_joint]
        self.dt = self.stages[0].dt

    @property
    def joints(self):
        """Return the number of joints."""
        return len(self.stages)

    @property
    def state(self):
        """Return the stages' positions, velocities and accelerations (arrays)."""
        return tuple(np.array(x) for x in zip(*(s.state for s in self.stages)))

    @property
    def tip_acc(self):
        """Return each joint's tip acceleration relative to its base [m/s^2]."""
        return np.array([b.tip_acc for b in self.beams])

    def _vectors(self, p, v, a):
        out = [np.atleast_1d(np.asarray(x, dtype=float)) for x in (p, v, a)]
        for name, x in zip('pva', out):
            if x.shape != (self.joints,):
                raise AscurveValueError('setpoint %s must have %d entries (one per joint), '
                                        'got %r' % (name, self.joints, x.tolist()))
        return out

    def place(self, p, v, a):
        """Put every stage at the setpoint, its beam at rest under that acceleration."""
        p, v, a = self._vectors(p, v, a)
        for i, (stage, beam) in enumerate(zip(self.stages, self.beams)):
            stage.reset(p[i], v[i], a[i])
            beam.reset(0.0, 0.0, a[i])
        return self.tip_acc

    def reset(self, positions):
        """Put every stage at rest at ``positions``, its beam at rest."""
        n = self.joints
        return self.place(positions, np.zeros(n), np.zeros(n))

    def step(self, p, v, a, dt=None):
        """
        Advance every joint to its next setpoint; return the tip accelerations.

        Parameters
        ----------
        p, v, a : array_like, shape (n,)
            Setpoints per joint at the end of the interval.
        dt : float or None
            Interval [s]; default the model's ``dt``.

        Returns
        -------
        numpy.ndarray
            Tip acceleration per joint, shape ``(n,)`` [m/s^2].

        """
        p, v, a = self._vectors(p, v, a)
        tips = np.empty(self.joints)
        for i, (stage, beam) in enumerate(zip(self.stages, self.beams)):
            _, _, acc = stage.step(p[i], v[i], a[i], dt)
            tips[i] = beam.step(acc, dt)
        return tips

    def simulate(self, p, v, a):
        """Run the plant over setpoint rows ``(N, n)`` at the default sample time (tips)."""
        rows = [np.asarray(x, dtype=float).reshape(-1, self.joints) for x in (p, v, a)]
        return np.array([self.step(*r) for r in zip(*rows)])
