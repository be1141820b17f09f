"""
The one table of node parameters: type, default, range or choices, read-only flag, description.

Every node declares its parameters from :data:`PARAMETERS` (``nodes.runtime.NodeParameters``,
which builds a ``ParameterDescriptor`` with a ``FloatingPointRange`` / ``IntegerRange`` and
installs a set-parameters callback running :func:`validate`), and the README's parameter table is
rendered from the same table (:func:`parameter_tables`).  Defaults are the paper's experimental
setup (Table II and Section VI).

To add a parameter, append a :class:`Param` to the node's list; to add a cross-check between
parameters, append a function to :data:`CROSS_CHECKS`.  Pure Python: nothing here needs rclpy
(the ROS side, descriptors and the set-parameters callbacks, is ``nodes.runtime``).
"""

from dataclasses import dataclass
from typing import Callable, Dict, List, Optional, Tuple

from ascurve_ros.core.tuning import check_move_gamma, MOVE_GAMMA, SEARCH_POLICIES, TUNERS
from ascurve_ros.core.validation import AscurveValueError, check_finite, check_range, DAMPING_MAX

#: ROS parameter types used here (names as in ``rcl_interfaces/msg/ParameterType``).
TYPES = ('double', 'integer', 'string', 'bool', 'string_array')
#: What a value of each type is, for the message about a value of another type.
TYPE_TEXT = {'double': 'a double', 'integer': 'an integer', 'string': 'a string',
             'bool': 'a bool', 'string_array': 'a list of strings'}


@dataclass(frozen=True)
class Param:
    """
    One node parameter.

    Attributes
    ----------
    name : str
        Parameter name.
    kind : str
        ROS type, one of :data:`TYPES`.
    default : object
        Default value (the paper's setup).
    description : str
        One sentence, with the unit in brackets.
    bounds : tuple of float, optional
        Closed interval ``(lo, hi)`` for numbers.
    choices : tuple of str, optional
        Allowed values for strings.
    read_only : bool
        Fixed after start (settable only at launch, e.g. with ``--params-file``).
    shape : bool
        Shapes the next move (the profile server's planning reads it; a change applies from
        the next goal).
    check_value : callable, optional
        ``check_value(value, name)`` raising ``AscurveValueError`` with the reason, for a
        double whose range needs more words than its bounds (it replaces the bounds check).

    """

    name: str
    kind: str
    default: object
    description: str
    bounds: Optional[Tuple[float, float]] = None
    choices: Optional[Tuple[str, ...]] = None
    read_only: bool = False
    shape: bool = False
    check_value: Optional[Callable[[float, str], float]] = None

    def type_error(self, value):
        """Return the message for a value of another type than the parameter's."""
        text = '%s must be %s, got %r' % (self.name, TYPE_TEXT[self.kind], value)
        if self.kind == 'double' and isinstance(value, int) and not isinstance(value, bool):
            # ROS types a parameter by how its value is written: 1 is an integer.
            text += ' (write %r.0)' % value
        return text

    def check(self, value):
        """
        Return an error message for ``value``, or None when it is valid.

        Parameters
        ----------
        value : object
            Candidate value.

        Returns
        -------
        str or None
            What is wrong, naming the parameter, the value and the limit.

        """
        if self.kind == 'double':
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return self.type_error(value)
            try:
                check_finite(self.name, value)
                if self.check_value is not None:
                    self.check_value(value, self.name)
                elif self.bounds is not None:
                    check_range(self.name, value, *self.bounds)
            except AscurveValueError as exc:
                return str(exc)
        elif self.kind == 'integer':
            if isinstance(value, bool) or not isinstance(value, int):
                return self.type_error(value)
        elif self.kind == 'string':
            if not isinstance(value, str):
                return self.type_error(value)
        elif self.kind == 'bool' and not isinstance(value, bool):
            return self.type_error(value)
        elif self.kind == 'string_array':
            if isinstance(value, str) or not all(isinstance(x, str) for x in value):
                return self.type_error(value)
            return _check_joint_names(self.name, list(value))
        if self.kind != 'double' and self.bounds is not None and \
                not self.bounds[0] <= value <= self.bounds[1]:
            lo, hi = self.bounds
            return '%s must be in [%g, %g], got %r' % (self.name, lo, hi, value)
        if self.choices is not None and value not in self.choices:
            return '%s must be one of %s, got %r' % (self.name, ', '.join(self.choices), value)
        return None


def _check_joint_names(name, names):
    """Return what is wrong with a list of joint names, or None."""
    if not names:
        return '%s must name at least one joint, got []' % name
    for j in names:
        if not j or not all(c.isalnum() or c == '_' for c in j) or j[0].isdigit():
            return ('%s: joint name %r must be letters, digits and _ (not starting with a '
                    'digit), as it prefixes its parameters' % (name, j))
    if len(set(names)) != len(names):
        return '%s names a joint twice: %r' % (name, names)
    return None


def _joint_names():
    return Param('joint_names', 'string_array', ['stage'],
                 'The joints, moved together on straight lines when there are several (each '
                 'with its <joint>.<setting> parameters below); one name is the single-joint '
                 'node of joint_name, which it must equal (the default: [joint_name]).',
                 read_only=True)


#: Parameters whose default is another one's value, as a one-element list: one joint unless
#: told otherwise, the one ``joint_name`` names (so that ``-p joint_name:=axis1`` alone renames
#: the joint).  The nodes declare them after that one.
DEFAULT_FROM = {'joint_names': 'joint_name'}


def declared_default(p, values):
    """Return the default a node declares ``p`` with, given the values declared before it."""
    source = DEFAULT_FROM.get(p.name)
    return [values[source]] if source in values else p.default


def _diagnostics_period():
    return Param('diagnostics_period_s', 'double', 1.0,
                 "Period of the node's /diagnostics status [s].", (0.05, 60.0))


def _realtime_priority():
    return Param('realtime_priority', 'integer', 0,
                 "SCHED_FIFO priority for all of the node's threads, where permitted (root or "
                 'CAP_SYS_NICE; logged either way); 0 = normal scheduling [-].', (0, 99),
                 read_only=True)


def _lag_warn(what):
    return Param('lag_warn_s', 'double', 0.1,
                 '/diagnostics turns WARN when %s lags real time by more than this [s].' % what,
                 (0.001, 60.0))


#: Parameters of each node, in declaration (and README) order.
PARAMETERS: Dict[str, List[Param]] = {
    'profile_server': [
        Param('vmax', 'double', 0.14, 'Maximum velocity of the stage [m/s].', (1e-4, 100.0),
              shape=True),
        Param('amax', 'double', 1.4, 'Maximum acceleration of the stage [m/s^2].',
              (1e-4, 1000.0), shape=True),
        Param('natural_frequency_hz', 'double', 15.87,
              'Model natural frequency of the beam the profile is tuned to [Hz]; a new value '
              'retunes the next move.', (0.01, 1000.0), shape=True),
        Param('damping_ratio', 'double', 0.015,
              'Model damping ratio of the beam (for the predicted residual) [-].',
              (0.0, DAMPING_MAX), shape=True),
        Param('profile', 'string', 'ascurve',
              'Profile family: ascurve (beta, gamma from tuning), scurve (gamma = 1, beta from '
              'beta), trapezoid (beta = 0, gamma = 1).',
              choices=('ascurve', 'scurve', 'trapezoid'), shape=True),
        Param('tuning', 'string', 'crater',
              'How an ascurve is tuned to the model: crater (double zero on the pole, paper '
              'S1-S3), chasm (gamma by S2, beta = chasm_beta), manual (beta, gamma as given), '
              'robust (least worst-case settling over frequency_band of every mode, per '
              'move), dual (C2 on one mode, C1 on mode2_frequency_hz, or the other way round, '
              'whichever settles first); applies from the next move.', choices=tuple(TUNERS),
              shape=True),
        Param('beta', 'double', 0.5,
              'Smoothness for manual tuning and for the scurve profile [-].', (0.0, 1.0),
              shape=True),
        Param('gamma', 'double', 1.0,
              'Asymmetry for manual tuning, at least 1: the deceleration peaks at '
              'amax/gamma [-].', MOVE_GAMMA, shape=True, check_value=check_move_gamma),
        Param('chasm_beta', 'double', 0.75, 'Smoothness used by chasm tuning [-].',
              (0.0, 1.0), shape=True),
        Param('mode2_frequency_hz', 'double', 0.0,
              'Model frequency of a second mode (0 = none): robust tuning covers both, dual '
              'tuning cancels both [Hz].', (0.0, 1000.0), shape=True),
        Param('mode2_damping_ratio', 'double', 0.015,
              'Model damping ratio of the second mode [-].', (0.0, DAMPING_MAX), shape=True),
        Param('frequency_band', 'double', 0.1,
              'Relative half-width of the model frequency uncertainty robust and dual tuning '
              'cover, for each mode (0.1 = +-10 %) [-].', (0.0, 0.5), shape=True),
        Param('jerk_max', 'double', 0.0,
              'Jerk limit robust tuning respects (0 = none) [m/s^3].', (0.0, 1e9), shape=True),
        Param('settling_tolerance', 'double', 0.1,
              'Band on the tip acceleration whose worst-case settling robust tuning minimises '
              '[m/s^2].', (1e-9, 1e6), shape=True),
        Param('robust_search', 'string', 'fast',
              'Search of robust tuning: fast (p99 53 ms per new move in the last run here, on '
              'a slow machine), thorough '
              '(goes on from the fast result: scans a fine beta x gamma grid over the whole '
              'box gamma <= 4, not only its edges, then '
              'walks down valleys thinner than it in more directions: never worse, nearer the '
              'optimum where it is a narrow pocket or valley, about 1.6 times the time here; '
              'docs/BENCHMARKS.md section 5) or '
              'auto (thorough for a queued goal planned during the move before it, whose '
              'tuning time passes during that move; fast for a goal planned when it is due).',
              choices=SEARCH_POLICIES, shape=True),
        Param('adapt_frequency', 'bool', False,
              "Take the vibration monitor's fit of each move's ringing as the model "
              'natural_frequency_hz of the next move (fits of moves that stayed inside the '
              'tolerance, incomplete moves and poor fits are not used); a single joint only.'),
        Param('adapt_max_step', 'double', 0.2,
              'Largest relative change of the model frequency from one report [-].',
              (0.001, 1.0)),
        Param('adapt_max_uncertainty', 'double', 0.005,
              'Largest relative 1-sigma uncertainty of a frequency fit that is used [-].',
              (1e-6, 1.0)),
        Param('rate_hz', 'double', 333.0,
              'Setpoint rate (the paper samples at 3 ms) [Hz].', (1.0, 10000.0), read_only=True),
        Param('joint_name', 'string', 'stage',
              'Joint name in the setpoint trajectories.', read_only=True),
        _joint_names(),
        Param('position_min', 'double', 0.0, 'Lower travel limit of the stage [m].',
              (-1000.0, 1000.0)),
        Param('position_max', 'double', 0.5, 'Upper travel limit of the stage [m].',
              (-1000.0, 1000.0)),
        Param('initial_position', 'double', 0.0,
              'Where the stage is taken to be when no joint_states of joint_name arrives '
              'within start_position_timeout_s (a WARN says so) [m].', (-1000.0, 1000.0),
              read_only=True),
        # Longer than Fast DDS's participant announcement period (3 s): a server started
        # next to running nodes was measured to hear joint_states 0.05-3.0 s after it was up.
        Param('start_position_timeout_s', 'double', 5.0,
              'How long the server waits at start for the stage position on joint_states '
              'before it starts from initial_position (0 = do not wait) [s].', (0.0, 3600.0),
              read_only=True),
        Param('goal_policy', 'string', 'reject',
              'A goal that arrives while a move runs or is planned: reject (refused with the '
              'reason) or queue (runs after the moves before it).', choices=('reject', 'queue')),
        Param('queue_size', 'integer', 16,
              'Goals waiting at most with goal_policy queue; one more is refused [-].',
              (1, 10000)),
        Param('setpoint_mode', 'string', 'window',
              'window: each setpoint message carries the samples from the one due now to '
              'window_s ahead, sent every send_period_s (the format MoveIt Servo streams); '
              'point: one sample per message at rate_hz, so a message and an executor '
              'wake-up per sample in this node and servo_sim (measured here on a 2-core AMD '
              'EPYC: the three nodes took about 1.2 cores in point mode, 0.7 in window '
              'mode).', choices=('window', 'point'),
              read_only=True),
        Param('window_s', 'double', 0.1,
              'How far ahead of the due sample a setpoint window reaches (window mode) [s].',
              (0.006, 10.0), read_only=True),
        Param('send_period_s', 'double', 0.03,
              'Period of the setpoint windows (window mode) [s].', (0.003, 1.0),
              read_only=True),
        Param('stall_timeout_s', 'double', 0.3,
              'A setpoint stream with no message for this long is a stall: a watchdog thread '
              'logs it at ERROR and restarts the stream timer; at least two message periods '
              '(send_period_s, or 1 / rate_hz in point mode) [s].', (0.01, 60.0)),
        Param('test_cancel_stream_timer', 'bool', False,
              'Test only: set true to cancel the setpoint timer once, as if it had stopped '
              'firing (the stall watchdog then restarts it).'),
        _realtime_priority(),
        _lag_warn('the stream (a sample sent after its time)'),
        _diagnostics_period(),
    ],
    'servo_sim': [
        Param('natural_frequency_hz', 'double', 15.87,
              "True natural frequency of the simulated beam (14.28 emulates the paper's "
              '10 % modelling error) [Hz].', (0.01, 1000.0)),
        Param('damping_ratio', 'double', 0.015, 'True damping ratio of the simulated beam [-].',
              (0.0, DAMPING_MAX)),
        Param('mode2_frequency_hz', 'double', 0.0,
              'True frequency of a second bending mode (0 = none); the tip acceleration is the '
              'sum of the modal responses [Hz].', (0.0, 1000.0)),
        Param('mode2_damping_ratio', 'double', 0.015,
              'True damping ratio of the second mode [-].', (0.0, DAMPING_MAX)),
        Param('tracking', 'string', 'ideal',
              'Stage model: ideal (the stage follows the setpoint exactly) or servo (a '
              'second-order position loop of servo_bandwidth_hz and servo_damping).',
              choices=('ideal', 'servo')),
        Param('servo_bandwidth_hz', 'double', 30.0,
              'Natural frequency of the servo loop (tracking = servo) [Hz].', (0.1, 1000.0)),
        Param('servo_damping', 'double', 0.9, 'Damping ratio of the servo loop [-].',
              (0.05, 5.0)),
        Param('setpoint_timeout_s', 'double', 0.1,
              'When no new setpoint sample has come and the received samples have run out '
              'for longer than this, it is logged once; the last setpoint is held (samples '
              'that keep coming late are lag, on /diagnostics) [s]; a tick more than two '
              'joint_states periods (or half this, if less) after the one before (this node '
              'held up) judges the silence up to that one (diagnostics: hold_ups, the ticks '
              'more than two periods late).', (0.005, 3600.0)),
        Param('joint_name', 'string', 'stage', 'Joint name in joint_states.', read_only=True),
        _joint_names(),
        Param('initial_position', 'double', 0.0,
              'Stage position reported on joint_states until the first setpoint places the '
              'stage [m].', (-1000.0, 1000.0), read_only=True),
        Param('joint_states_rate_hz', 'double', 100.0,
              'Rate of joint_states, and of playing the received samples that are due [Hz].',
              (1.0, 1000.0), read_only=True),
        _realtime_priority(),
        _lag_warn('playing the samples (a sample played after its time, or none left)'),
        _diagnostics_period(),
    ],
    'vibration_monitor': [
        Param('tolerance', 'double', 0.1,
              'Settling band on the tip acceleration, +-tolerance [m/s^2].', (1e-9, 1e6)),
        Param('observation_window_s', 'double', 3.0,
              "How long after each move's commanded end the tip is observed, at most: the "
              'observation ends when the next move starts [s].',
              (0.01, 600.0)),
        Param('settle_hold_s', 'double', 1.0,
              'A move is reported early once the tip has stayed inside the band this long '
              'after its end (0 = always wait for the whole window) [s].', (0.0, 600.0)),
        Param('max_sample_gap_s', 'double', 0.05,
              'A gap between tip samples longer than this marks the move incomplete (WARN) [s].',
              (0.001, 60.0)),
        Param('stream_timeout_s', 'double', 2.0,
              'Wall time without tip samples after which a pending move is reported '
              'incomplete (WARN) [s]; a check more than 0.2 s (or half this, if less) after '
              'the one before (this node held up: its own work, no CPU) judges the silence up '
              'to that one (diagnostics: hold_ups, the checks more than 0.2 s late).',
              (0.05, 3600.0)),
        Param('buffer_s', 'double', 60.0,
              'Length of the tip-sample history kept in memory (bounds memory and the longest '
              'move reported) [s].', (1.0, 3600.0), read_only=True),
        Param('tip_topic', 'string', 'tip_accel_batch',
              "Where the tip samples come from: tip_accel_batch (servo_sim's samples, several "
              'per message) or tip_accel (sensor_msgs/Imu, one per message, as a real sensor '
              'publishes).', choices=('tip_accel_batch', 'tip_accel'), read_only=True),
        _lag_warn('the newest tip sample'),
        _diagnostics_period(),
    ],
}


def _joint_beam_rows(kind):
    """
    Return the per-joint beam settings: ``(Param, node-wide name)`` rows.

    ``kind`` says what the beam is to the node: ``'Model'`` (profile_server plans for it) or
    ``'True'`` (servo_sim simulates it).
    """
    return [
        (Param('natural_frequency_hz', 'double', 15.87,
               "%s frequency of the beam on the joint's axis [Hz]." % kind, (0.01, 1000.0),
               read_only=True), 'natural_frequency_hz'),
        (Param('damping_ratio', 'double', 0.015, '%s damping ratio of that beam [-].' % kind,
               (0.0, DAMPING_MAX), read_only=True), 'damping_ratio'),
        (Param('mode2_frequency_hz', 'double', 0.0,
               '%s frequency of its second mode (0 = none) [Hz].' % kind, (0.0, 1000.0),
               read_only=True), 'mode2_frequency_hz'),
        (Param('mode2_damping_ratio', 'double', 0.015,
               '%s damping ratio of the second mode [-].' % kind, (0.0, DAMPING_MAX),
               read_only=True), 'mode2_damping_ratio'),
    ]


#: Per-joint settings of a node with several ``joint_names``, declared as
#: ``<joint>.<setting>`` (the ros2_control convention: ``joint_limits.<joint>.max_velocity``,
#: JTC's ``gains.<joint>.p``); each defaults to the node-wide parameter named second, so a
#: setting common to all joints is set once.  Read-only: fixed at launch.
JOINT_PARAMETERS: Dict[str, List[Tuple[Param, str]]] = {
    'profile_server': [
        (Param('max_velocity', 'double', 0.14, "The joint's velocity limit [m/s].",
               (1e-4, 100.0), read_only=True), 'vmax'),
        (Param('max_acceleration', 'double', 1.4, "The joint's acceleration limit [m/s^2].",
               (1e-4, 1000.0), read_only=True), 'amax'),
        (Param('max_jerk', 'double', 0.0, "The joint's jerk limit (0 = none) [m/s^3].",
               (0.0, 1e9), read_only=True), 'jerk_max'),
        (Param('min_position', 'double', 0.0, "The joint's lower travel limit [m].",
               (-1000.0, 1000.0), read_only=True), 'position_min'),
        (Param('max_position', 'double', 0.5, "The joint's upper travel limit [m].",
               (-1000.0, 1000.0), read_only=True), 'position_max'),
        (Param('initial_position', 'double', 0.0,
               'Where the joint is taken to be without joint_states [m].', (-1000.0, 1000.0),
               read_only=True), 'initial_position'),
    ] + _joint_beam_rows('Model'),
    'servo_sim': _joint_beam_rows('True') + [
        (Param('initial_position', 'double', 0.0,
               'Position reported until the first setpoint [m].', (-1000.0, 1000.0),
               read_only=True), 'initial_position'),
    ],
}


def joint_names(values):
    """Return the joints of a node's values: ``joint_names``, or ``[joint_name]``."""
    names = list(values.get('joint_names') or [])
    return names if len(names) > 1 else [values.get('joint_name', 'stage')]


def joint_specs(node, values):
    """
    Return the ``<joint>.<setting>`` parameters of a node with several joints.

    Parameters
    ----------
    node : str
        Node name.
    values : dict
        The node-wide values (``joint_names`` and the defaults of the per-joint settings).

    Returns
    -------
    list of Param
        Empty for a single joint; else one per joint and setting, the default the node-wide
        value.

    Examples
    --------
    >>> specs = joint_specs('profile_server', dict(defaults('profile_server'),
    ...                                             joint_names=['x', 'y'], vmax=0.2))
    >>> [(p.name, p.default) for p in specs[:2]]
    [('x.max_velocity', 0.2), ('x.max_acceleration', 1.4)]

    """
    names = joint_names(values)
    if len(names) < 2 or node not in JOINT_PARAMETERS:
        return []
    out = []
    for j in names:
        for p, wide in JOINT_PARAMETERS.get(node, []):
            out.append(Param('%s.%s' % (j, p.name), p.kind, values.get(wide, p.default),
                             p.description, p.bounds, p.choices, p.read_only, p.shape))
    return out


def joint_settings(node, values):
    """Return ``{joint: {setting: value}}`` from a node's values (several joints)."""
    out = {}
    for j in joint_names(values):
        out[j] = {p.name: values.get('%s.%s' % (j, p.name), values.get(wide, p.default))
                  for p, wide in JOINT_PARAMETERS.get(node, [])}
    return out


def _one_joint(values, changed=None):
    names = list(values.get('joint_names') or [])
    if len(names) == 1 and 'joint_name' in values and names[0] != values['joint_name']:
        return ['joint_names %r has one joint, which must be joint_name %r (set joint_name for '
                'a single joint, or name several joints)' % (names, values['joint_name'])]
    return []


def _joint_limits(values, changed=None):
    if len(joint_names(values)) < 2:
        return []
    errors = []
    for j, s in joint_settings('profile_server', values).items():
        lo, hi, x0 = s['min_position'], s['max_position'], s['initial_position']
        if not lo < hi:
            errors.append('%s.min_position must be < %s.max_position, got %r >= %r'
                          % (j, j, lo, hi))
        elif changed is None and not lo <= x0 <= hi:
            errors.append('%s.initial_position must be in [%r, %r], got %r' % (j, lo, hi, x0))
    return errors


def _limits(values, changed=None):
    lo, hi = values.get('position_min'), values.get('position_max')
    errors = []
    if lo is not None and hi is not None and not lo < hi:
        errors.append('position_min must be < position_max, got %r >= %r' % (lo, hi))
    # initial_position only matters at start-up (it is read-only): once the stage has moved,
    # narrowing the limits around where it is now must not be refused because of it (the
    # server checks the current position and any target against new limits itself).
    x0 = values.get('initial_position') if changed is None else None
    if x0 is not None and lo is not None and hi is not None and not lo <= x0 <= hi:
        errors.append('initial_position must be in [position_min, position_max] = [%r, %r], '
                      'got %r' % (lo, hi, x0))
    return errors


def _dual_modes(values, changed=None):
    if values.get('tuning') != 'dual' or values.get('profile', 'ascurve') != 'ascurve':
        return []
    if len(joint_names(values)) > 1:
        return []  # several joints: the modes of the moving joints, per goal
    f1, f2 = values.get('natural_frequency_hz'), values.get('mode2_frequency_hz')
    if f2 is not None and f2 <= 0.0:
        return ['tuning dual needs a second mode: mode2_frequency_hz must be > 0, got %r' % f2]
    if f1 is not None and f2 is not None and f1 == f2:
        return ['tuning dual needs two different modes: mode2_frequency_hz must differ from '
                'natural_frequency_hz, got %r twice' % f2]
    return []


def _window_covers_period(values, changed=None):
    window, period, rate = (values.get(k) for k in ('window_s', 'send_period_s', 'rate_hz'))
    if None in (window, period, rate) or values.get('setpoint_mode') != 'window':
        return []
    if window < period + 2.0 / rate:
        return ['window_s must be >= send_period_s + 2 samples (%r s), got %r'
                % (period + 2.0 / rate, window)]
    return []


def _stall_beyond_period(values, changed=None):
    limit, mode = values.get('stall_timeout_s'), values.get('setpoint_mode')
    if limit is None or mode is None:
        return []
    if mode == 'window':
        period, what = values.get('send_period_s'), 'send_period_s'
    else:
        rate = values.get('rate_hz')
        period, what = (1.0 / rate if rate else None), '1 / rate_hz'
    if period is not None and limit < 2.0 * period:
        # Every normal gap between messages would be a stall.
        return ['stall_timeout_s must be >= 2 setpoint message periods (%s = %g s in %s '
                'mode): %g s, got %r' % (what, period, mode, 2.0 * period, limit)]
    return []


def _hold_within_window(values, changed=None):
    hold, window = values.get('settle_hold_s'), values.get('observation_window_s')
    if hold is not None and window is not None and hold > window:
        return ['settle_hold_s must be <= observation_window_s, got %r > %r' % (hold, window)]
    return []


def _fixed_with_joints(node, also=()):
    """
    Return a check refusing run-time changes that a node of several joints would not apply.

    With several joints the node-wide settings of :data:`JOINT_PARAMETERS` (``vmax``,
    ``natural_frequency_hz``, ...) are only the defaults of the ``<joint>.*`` parameters, and
    the node reads those once at start; ``also`` names the others it fixes at start.  Such a
    set would be accepted and change nothing, so it is refused with where to set it instead.
    """
    per_joint = {w: p.name for p, w in JOINT_PARAMETERS[node]}
    fixed_names = tuple(per_joint) + tuple(also)

    def check(values, changed=None):
        names = joint_names(values)
        if changed is None or len(names) < 2:
            return []
        errors = []
        for name in changed:
            if name not in fixed_names:
                continue
            if name in per_joint:
                where = ('it is only the default of %s, read at start: set those in the '
                         'parameter file' % ', '.join('%s.%s' % (j, per_joint[name])
                                                      for j in names))
            else:
                where = 'it is read at start'
            errors.append('%s cannot change at run time on a node of several joints (%s): %s'
                          % (name, ', '.join(names), where))
        return errors
    return check


def _adapt_one_joint(values, changed=None):
    if not values.get('adapt_frequency') or (changed is not None
                                             and 'adapt_frequency' not in changed):
        return []
    names = joint_names(values)
    if len(names) < 2:
        return []
    return ['adapt_frequency is for a single joint; this server has %d (%s)'
            % (len(names), ', '.join(names))]


#: Checks across parameters of one node: ``f(values, changed) -> list of error messages``
#: (``changed``: the names being set, None when all are checked at start-up).
CROSS_CHECKS: Dict[str, List[Callable[[dict], List[str]]]] = {
    'profile_server': [_limits, _dual_modes, _window_covers_period, _one_joint,
                       _joint_limits, _fixed_with_joints('profile_server'), _adapt_one_joint,
                       _stall_beyond_period],
    'servo_sim': [_one_joint, _fixed_with_joints(
        'servo_sim', ('tracking', 'servo_bandwidth_hz', 'servo_damping'))],
    'vibration_monitor': [_hold_within_window],
}


def specs(node):
    """
    Return the parameter list of a node.

    Parameters
    ----------
    node : str
        Node (executable) name, a key of :data:`PARAMETERS`.

    Returns
    -------
    list of Param
        In declaration order.

    """
    try:
        return PARAMETERS[node]
    except KeyError:
        raise ValueError('unknown node %r (known: %s)' % (node, ', '.join(PARAMETERS))) from None


def shape_parameters(node):
    """
    Return the names of a node's parameters that shape the next move.

    Parameters
    ----------
    node : str
        Node name.

    Returns
    -------
    tuple of str
        In declaration order (empty for nodes that plan nothing).

    """
    return tuple(p.name for p in specs(node) if p.shape)


def defaults(node):
    """
    Return the default value of every parameter of a node.

    Parameters
    ----------
    node : str
        Node name.

    Returns
    -------
    dict
        Name to default.

    """
    return {p.name: p.default for p in specs(node)}


def validate(node, values, changed=None, extra=()):
    """
    Check a full set of parameter values of a node.

    Parameters
    ----------
    node : str
        Node name.
    values : dict
        Name to value (normally the current values merged with the proposed changes).
    changed : iterable of str, optional
        Names being changed; only these get the single-parameter checks (all when None).
        Cross-checks always run on the whole set.
    extra : sequence of Param
        Further parameters of the node (its :func:`joint_specs`).

    Returns
    -------
    list of str
        Error messages; empty when the set is valid.

    """
    table = {p.name: p for p in list(specs(node)) + list(extra)}
    names = list(values) if changed is None else list(changed)
    errors = []
    for name in names:
        if name not in table:
            errors.append('%s has no parameter %r' % (node, name))
            continue
        msg = table[name].check(values[name])
        if msg:
            errors.append(msg)
    if not errors:
        for check in CROSS_CHECKS.get(node, []):
            errors.extend(check(values, changed))
    return errors


def _range_text(p):
    if p.bounds is not None:
        return '[%g, %g]' % p.bounds
    if p.choices is not None:
        return ', '.join('`%s`' % c for c in p.choices)
    return ''


def _default_text(p):
    if p.kind == 'string':
        return '`%s`' % p.default
    if p.kind == 'bool':
        return 'true' if p.default else 'false'
    if p.name in DEFAULT_FROM:
        return '`[%s]`' % DEFAULT_FROM[p.name]
    if p.kind == 'string_array':
        return '`[%s]`' % ', '.join(p.default)
    return '%g' % p.default


def parameter_tables(node=None):
    """
    Render the parameter table(s) as markdown for the README.

    Parameters
    ----------
    node : str, optional
        One node; all nodes (each under a ``####`` heading) when None.

    Returns
    -------
    str
        Markdown text ending with a newline.

    Examples
    --------
    >>> parameter_tables('vibration_monitor').splitlines()[2].split(' | ')[:4]
    ['| `tolerance`', 'double', '0.1', '[1e-09, 1e+06]']

    """
    from ascurve_ros.cli.output import markdown_table
    nodes = [node] if node is not None else list(PARAMETERS)
    out = []
    for name in nodes:
        if node is None:
            out.append('#### `%s`\n' % name)
        rows = [('`%s`' % p.name, p.kind, _default_text(p), _range_text(p),
                 p.description + (' Read-only.' if p.read_only else '')) for p in specs(name)]
        out.append(markdown_table(['parameter', 'type', 'default', 'range / choices',
                                   'description'], rows, align='lllll', pad=False))
        out.append('')
        if JOINT_PARAMETERS.get(name):
            out.append('Per joint, with several `joint_names` (`<joint>.<setting>`, e.g. '
                       '`x.%s`; the default is the node-wide parameter named):\n'
                       % JOINT_PARAMETERS[name][0][0].name)
            rows = [('`<joint>.%s`' % p.name, p.kind, '`%s`' % wide, _range_text(p),
                     p.description + (' Read-only.' if p.read_only else ''))
                    for p, wide in JOINT_PARAMETERS[name]]
            out.append(markdown_table(['parameter', 'type', 'default', 'range / choices',
                                       'description'], rows, align='lllll', pad=False))
            out.append('')
    return '\n'.join(out)
