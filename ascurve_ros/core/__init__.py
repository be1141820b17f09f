"""
The numpy/scipy core of ascurve_ros: planning, tuning, analysis, plant models (no rclpy).

The public API, re-exported here (``from ascurve_ros.core import plan_move, tune``):

- :mod:`.profile`: :func:`plan_move` -> :class:`MoveProfile` (trapezoid, S-curve, AS-curve).
- :mod:`.tuning`: :func:`tune` and its modes in :data:`TUNERS` (crater, chasm, manual,
  robust), :func:`a_star` (eq. 12), :func:`free_vibration_conditions`, :func:`tau_m`.
- :mod:`.robust`: :func:`tune_robust`, the least worst-case settling over a frequency band.
- :mod:`.planning`: :func:`plan_goal`, a goal with a profile server's settings.
- :mod:`.beam`: exact :func:`tip_response`, :func:`residual` and :func:`settling` of a move.
- :mod:`.plant`: :class:`BeamPlant`, :class:`StageModel` (the servo's discrete model).
- :mod:`.measure`: :func:`observe_move`, :func:`settling_from_samples`,
  :func:`estimate_ring` from sampled tip acceleration.
- :mod:`.analysis`: :func:`sensitivity_curve`, :func:`insensitivity`, :func:`contour_map`.
- :mod:`.shapers`: ZV / ZVD / EI input shapers for comparison.
- :mod:`.bandshape`: :func:`plan_band_shape`, the shortest jerk-limited move that leaves less
  than the tolerance of ringing over a frequency band.
- :mod:`.adapt`: :func:`adapt_frequency` from a vibration report.
- :mod:`.stop`, :mod:`.trajectory`, :mod:`.multiaxis`: stopping a move, JTC trajectories,
  synchronized moves of several joints.
- :mod:`.validation`: :class:`AscurveValueError` and the validators.

``scipy.optimize`` and ``scipy.linalg`` are imported by the functions that use them, on their
first call: importing them takes about a second of CPU on a slow machine, which every node paid
at start-up, though a profile server of one joint never needs them and servo_sim needs only
``scipy.linalg`` (``test/test_startup_imports.py``). numba, which compiles the robust tuner's
kernels (:mod:`.kernels`), is imported the same way, on the first robust or dual tuning (or by
:func:`ascurve_ros.core.robust.prepare`).

Examples
--------
>>> from ascurve_ros.core import plan_move, tune
>>> t = tune('crater', 15.87, 0.14, 1.4)
>>> move = plan_move(0.0, 0.27, vmax=0.14, amax=1.4, beta=t.beta, gamma=t.gamma)
>>> round(t.gamma, 2), move.case
(1.26, 'long')

"""

from .adapt import adapt_frequency, Adaptation
from .analysis import contour_map, Insensitivity, insensitivity, sensitivity_curve
from .bandshape import BandShape, plan_band_shape
from .beam import Beam, Residual, residual, Settling, settling, tip_response
from .measure import estimate_ring, Observation, observe_move, RingFit, settling_from_samples
from .multiaxis import plan_sync_move, predict_axes, SyncMove, SyncPlan, tune_sync_move
from .planning import plan_goal, PlannedGoal, Shape, shape_for
from .plant import BeamPlant, StageModel
from .profile import MoveProfile, plan_move
from .robust import RobustTuning, tune_robust
from .shapers import make_shaper, SegmentedMotion, shape, Shaper, shaper_insensitivity
from .stop import plan_stop, StoppedMove
from .trajectory import trajectory_points, TrajectoryPoints
from .tuning import (a_star, free_vibration_conditions, MoveContext, tau_m, tune, TUNERS,
                     Tuning)
from .validation import AscurveValueError, DAMPING_MAX

__all__ = [
    'plan_move', 'MoveProfile',
    'tune', 'Tuning', 'MoveContext', 'TUNERS', 'a_star', 'free_vibration_conditions', 'tau_m',
    'tune_robust', 'RobustTuning',
    'plan_goal', 'PlannedGoal', 'Shape', 'shape_for',
    'Beam', 'tip_response', 'residual', 'Residual', 'settling', 'Settling',
    'BeamPlant', 'StageModel',
    'observe_move', 'Observation', 'settling_from_samples', 'estimate_ring', 'RingFit',
    'sensitivity_curve', 'insensitivity', 'Insensitivity', 'contour_map',
    'make_shaper', 'Shaper', 'shaper_insensitivity', 'SegmentedMotion', 'shape',
    'plan_band_shape', 'BandShape',
    'adapt_frequency', 'Adaptation',
    'plan_stop', 'StoppedMove', 'trajectory_points', 'TrajectoryPoints', 'plan_sync_move',
    'SyncMove', 'tune_sync_move', 'SyncPlan', 'predict_axes',
    'AscurveValueError', 'DAMPING_MAX',
]
