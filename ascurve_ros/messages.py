"""
The message contract of the loop: topic names, typed ``move_plan`` / ``vibration_report``.

Pure Python (no rclpy): the nodes, the bag analysis, the demo, the CLI and the core's
frequency adaptation all read and write the contract through this module.  A
``DiagnosticStatus`` carries its values as text; :meth:`MovePlan.to_values` gives the dict the
nodes publish (``runtime.key_values`` turns it into ``KeyValue`` entries, floats at full
precision) and :meth:`MovePlan.from_values` reads one back, from text or from parsed numbers.
:func:`to_ns` converts a ``builtin_interfaces/Time``.
"""

from dataclasses import dataclass, fields
import math
import typing
from typing import Optional

#: Absolute target of the stage (``std_msgs/Float64``), in -> profile_server.
MOVE_GOAL = 'move_goal'
#: Targets of named joints (``sensor_msgs/JointState``: names + positions), in -> profile_server.
JOINT_GOAL = 'joint_goal'
#: The samples from the one due to ``window_s`` ahead, or one sample, per message
#: (``trajectory_msgs/JointTrajectory``), profile_server -> servo_sim.
SETPOINT = 'setpoint'
#: One status per goal (``diagnostic_msgs/DiagnosticStatus``), profile_server ->.
MOVE_PLAN = 'move_plan'
#: Each accepted move once, and again when stopped, as a trajectory ros2_control's
#: joint_trajectory_controller follows (``trajectory_msgs/JointTrajectory``), profile_server ->.
JOINT_TRAJECTORY = 'joint_trajectory'
#: Stage position and velocity (``sensor_msgs/JointState``), servo_sim ->.
JOINT_STATES = 'joint_states'
#: Beam tip acceleration relative to the base (``sensor_msgs/Imu``, one per sample), servo_sim ->.
TIP_ACCEL = 'tip_accel'
#: The same tip samples, those played at one wake-up per message
#: (``trajectory_msgs/JointTrajectory``), servo_sim -> monitor.
TIP_ACCEL_BATCH = 'tip_accel_batch'
#: One status per finished move (``diagnostic_msgs/DiagnosticStatus``), monitor ->.
VIBRATION_REPORT = 'vibration_report'
#: Node health (``diagnostic_msgs/DiagnosticArray``), the ROS convention (absolute).
DIAGNOSTICS = '/diagnostics'
#: The topics of the loop, as recorded by ``bag_recorder`` and read by ``ascurve analyze``.
LOOP_TOPICS = (SETPOINT, TIP_ACCEL, JOINT_STATES, MOVE_PLAN, VIBRATION_REPORT, DIAGNOSTICS)
#: Message type of each loop topic (rosbag2 type names).
TOPIC_TYPES = {
    MOVE_GOAL: 'std_msgs/msg/Float64',
    JOINT_GOAL: 'sensor_msgs/msg/JointState',
    SETPOINT: 'trajectory_msgs/msg/JointTrajectory',
    MOVE_PLAN: 'diagnostic_msgs/msg/DiagnosticStatus',
    JOINT_TRAJECTORY: 'trajectory_msgs/msg/JointTrajectory',
    JOINT_STATES: 'sensor_msgs/msg/JointState',
    TIP_ACCEL: 'sensor_msgs/msg/Imu',
    TIP_ACCEL_BATCH: 'trajectory_msgs/msg/JointTrajectory',
    VIBRATION_REPORT: 'diagnostic_msgs/msg/DiagnosticStatus',
    DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
}


def to_ns(stamp):
    """
    Convert a ``builtin_interfaces/Time`` (anything with ``sec``, ``nanosec``) to nanoseconds.

    Parameters
    ----------
    stamp : builtin_interfaces.msg.Time
        The stamp (an rclpy message or one decoded from a bag).

    Returns
    -------
    int
        Nanoseconds.

    Examples
    --------
    >>> from types import SimpleNamespace
    >>> to_ns(SimpleNamespace(sec=2, nanosec=5))
    2000000005

    """
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def window_of(msg, joint_name):
    """
    Read a ``JointTrajectory`` setpoint message as plain values.

    Works on rclpy messages and on messages decoded from bags (attributes only).

    Parameters
    ----------
    msg : trajectory_msgs.msg.JointTrajectory
        The message.
    joint_name : str
        The joint whose values are taken.

    Returns
    -------
    tuple
        ``((stamp_ns, offsets_ns, positions, velocities, accelerations), None)``, or
        ``(None, reason)`` when the message does not carry the joint's samples (the values
        themselves are checked by ``core.stream.check_window``).

    """
    names = list(msg.joint_names)
    if joint_name not in names:
        return None, 'joint_names %s do not include %r' % (names, joint_name)
    j = names.index(joint_name)
    offsets, p, v, a = [], [], [], []
    for k, pt in enumerate(msg.points):
        try:
            p.append(float(pt.positions[j]))
            v.append(float(pt.velocities[j]) if len(pt.velocities) else 0.0)
            a.append(float(pt.accelerations[j]) if len(pt.accelerations) else 0.0)
        except IndexError:
            return None, 'point %d: arrays are shorter than joint_names' % k
        d = pt.time_from_start
        offsets.append(int(d.sec) * 1_000_000_000 + int(d.nanosec))
    return (to_ns(msg.header.stamp), offsets, p, v, a), None


def joints_window_of(msg, joint_names):
    """
    Read a ``JointTrajectory`` setpoint message of several joints as plain values.

    Parameters
    ----------
    msg : trajectory_msgs.msg.JointTrajectory
        The message; its ``joint_names`` must include every one of ``joint_names``.
    joint_names : sequence of str
        The joints whose values are taken, in this order.

    Returns
    -------
    tuple
        ``((stamp_ns, offsets_ns, positions, velocities, accelerations), None)`` with one
        tuple of values per point (one value per joint), or ``(None, reason)``.

    """
    names = list(msg.joint_names)
    missing = [j for j in joint_names if j not in names]
    if missing:
        return None, 'joint_names %s do not include %s' % (names, missing)
    cols = [names.index(j) for j in joint_names]
    offsets, p, v, a = [], [], [], []
    for k, pt in enumerate(msg.points):
        try:
            p.append(tuple(float(pt.positions[j]) for j in cols))
            v.append(tuple(float(pt.velocities[j]) for j in cols) if len(pt.velocities)
                     else (0.0,) * len(cols))
            a.append(tuple(float(pt.accelerations[j]) for j in cols) if len(pt.accelerations)
                     else (0.0,) * len(cols))
        except IndexError:
            return None, 'point %d: arrays are shorter than joint_names' % k
        d = pt.time_from_start
        offsets.append(int(d.sec) * 1_000_000_000 + int(d.nanosec))
    return (to_ns(msg.header.stamp), offsets, p, v, a), None


def axis_values(per_joint):
    """
    Return per-joint values as flat ``<joint>.<key>`` key/values (``move_plan``, reports).

    Parameters
    ----------
    per_joint : dict
        Joint name to a dict of key to value (None values are left out).

    Returns
    -------
    dict
        ``{'<joint>.<key>': value}`` in joint order.

    Examples
    --------
    >>> axis_values({'x': {'target_position': 0.2}, 'y': {'target_position': 0.1}})
    {'x.target_position': 0.2, 'y.target_position': 0.1}

    """
    return {'%s.%s' % (j, k): v for j, d in per_joint.items() for k, v in d.items()
            if v is not None}


def axes_of(values, joint_names, kinds):
    """
    Read the ``<joint>.<key>`` values of :func:`axis_values` back.

    Parameters
    ----------
    values : dict
        Key/values (text or numbers).
    joint_names : sequence of str
        The joints.
    kinds : dict
        Key to type (``float``, ``int``, ``bool``, ``str``); absent keys are None.

    Returns
    -------
    dict
        Joint name to ``{key: value}``.

    Raises
    ------
    ValueError
        When a value does not read as its type.

    """
    out = {}
    for j in joint_names:
        row = {}
        for key, kind in kinds.items():
            raw = values.get('%s.%s' % (j, key))
            try:
                row[key] = _parse(kind, raw)
            except (TypeError, ValueError):
                raise ValueError('%s.%s=%r is not a %s' % (j, key, raw, kind.__name__)) from None
        out[j] = row
    return out


def names_of(text):
    """Return the joint names of a ``joint_names`` value (comma-separated), [] for None."""
    return [x for x in (text or '').split(',') if x]


def tip_rows_of(msg):
    """
    Read a ``tip_accel_batch`` message of one or several axes: each point's time and values.

    Parameters
    ----------
    msg : trajectory_msgs.msg.JointTrajectory
        ``joint_names`` the tips (``<joint>_tip``), ``accelerations`` one value per tip.

    Returns
    -------
    list of tuple
        ``(stamp_ns, (acceleration, ...))`` per point, in message order (NaN for a missing
        value).

    """
    base = to_ns(msg.header.stamp)
    n = max(len(msg.joint_names), 1)
    out = []
    for pt in msg.points:
        d = pt.time_from_start
        acc = [float(x) for x in pt.accelerations][:n]
        acc += [math.nan] * (n - len(acc))
        out.append((base + int(d.sec) * 1_000_000_000 + int(d.nanosec), tuple(acc)))
    return out


def tip_batch_of(msg):
    """
    Read a ``tip_accel_batch`` message: each point's time and tip acceleration.

    Parameters
    ----------
    msg : trajectory_msgs.msg.JointTrajectory
        ``header.stamp`` + ``time_from_start`` = each sample's time; the acceleration in
        ``accelerations[0]`` (NaN when a point has none).

    Returns
    -------
    list of tuple
        ``(stamp_ns, acceleration)`` per point, in message order.

    """
    base = to_ns(msg.header.stamp)
    out = []
    for pt in msg.points:
        d = pt.time_from_start
        acc = float(pt.accelerations[0]) if len(pt.accelerations) else math.nan
        out.append((base + int(d.sec) * 1_000_000_000 + int(d.nanosec), acc))
    return out


def _kind(annotation):
    """Return the plain type of a field annotation (``Optional[float]`` -> ``float``)."""
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    return args[0] if args else annotation


def _parse(kind, value):
    """Read one value (text from a ``KeyValue``, or a number) as ``kind``."""
    if value is None:
        return None
    if kind is bool:
        return value if isinstance(value, bool) else str(value).strip().lower() in ('true', '1')
    if kind is int:
        return int(value)
    if kind is float:
        return math.nan if value == '' else float(value)
    return str(value)


class _Record:
    """Conversion of a dataclass to and from ``DiagnosticStatus`` key/values."""

    def to_values(self):
        """
        Return the key/values in contract order, leaving out fields that are None.

        Returns
        -------
        dict
            Key to value (numbers stay numbers; ``runtime.key_values`` formats them).

        """
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) is not None}

    @classmethod
    def from_values(cls, values):
        """
        Read a record from key/values (text as published, or parsed numbers).

        Parameters
        ----------
        values : dict
            Key to value; unknown keys are ignored, missing optional ones are None.

        Returns
        -------
        MovePlan or VibrationReport
            The record.

        Raises
        ------
        ValueError
            A required key is missing, or a value does not read as its field's type.

        """
        hints = typing.get_type_hints(cls)
        kwargs = {}
        for f in fields(cls):
            if f.name not in values:
                continue
            try:
                kwargs[f.name] = _parse(_kind(hints[f.name]), values[f.name])
            except (TypeError, ValueError):
                kind = _kind(hints[f.name]).__name__
                raise ValueError('%s %s=%r is not a %s'
                                 % (cls.__name__, f.name, values[f.name], kind)) from None
        try:
            return cls(**kwargs)
        except TypeError:
            missing = [f.name for f in fields(cls) if f.name not in kwargs]
            raise ValueError('%s lacks %s' % (cls.__name__, ', '.join(missing))) from None


@dataclass(frozen=True)
class MovePlan(_Record):
    """
    An accepted goal as the profile server publishes it on ``move_plan`` (level OK).

    Attributes
    ----------
    move_id : int
        Goal number of the server (1, 2, ...).
    start_stamp_ns, end_stamp_ns : int
        Commanded start and end on the server's sample clock [ns].
    amax : float
        Acceleration limit of the move [m/s^2].
    start_position, target_position : float
        Where the move starts and ends [m].
    profile, tuning : str
        Profile family and the tuning label (``'none'`` for scurve and trapezoid).
    beta, gamma : float
        Shape of the move.
    vmax, jerk, jerk_decel : float
        Velocity limit [m/s], jerk of the acceleration and deceleration phases [m/s^3].
    natural_frequency_hz, damping_ratio : float
        The model the move was tuned to.
    duration_s : float
        Commanded duration [s].
    last_sample_stamp_ns, samples : int
        Stamp of the move's last setpoint sample and the number of its samples.
    rate_hz : float
        Setpoint rate [Hz].
    case : str
        Distance case of the profile.
    peak_velocity, fn_tau, predicted_residual : float
        Peak speed [m/s], model ``fn tau_m``, eq. (12) residual on the model beam.
    tuning_k, tuning_m : int or None
        C1 / C2 integers of the tuning, when they hold.
    stopped : bool or None
        True on the plan published again when the move is stopped (the same ``move_id``;
        ``end_stamp_ns``, ``duration_s``, ``samples`` and ``predicted_residual`` are then the
        stopped move's).
    stop_stamp_ns : int or None
        When the stop began [ns].
    end_position : float or None
        Where the stopped move comes to rest [m] (``target_position`` stays the goal).
    stop_kind : str or None
        ``deceleration``, ``rest_of_move`` (it was decelerating already) or ``at_rest``.
    stop_residual : float or None
        Predicted residual ``a*`` of the stop's deceleration alone on the model beam.
    joint_names : str or None
        A synchronized move of several joints: their names, comma-separated.  The per-joint
        values are then ``<joint>.<key>`` entries beside these (:func:`axis_values`), the
        position fields are None and ``beta, gamma, jerk, ...`` are those of the path.

    Examples
    --------
    >>> plan = MovePlan(move_id=1, start_stamp_ns=0, end_stamp_ns=2_000_000_000, amax=1.4)
    >>> values = {k: str(v) for k, v in plan.to_values().items()}
    >>> MovePlan.from_values(values).end_stamp_ns
    2000000000

    """

    move_id: int
    start_stamp_ns: int
    end_stamp_ns: int
    amax: float
    start_position: Optional[float] = None
    target_position: Optional[float] = None
    profile: Optional[str] = None
    tuning: Optional[str] = None
    beta: Optional[float] = None
    gamma: Optional[float] = None
    vmax: Optional[float] = None
    jerk: Optional[float] = None
    jerk_decel: Optional[float] = None
    natural_frequency_hz: Optional[float] = None
    damping_ratio: Optional[float] = None
    duration_s: Optional[float] = None
    last_sample_stamp_ns: Optional[int] = None
    samples: Optional[int] = None
    rate_hz: Optional[float] = None
    case: Optional[str] = None
    peak_velocity: Optional[float] = None
    fn_tau: Optional[float] = None
    predicted_residual: Optional[float] = None
    tuning_k: Optional[int] = None
    tuning_m: Optional[int] = None
    stopped: Optional[bool] = None
    stop_stamp_ns: Optional[int] = None
    end_position: Optional[float] = None
    stop_kind: Optional[str] = None
    stop_residual: Optional[float] = None
    joint_names: Optional[str] = None

    def to_values(self):
        """
        Return the key/values in the order of the interface contract (README).

        Returns
        -------
        dict
            Key to value, optional fields that are None left out.

        """
        order = ('move_id', 'start_position', 'target_position', 'profile', 'tuning', 'beta',
                 'gamma', 'vmax', 'amax', 'jerk', 'jerk_decel', 'natural_frequency_hz',
                 'damping_ratio', 'duration_s', 'start_stamp_ns', 'end_stamp_ns',
                 'last_sample_stamp_ns', 'samples', 'rate_hz', 'case', 'peak_velocity',
                 'fn_tau', 'predicted_residual', 'tuning_k', 'tuning_m', 'stopped',
                 'stop_stamp_ns', 'end_position', 'stop_kind', 'stop_residual',
                 'joint_names')
        values = super().to_values()
        return {k: values[k] for k in order if k in values}


@dataclass(frozen=True)
class RejectedGoal(_Record):
    """
    A refused goal as published on ``move_plan`` (level ERROR).

    Attributes
    ----------
    move_id : int
        Goal number of the server.
    target_position, start_position : float
        The goal and where the stage was [m].
    reason : str
        Why it was refused (names the value and the limit).

    Examples
    --------
    >>> RejectedGoal(3, 0.9, 0.0, 'target 0.9 m is outside [0, 0.5] m').to_values()['reason']
    'target 0.9 m is outside [0, 0.5] m'

    """

    move_id: int
    target_position: float
    start_position: float
    reason: str


@dataclass(frozen=True)
class VibrationReport(_Record):
    """
    One finished move as the vibration monitor publishes it on ``vibration_report``.

    Attributes
    ----------
    move_id : int or None
        The move's ``move_plan`` id.
    tolerance : float
        Settling band [m/s^2].
    samples : int
        Tip samples the metrics come from.
    start_stamp_ns, end_stamp_ns : int
        The move's commanded start and end [ns].
    natural_frequency_hz, predicted_residual : float or None
        The plan's model frequency and predicted residual, passed on.
    settling_time_s, settled_at_s : float or None
        Settling instant after the commanded end and after the start [s].
    residual_peak, residual_a_star : float or None
        Largest ``|tip_acc|`` after the end [m/s^2], and divided by ``amax``.
    fn_estimate_hz, fn_uncertainty_hz, zeta_estimate : float or None
        Damped-sinusoid fit of the ring after the end.
    settled : bool or None
        Whether the tip stayed in the band for a ring period before the observation ended.
    complete : bool or None
        False when the samples did not cover the move (then ``reason`` says why and the
        metrics are absent); None when not stated (read as complete).
    observed_after_end_s, max_gap_s : float or None
        How long the tip was observed after the end, the largest sample gap [s].
    reason : str or None
        Why the move is incomplete or could not be measured.
    stopped : bool or None
        True for a move that was stopped (``end_stamp_ns`` is then the stopped move's end).
    end_position : float or None
        Where a stopped move came to rest [m].
    joint_names : str or None
        A move of several joints: their names, comma-separated; the fields above are then
        the move as a whole (settled when every axis is, the latest axis's instants, the
        largest residual) and ``<joint>.<key>`` entries give each axis
        (:data:`AXIS_REPORT_KEYS`).

    Examples
    --------
    >>> rep = VibrationReport.from_values({'move_id': '2', 'complete': 'False',
    ...                                    'reason': 'no tip samples during the move'})
    >>> rep.complete, rep.settling_time_s
    (False, None)

    """

    move_id: Optional[int] = None
    tolerance: Optional[float] = None
    samples: Optional[int] = None
    start_stamp_ns: Optional[int] = None
    end_stamp_ns: Optional[int] = None
    natural_frequency_hz: Optional[float] = None
    predicted_residual: Optional[float] = None
    settling_time_s: Optional[float] = None
    settled_at_s: Optional[float] = None
    residual_peak: Optional[float] = None
    residual_a_star: Optional[float] = None
    fn_estimate_hz: Optional[float] = None
    fn_uncertainty_hz: Optional[float] = None
    zeta_estimate: Optional[float] = None
    settled: Optional[bool] = None
    complete: Optional[bool] = None
    observed_after_end_s: Optional[float] = None
    max_gap_s: Optional[float] = None
    reason: Optional[str] = None
    stopped: Optional[bool] = None
    end_position: Optional[float] = None
    joint_names: Optional[str] = None


#: Per-axis keys of a report of several joints (``<joint>.<key>``).
AXIS_REPORT_KEYS = {'settled_at_s': float, 'settling_time_s': float, 'residual_peak': float,
                    'residual_a_star': float, 'fn_estimate_hz': float, 'settled': bool}
#: Per-axis keys of a plan of several joints.
AXIS_PLAN_KEYS = {'start_position': float, 'target_position': float, 'end_position': float,
                  'vmax': float, 'amax': float, 'natural_frequency_hz': float,
                  'damping_ratio': float, 'predicted_residual': float,
                  'predicted_settled_at_s': float}


#: The metrics of a report that the bag analysis recomputes and compares.
REPORT_METRICS = ('settling_time_s', 'settled_at_s', 'residual_peak', 'residual_a_star',
                  'fn_estimate_hz')
