"""
Plan one goal from a profile server's settings: choose the shape, plan the move, predict it.

Pure (no rclpy): the profile server runs :func:`plan_goal` on its planner thread with a
snapshot of its parameter values; the settings are keyed by the names of the parameter table
(``params.PARAMETERS['profile_server']``): ``profile``, ``tuning``, ``beta``, ``gamma``,
``chasm_beta``, ``vmax``, ``amax``, ``natural_frequency_hz``, ``damping_ratio``,
``mode2_frequency_hz`` and ``mode2_damping_ratio`` (a second mode when the frequency is > 0),
``frequency_band``, ``jerk_max``, ``settling_tolerance``, ``robust_search`` (``fast`` when
absent; ``auto`` is a policy of the server, :func:`search_of`).  :func:`plan_goal_stop` plans
the stop of a running move with the settings it was planned with.  A server of several joints
plans with :func:`plan_sync_goal` (and stops with :func:`plan_sync_stop`), from the same
settings and each joint's ``<joint>.<setting>`` values (``params.joint_settings``).
"""

from dataclasses import dataclass
import math
from typing import Optional

from .beam import Beam, Residual, residual
from .multiaxis import plan_sync_move, predict_axes, SyncMove, tune_sync_move
from .profile import MoveProfile, plan_move
from .stop import plan_stop, StoppedMove
from .tuning import MoveContext, tune, Tuning


def search_of(settings, ahead=False):
    """
    Return the search of robust tuning that ``settings['robust_search']`` asks for.

    ``auto`` is the thorough search for a goal planned ahead, during the move before it (its
    tuning time passes during that move), and the fast search for a goal planned when it is
    due; ``fast`` when the setting is absent.
    """
    search = settings.get('robust_search', 'fast')
    if search == 'auto':
        return 'thorough' if ahead else 'fast'
    return search


@dataclass(frozen=True)
class Shape:
    """
    The shape a move gets from the settings.

    Attributes
    ----------
    beta, gamma : float
        Smoothness and asymmetry.
    label : str
        The tuning mode reported in ``move_plan`` (``'none'`` for scurve and trapezoid).
    tuning : Tuning or None
        The tuning result, for an ascurve.

    """

    beta: float
    gamma: float
    label: str
    tuning: Optional[Tuning]


@dataclass(frozen=True)
class PlannedGoal:
    """
    A planned goal: the move, how it was shaped, what it leaves on the model beam.

    Attributes
    ----------
    profile : MoveProfile
        The move.
    shape : Shape
        Its shape and tuning.
    predicted : Residual
        Residual vibration on the model beam (``natural_frequency_hz``, ``damping_ratio``).

    """

    profile: MoveProfile
    shape: Shape
    predicted: Residual


def shape_for(settings, distance):
    """
    Return the shape of a move for a profile server's settings.

    Parameters
    ----------
    settings : mapping
        Parameter values of the server, by parameter name.
    distance : float
        Length of the move [m] (move-aware tunings such as ``robust`` use it).

    Returns
    -------
    Shape
        ``beta, gamma``, the label and the tuning.

    Raises
    ------
    AscurveValueError
        When the tuning cannot shape a move with these settings.

    Examples
    --------
    >>> from ascurve_ros.params import defaults
    >>> s = shape_for(defaults('profile_server'), 0.27)
    >>> s.label, s.beta, round(s.gamma, 2)
    ('crater', 0.5, 1.26)

    """
    profile = settings['profile']
    if profile == 'trapezoid':
        return Shape(0.0, 1.0, 'none', None)
    if profile == 'scurve':
        return Shape(settings['beta'], 1.0, 'none', None)
    mode = settings['tuning']
    beta = settings['chasm_beta'] if mode == 'chasm' else settings['beta']
    band = settings['frequency_band']
    modes = None
    if settings.get('mode2_frequency_hz', 0.0) > 0.0:
        modes = ((settings['natural_frequency_hz'], settings['damping_ratio'], band),
                 (settings['mode2_frequency_hz'], settings['mode2_damping_ratio'], band))
    context = MoveContext(distance=abs(distance), band=band,
                          damping_ratio=settings['damping_ratio'],
                          jmax=settings['jerk_max'] or None, tol=settings['settling_tolerance'],
                          modes=modes, search=search_of(settings))
    t = tune(mode, fn=settings['natural_frequency_hz'], vmax=settings['vmax'],
             amax=settings['amax'], beta=beta, gamma=settings['gamma'], context=context)
    return Shape(t.beta, t.gamma, mode, t)


def plan_goal(settings, start, target):
    """
    Plan a move from ``start`` to ``target`` with a profile server's settings.

    Parameters
    ----------
    settings : mapping
        Parameter values of the server (a snapshot), by parameter name.
    start, target : float
        Start and target positions [m].

    Returns
    -------
    PlannedGoal
        The move, its shape and its predicted residual on the model beam.

    Raises
    ------
    AscurveValueError
        When the settings or the positions do not make a valid move.

    Examples
    --------
    >>> from ascurve_ros.params import defaults
    >>> goal = plan_goal(defaults('profile_server'), 0.0, 0.27)
    >>> round(goal.profile.duration, 3), goal.shape.tuning.m
    (2.098, 2)

    """
    shape = shape_for(settings, target - start)
    profile = plan_move(start, target, vmax=settings['vmax'], amax=settings['amax'],
                        beta=shape.beta, gamma=shape.gamma)
    predicted = residual(profile, Beam(settings['natural_frequency_hz'],
                                       settings['damping_ratio']))
    return PlannedGoal(profile, shape, predicted)


@dataclass(frozen=True)
class PlannedStop:
    """
    The stop of a running move and what it leaves on the model beam.

    Attributes
    ----------
    stopped : StoppedMove
        The move up to the stop, then the stop.
    predicted : Residual
        Residual of the whole stopped move on the model beam.
    pulse : Residual
        Residual of the stop's deceleration alone (0 for a shaped pulse on an undamped beam).

    """

    stopped: StoppedMove
    predicted: Residual
    pulse: Residual


def plan_goal_stop(settings, profile, t_stop):
    """
    Plan the stop of ``profile`` at ``t_stop`` with the settings the move was planned with.

    An ``ascurve`` move stops with a deceleration shaped for the model beam
    (``natural_frequency_hz``); a ``scurve`` or ``trapezoid`` move, which is not shaped for the
    beam, with the time-optimal one.

    Parameters
    ----------
    settings : mapping
        The parameter values the move was planned with.
    profile : MoveProfile
        The running move.
    t_stop : float
        When the stop begins, from the move's start [s].

    Returns
    -------
    PlannedStop
        The stopped move and its predicted residuals.

    Examples
    --------
    >>> from ascurve_ros.params import defaults
    >>> settings = defaults('profile_server')
    >>> goal = plan_goal(settings, 0.0, 0.27)
    >>> stop = plan_goal_stop(settings, goal.profile, 1.0)
    >>> stop.stopped.kind, round(stop.stopped.target, 4)
    ('deceleration', 0.1427)

    """
    fn = settings['natural_frequency_hz'] if settings['profile'] == 'ascurve' else None
    stopped = plan_stop(profile, t_stop, fn)
    beam = Beam(settings['natural_frequency_hz'], settings['damping_ratio'])
    return PlannedStop(stopped, residual(stopped, beam),
                       residual(stopped.deceleration_only(), beam))


def joint_modes(joints):
    """Return each joint's model modes ``[(fn, zeta, band)...]`` from its settings."""
    out = []
    for s in joints:
        modes = [(s['natural_frequency_hz'], s['damping_ratio'], s.get('frequency_band', 0.0))]
        if s.get('mode2_frequency_hz', 0.0) > 0.0:
            modes.append((s['mode2_frequency_hz'], s['mode2_damping_ratio'],
                          s.get('frequency_band', 0.0)))
        out.append(modes)
    return out


@dataclass(frozen=True)
class PlannedSyncGoal:
    """
    A planned goal of several joints: the synchronized move, its shape, each axis's prediction.

    Attributes
    ----------
    move : SyncMove
        The move.
    shape : Shape
        Its shape (the tuning on the path, for an ascurve).
    predicted : list of AxisPrediction
        Residual and settling of each joint's model beam(s) (``core.multiaxis.predict_axes``).
    primary_hz : float
        The model frequency a stop is shaped for (the mode the tuning refers to).
    note : str or None
        What the tuning did instead of the label, when it did.

    """

    move: SyncMove
    shape: Shape
    predicted: list
    primary_hz: float
    note: Optional[str] = None


def plan_sync_goal(settings, joints, start, target):
    """
    Plan a synchronized straight-line move of several joints with a server's settings.

    Parameters
    ----------
    settings : mapping
        The server's node-wide values: ``profile``, ``tuning``, ``beta``, ``gamma``,
        ``chasm_beta``, ``frequency_band``, ``settling_tolerance``.
    joints : sequence of mapping
        Per joint (in order), its ``max_velocity``, ``max_acceleration``, ``max_jerk`` (0 =
        none), ``natural_frequency_hz``, ``damping_ratio``, ``mode2_frequency_hz``,
        ``mode2_damping_ratio``.
    start, target : array_like
        Start and target of each joint [m].

    Returns
    -------
    PlannedSyncGoal
        The move, its shape and the per-axis prediction.

    Raises
    ------
    AscurveValueError
        When the positions, limits or tuning do not make a valid move.

    Examples
    --------
    >>> from ascurve_ros.params import defaults
    >>> x = {'max_velocity': 0.14, 'max_acceleration': 1.4, 'max_jerk': 28.0,
    ...      'natural_frequency_hz': 15.87, 'damping_ratio': 0.015, 'mode2_frequency_hz': 0.0,
    ...      'mode2_damping_ratio': 0.015}
    >>> y = dict(x, natural_frequency_hz=12.5)
    >>> goal = plan_sync_goal(dict(defaults('profile_server'), tuning='dual',
    ...                            frequency_band=0.0), [x, y], [0.0, 0.0], [0.2, 0.1])
    >>> goal.shape.label, round(goal.move.duration, 3)
    ('dual', 1.613)

    """
    names = settings.get('joint_names') or None
    if names is not None and len(names) != len(joints):
        names = None
    vmax = [j['max_velocity'] for j in joints]
    amax = [j['max_acceleration'] for j in joints]
    jmax = [j['max_jerk'] or math.inf for j in joints]
    band = settings['frequency_band']
    modes = joint_modes([dict(j, frequency_band=band) for j in joints])
    plain = [[(f, z) for f, z, _ in m] for m in modes]
    profile = settings['profile']
    if profile in ('trapezoid', 'scurve'):
        beta = 0.0 if profile == 'trapezoid' else settings['beta']
        move = plan_sync_move(start, target, vmax=vmax, amax=amax, beta=beta, gamma=1.0,
                              jmax=None if profile == 'trapezoid' else jmax, names=names)
        shape = Shape(beta, 1.0, 'none', None)
        primary, note = joints[0]['natural_frequency_hz'], None
    else:
        mode = settings['tuning']
        beta = settings['chasm_beta'] if mode == 'chasm' else settings['beta']
        plan = tune_sync_move(start, target, vmax=vmax, amax=amax, jmax=jmax, joint_modes=modes,
                              tuning=mode, tol=settings['settling_tolerance'], beta=beta,
                              gamma=settings['gamma'], names=names,
                              search=search_of(settings))
        move = plan.move
        shape = Shape(plan.tuning.beta, plan.tuning.gamma, mode, plan.tuning)
        primary, note = plan.modes[plan.primary].frequency_hz, plan.note
    return PlannedSyncGoal(move, shape, predict_axes(move, plain,
                                                     settings['settling_tolerance']),
                           primary, note)


def plan_sync_stop(settings, goal, t_stop):
    """
    Plan the stop of a running synchronized move at ``t_stop``, on its line.

    The path is stopped as one move (``core.stop``), shaped for ``goal.primary_hz`` for an
    ascurve, so every joint stops together on the line, within its limits.

    Parameters
    ----------
    settings : mapping
        The settings the move was planned with.
    goal : PlannedSyncGoal
        The running move.
    t_stop : float
        When the stop begins, from the move's start [s].

    Returns
    -------
    SyncMove
        The move up to the stop, then the stop (``target`` where it comes to rest).

    """
    fn = goal.primary_hz if settings['profile'] == 'ascurve' else None
    return goal.move.with_path(plan_stop(goal.move.path, t_stop, fn))
