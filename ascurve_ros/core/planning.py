"""
Plan one goal from a profile server's settings: choose the shape, plan the move, predict it.

Pure (no rclpy): the profile server runs :func:`plan_goal` on its planner thread with a
snapshot of its parameter values; the settings are keyed by the names of the parameter table
(``params.PARAMETERS['profile_server']``): ``profile``, ``tuning``, ``beta``, ``gamma``,
``chasm_beta``, ``vmax``, ``amax``, ``natural_frequency_hz``, ``damping_ratio``,
``mode2_frequency_hz`` and ``mode2_damping_ratio`` (a second mode when the frequency is > 0),
``frequency_band``, ``jerk_max``, ``settling_tolerance``.  :func:`plan_goal_stop` plans the
stop of a running move with the settings it was planned with.
"""

from dataclasses import dataclass
from typing import Optional

from .beam import Beam, Residual, residual
from .profile import MoveProfile, plan_move
from .stop import plan_stop, StoppedMove
from .tuning import MoveContext, tune, Tuning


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
                          modes=modes)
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
