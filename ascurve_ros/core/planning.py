"""
Plan one goal from a profile server's settings: choose the shape, plan the move, predict it.

Pure (no rclpy): the profile server runs :func:`plan_goal` on its planner thread with a
snapshot of its parameter values; the settings are keyed by the names of the parameter table
(``params.PARAMETERS['profile_server']``): ``profile``, ``tuning``, ``beta``, ``gamma``,
``chasm_beta``, ``vmax``, ``amax``, ``natural_frequency_hz``, ``damping_ratio``,
``mode2_frequency_hz`` and ``mode2_damping_ratio`` (a second mode when the frequency is > 0),
``frequency_band``, ``jerk_max``, ``settling_tolerance``.
"""

from dataclasses import dataclass
from typing import Optional

from .beam import Beam, Residual, residual
from .profile import MoveProfile, plan_move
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
