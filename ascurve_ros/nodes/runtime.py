"""
What the nodes share at run time: the Jazzy ``main()`` shape, QoS, key/values, /diagnostics.

- :func:`run` is every node's ``main()``: ``rclpy.init``, construct, spin, and on Ctrl-C or
  SIGTERM a clean exit 0; a node that cannot start (bad parameter, unreadable parameter file)
  says why in one line on stderr and exits 2.
- :func:`to_stamp` builds a ``builtin_interfaces/Time`` (``messages.to_ns`` reads one).
- :func:`key_values` / :func:`values_of` build and read ``DiagnosticStatus.values`` (the
  records of :mod:`ascurve_ros.messages` give and take those dicts).
- :func:`reliable_qos` is the QoS of the streams (reliable, keep-last, volatile).
- :class:`NodeParameters` declares a node's parameters from :mod:`ascurve_ros.params` and
  validates every set.
- :class:`DiagnosticsPublisher` publishes the node's health on ``/diagnostics`` periodically.
"""

import atexit
import faulthandler
import math
import numbers
import os
import signal
import socket
import sys
import threading

from ascurve_ros import params
from ascurve_ros.messages import DIAGNOSTICS
from ascurve_ros.nodes.entry import record_signals
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
import numpy as np
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
import rclpy
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR


def to_stamp(ns):
    """
    Convert integer nanoseconds to a ``builtin_interfaces/Time``.

    Parameters
    ----------
    ns : int
        Nanoseconds (>= 0).

    Returns
    -------
    builtin_interfaces.msg.Time
        The stamp.

    """
    ns = int(ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _text(value):
    """Format a value for a ``KeyValue`` (floats at full precision, bools as True/False)."""
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value))
    if isinstance(value, numbers.Integral):
        return str(int(value))
    if isinstance(value, numbers.Real):
        value = float(value)
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def key_values(pairs):
    """
    Build ``KeyValue`` entries (floats at full precision).

    Parameters
    ----------
    pairs : dict
        Key to value.

    Returns
    -------
    list of diagnostic_msgs.msg.KeyValue
        In the dict's order.

    """
    return [KeyValue(key=str(k), value=_text(v)) for k, v in pairs.items()]


def values_of(status):
    """
    Return the key/values of a ``DiagnosticStatus`` as a dict of strings.

    Parameters
    ----------
    status : diagnostic_msgs.msg.DiagnosticStatus
        The status.

    Returns
    -------
    dict
        Key to value text.

    """
    return {kv.key: kv.value for kv in status.values}


def reliable_qos(depth=10000):
    """
    Return a reliable, volatile, keep-last QoS of the given depth.

    Parameters
    ----------
    depth : int
        History depth.

    Returns
    -------
    rclpy.qos.QoSProfile
        The profile.

    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def plan_qos(depth=100):
    """
    Return the QoS of ``move_plan``: reliable, keep-last, transient local.

    A plan is published once per goal; with transient-local durability a subscriber that
    matches late (a monitor started just after the server, or restarted during a move) still
    gets the recent plans, instead of missing a move without a word.  Subscribers that ask for
    volatile durability (``ros2 topic echo``) are compatible and simply get no history.

    Parameters
    ----------
    depth : int
        History depth (also what a late joiner receives at most).

    Returns
    -------
    rclpy.qos.QoSProfile
        The profile.

    """
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)


class DiagnosticsPublisher:
    """
    Publish a node's status on ``/diagnostics`` (``DiagnosticArray``) every period.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    period_s : float
        Publishing period [s].
    status : callable
        ``status() -> (level, message, dict)`` giving the current health.
    hardware_id : str
        Reported hardware id.

    """

    def __init__(self, node, period_s, status, hardware_id=''):
        self.node = node
        self.status = status
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS, 10)
        self.timer = node.create_timer(period_s, self.publish)

    def set_period(self, period_s):
        """Change the publishing period [s]."""
        self.timer.cancel()
        self.node.destroy_timer(self.timer)
        self.timer = self.node.create_timer(period_s, self.publish)

    def publish(self):
        """Publish the current status now."""
        level, message, values = self.status()
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=level, name=self.node.get_fully_qualified_name(),
                                       message=message, hardware_id=self.hardware_id,
                                       values=key_values(values))]
        self.pub.publish(msg)


def _params_files(args):
    """Yield ``(path, document)`` of each readable YAML ``--params-file`` of ``args``."""
    import yaml
    for i, a in enumerate(args[:-1]):
        if a != '--params-file':
            continue
        try:
            with open(args[i + 1]) as f:
                yield args[i + 1], yaml.safe_load(f)
        except (OSError, yaml.YAMLError):
            continue  # rcl reports it


def params_file_problems(args):
    """
    Return what is wrong with the ``--params-file`` files of a command line, that rcl ignores.

    rcl reports a missing file or one that is not YAML, but silently skips a YAML file that is
    not a parameter file (no ``<node>: {ros__parameters: ...}`` mapping), so a node would start
    with its defaults while the user believes the file applied.

    Parameters
    ----------
    args : list of str
        The command line.

    Returns
    -------
    list of str
        One message per such file (empty when all are parameter files or cannot be read, which
        rcl reports itself).

    """
    problems = []
    for path, doc in _params_files(args):
        sections = doc.values() if isinstance(doc, dict) else []
        if not any(isinstance(v, dict) and 'ros__parameters' in v for v in sections):
            problems.append('params file %s is not a ROS 2 parameter file (expected '
                            '"<node name>:" mapping to "ros__parameters:")' % path)
    return problems


def run(node_class, args=None):
    """
    Run a node class the Jazzy way; the ``main()`` of every node.

    Parameters
    ----------
    node_class : callable
        Constructs the node (no arguments) after ``rclpy.init``.
    args : list of str, optional
        Command line (default ``sys.argv``).

    Returns
    -------
    int
        0 after a normal or signalled shutdown, 2 when the node could not start.

    """
    global _COMMAND_LINE
    _COMMAND_LINE = list(sys.argv if args is None else args)
    problems = params_file_problems(_COMMAND_LINE)
    if problems:
        print('error: cannot start: %s' % problems[0], file=sys.stderr)
        return 2
    try:
        return _run(node_class, args)
    except KeyboardInterrupt:
        # A second Ctrl-C that came before the clean-up below began to ignore it.
        return 0


#: Seconds a node may take to end after the first SIGINT or SIGTERM before it ends itself with
#: exit 1 and its threads' stacks on stderr (below launch's 5 s before it escalates).
SHUTDOWN_TIMEOUT_S = 4.0
#: Seconds the interpreter's exit may take from its at-exit handlers on (after the node's main
#: has returned and Python has joined the non-daemon threads): the handlers and the destruction
#: of the modules, where rclpy's objects are freed, before the process ends itself with exit 1
#: and its threads' stacks on stderr.
EXIT_TIMEOUT_S = 10.0


class ShutdownGuard:
    """
    End a node whose shutdown hangs, and say where it hung.

    rclpy handles SIGINT and SIGTERM by shutting the context down; if the main thread is then
    stuck (in the spin, in ``destroy_node``, in rcl's shutdown), neither signal can end the
    process and only SIGKILL does, leaving no word of where it was.  The guard learns of each
    signal that reaches Python's handler through :func:`signal.set_wakeup_fd` (written by the
    C-level handler, so it works while the main thread is blocked), and from the first one
    gives the shutdown ``timeout_s``: when that runs out it prints one line and every thread's
    Python stack (:mod:`faulthandler`) on stderr and exits 1.  A backstop in faulthandler's own
    thread does the same ``timeout_s`` + 2 s later should the main thread hold the GIL.
    :meth:`close` (the clean-up finished) stands it down, and registers an at-exit handler
    that leaves faulthandler's thread to end the process the same way should the rest of the
    interpreter's exit take longer than ``exit_timeout_s`` (a hang in an at-exit handler or in
    the destruction of the modules; not in the C++ destructors run after that). Twice in the
    suite's runs on a busy machine here a node hung for good after its last line (a monitor
    that had printed why it could not start, a servo_sim after SIGINT), where only SIGKILL
    ended it; where it hung is not known.

    Parameters
    ----------
    name : str
        The node's name, for the line.
    timeout_s : float
        Seconds from the first signal.
    exit_timeout_s : float
        Seconds from :meth:`close` to the end of the process.

    """

    def __init__(self, name, timeout_s=SHUTDOWN_TIMEOUT_S, exit_timeout_s=EXIT_TIMEOUT_S):
        self.name = name
        self.timeout_s = float(timeout_s)
        self.exit_timeout_s = float(exit_timeout_s)
        self._done = threading.Event()
        self._read, self._write = socket.socketpair()
        self._write.setblocking(False)
        self._previous = signal.set_wakeup_fd(self._write.fileno(), warn_on_full_buffer=False)
        self._thread = threading.Thread(target=self._watch, name='shutdown_guard', daemon=True)
        self._thread.start()

    def _watch(self):
        try:
            data = self._read.recv(1)
        except OSError:
            return
        if not data or self._done.is_set():
            return
        signum = data[0]
        faulthandler.dump_traceback_later(self.timeout_s + 2.0, exit=True)
        if self._done.wait(self.timeout_s):
            return
        sys.stderr.write('error: %s still not shut down %g s after %s; ending it (exit 1). '
                         'Where its threads were:\n'
                         % (self.name, self.timeout_s, signal.Signals(signum).name))
        sys.stderr.flush()
        faulthandler.dump_traceback(all_threads=True)
        sys.stderr.flush()
        os._exit(1)

    def close(self):
        """Stand the guard down: the clean-up finished (call from the main thread)."""
        self._done.set()
        signal.set_wakeup_fd(self._previous)
        self._write.close()
        self._thread.join(1.0)
        self._read.close()
        # After the join: a watcher that heard a signal just before _done was set has armed
        # its timer by now, and this cancels it too.
        faulthandler.cancel_dump_traceback_later()
        # Registered last, so it runs first of the at-exit handlers: after the caller's own
        # clean-up (bag_recorder closes its bag after run returns) and after Python joined the
        # non-daemon threads (a tuning the planner pool is finishing), neither of them cut.
        atexit.register(_exit_backstop, self.exit_timeout_s)


def _exit_backstop(timeout_s):
    """Have faulthandler end the process ``timeout_s`` from now, with the stacks (at exit)."""
    try:
        faulthandler.dump_traceback_later(timeout_s, exit=True)
    except (AttributeError, OSError, RuntimeError, ValueError):
        pass  # no usable stderr: leave the exit unguarded


def _sigint_sets_flag():
    """
    Make SIGINT and SIGTERM record themselves instead of acting at once; return the record.

    rclpy's own SIGINT handler shuts the context down from a thread of its own, which ends the
    spin; it also calls the Python handler it found at ``rclpy.init``.  Python's default one
    raises ``KeyboardInterrupt`` at whatever the main thread runs next, and when that is the
    Python construction of a message inside rclpy's C++ ``take_message``, pybind11 turns it
    into ``RuntimeError: Unable to convert call argument '0' to Python object``.  If rclpy's
    thread has not shut the context down yet (a busy machine), nothing tells that error from a
    real one, and the node exits 1 with a traceback.  Installed before ``rclpy.init``, this
    handler is the one rclpy calls: SIGINT then ends the node only through the context, as
    SIGTERM does, and no Python code is ever interrupted.  SIGTERM gets a Python handler too,
    so that rclpy's handler chains to Python's and :class:`ShutdownGuard` hears of it (until
    ``rclpy.init`` it also stops a SIGTERM from killing the node half set up; :func:`_run` ends
    it then).

    Returns
    -------
    list
        The signals received (a signal before rclpy's handler is installed is seen here only).

    """
    return record_signals()


def _run(node_class, args):
    """Init, construct, spin and clean up (see :func:`run`), under a :class:`ShutdownGuard`."""
    interrupted = _sigint_sets_flag()
    guard = ShutdownGuard(getattr(node_class, 'NODE_NAME', node_class.__name__))
    try:
        return _spin(node_class, args, interrupted)
    finally:
        guard.close()


def _spin(node_class, args, interrupted):
    """Init, construct, spin and clean up (see :func:`run`)."""
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: B902 - rcl reports bad arguments with several types
        print('error: cannot start: %s' % str(exc).strip().splitlines()[0], file=sys.stderr)
        return 2
    node = None
    if interrupted:  # during rclpy.init, before its handler could shut the context down
        _close(node)
        return 0
    try:
        # The executor exists before the node, so a signal at any point after rclpy.init only
        # shuts the context down; spin (or the node's constructor) then ends, and we exit 0.
        executor = SingleThreadedExecutor()
        node = node_class()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:
        if node is not None:
            raise
        if not rclpy.ok():
            return 0
        name = getattr(node_class, 'NODE_NAME', node_class.__name__)
        print('error: %s cannot start: %s' % (name, exc), file=sys.stderr)
        return 2
    except Exception:  # noqa: B902 - rcl raises RCLError when a signal shut the context down
        if rclpy.ok():
            raise
    finally:
        _close(node)
    return 0


def _close(node):
    """
    Destroy the node and shut rclpy down, deaf to a further SIGINT while doing so.

    Ctrl-C in the terminal of ``ros2 launch`` reaches the node twice: from the terminal, and
    once more from launch, which forwards it to every process it started.  The second one
    arrives while the node is being destroyed; it must not interrupt that (a traceback, an
    exit by the signal).  The process is ending, so SIGINT stays ignored.  SIGTERM is back to
    its default once rclpy is shut down; until then rclpy's handler only shuts the context down
    again, so a clean-up that hangs is ended by :class:`ShutdownGuard` (or SIGKILL).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        if node is not None:
            node.destroy_node()
        # rcl puts back the handlers it found at init (those of _sigint_sets_flag).
        rclpy.try_shutdown()
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def descriptor(p):
    """
    Build the ``rcl_interfaces/msg/ParameterDescriptor`` of a parameter.

    Parameters
    ----------
    p : Param
        The parameter.

    Returns
    -------
    rcl_interfaces.msg.ParameterDescriptor
        With type, description, read-only flag, range and choices (as a constraint text).

    """
    kinds = {'double': ParameterType.PARAMETER_DOUBLE,
             'integer': ParameterType.PARAMETER_INTEGER,
             'string': ParameterType.PARAMETER_STRING,
             'bool': ParameterType.PARAMETER_BOOL,
             'string_array': ParameterType.PARAMETER_STRING_ARRAY}
    d = ParameterDescriptor(name=p.name, type=kinds[p.kind], description=p.description,
                            read_only=p.read_only)
    if p.bounds is not None and p.kind == 'double':
        d.floating_point_range = [FloatingPointRange(from_value=float(p.bounds[0]),
                                                     to_value=float(p.bounds[1]), step=0.0)]
    elif p.bounds is not None and p.kind == 'integer':
        d.integer_range = [IntegerRange(from_value=int(p.bounds[0]), to_value=int(p.bounds[1]),
                                        step=1)]
    if p.choices is not None:
        d.additional_constraints = 'one of: ' + ', '.join(p.choices)
    return d


#: The command line of the node being run (set by :func:`run`; empty for nodes made in-process).
_COMMAND_LINE = []


def _flatten(prefix, tree):
    """Yield the dotted parameter names of a ``ros__parameters`` mapping (nested = dotted)."""
    for key, value in tree.items():
        name = '%s%s' % (prefix, key)
        if isinstance(value, dict):
            yield from _flatten(name + '.', value)
        else:
            yield name


def named_for(node_name, args):
    """
    Return the parameter names a command line gives for this node in particular.

    That is ``-p name:=value`` (or ``-p <node_name>:name:=value``) after ``--ros-args``, and
    the names in each ``--params-file`` section whose key names this node (``/**/<node_name>``,
    ``<node_name>``, ``/ns/<node_name>``).  A shared section (``/**``, ``/**/*``) is left out:
    one file given to several nodes (``ros2 launch``) holds settings of each of them.

    Parameters
    ----------
    node_name : str
        The node's name (after remapping).
    args : list of str
        The command line.

    Returns
    -------
    set of str
        Parameter names.

    """
    out = set()
    if '--ros-args' not in args:
        return out
    ros = args[args.index('--ros-args') + 1:]
    for flag, value in zip(ros, ros[1:]):
        if flag in ('-p', '--param') and ':=' in value:
            name = value.split(':=', 1)[0]
            owner, _, rest = name.rpartition(':')
            if not owner:
                out.add(name)
            elif owner == node_name:
                out.add(rest)
    for _, doc in _params_files(ros):
        for key, section in (doc.items() if isinstance(doc, dict) else ()):
            params = section.get('ros__parameters') if isinstance(section, dict) else None
            if isinstance(params, dict) and str(key).rstrip('/').split('/')[-1] == node_name:
                out.update(_flatten('', params))
    return out


def unknown_overrides(node, table, args=None):
    """
    Return one message per name given for this node that is not one of its parameters.

    rclpy keeps a value given for an undeclared name and never applies it, silently: a
    misspelled ``vmx`` or ``x.max_velocty`` in ``-p`` or in the node's section of a params
    file would leave the default (or the node-wide value) in force while the user believes it
    applied.  Names in a shared section are not judged (see :func:`named_for`).

    Parameters
    ----------
    node : rclpy.node.Node
        The node, after its parameters are declared.
    table : str
        Its name in the parameter table, for the message.
    args : list of str, optional
        Its command line (default: the one :func:`run` was given).

    Returns
    -------
    list of str
        ``'<name> is not a parameter of <table> (did you mean <close>?)'`` per unknown name.

    """
    import difflib
    given = named_for(node.get_name(), _COMMAND_LINE if args is None else args)
    known = sorted(node.get_parameters_by_prefix(''))
    out = []
    for name in sorted(given):
        if node.has_parameter(name):
            continue
        close = difflib.get_close_matches(name, known, n=1)
        out.append('%s is not a parameter of %s%s' % (
            name, table, ' (did you mean %s?)' % close[0] if close else ''))
    return out


class InvalidParameters(ValueError):
    """The parameters a node was started with are invalid (the message says which and why)."""


class NodeParameters:
    """
    Declared parameters of a running node, validated on every set.

    Parameters
    ----------
    node : rclpy.node.Node
        The node.
    table : str
        Its key in :data:`ascurve_ros.params.PARAMETERS`.
    on_change : callable, optional
        ``on_change(names)`` called after an accepted set, with the changed names.

    Attributes
    ----------
    values : dict
        Current value of every parameter (updated after each accepted set).

    Raises
    ------
    InvalidParameters
        When the start-up values (defaults plus overrides) break a range, choice or
        cross-check.

    """

    def __init__(self, node, table, on_change=None):
        self.node = node
        self.table = table
        self.on_change = on_change
        self.values = {}
        self._declare(params.specs(table))
        # With several joint_names, the <joint>.<setting> parameters, defaulting to the
        # node-wide values just declared.
        node_wide = params.validate(table, self.values)
        self.extra = params.joint_specs(table, self.values) if not node_wide else []
        self._declare(self.extra)
        errors = params.validate(table, self.values, extra=self.extra)
        if not node_wide:
            # Only once every parameter is declared (the <joint>.* ones need valid node-wide
            # values) can a name be known to be none of them.
            errors = unknown_overrides(node, table) + errors
        if errors:
            raise InvalidParameters('; '.join(errors))
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def _declare(self, specs):
        for p in specs:
            default = params.declared_default(p, self.values)
            try:
                param = self.node.declare_parameter(p.name, default, descriptor(p))
            except InvalidParameterValueException:
                # Out of the descriptor's range.  rclpy's text ends in the name after its own
                # (``... value: 500.0: vmax``); the start value, read without the range, is
                # judged by the check every later set gets (``vmax must be in [...], got``).
                loose = descriptor(p)
                loose.floating_point_range, loose.integer_range = [], []
                value = self.node.declare_parameter(p.name, default, loose).value
                raise InvalidParameters(p.check(value) or 'parameter %s: %r' % (p.name, value))
            except InvalidParameterTypeException:
                # The start value, read with any type, named with the type it needs.
                loose = ParameterDescriptor(name=p.name, dynamic_typing=True)
                value = self.node.declare_parameter(p.name, default, loose).value
                raise InvalidParameters(p.type_error(value))
            value = param.value
            self.values[p.name] = list(value) if p.kind == 'string_array' else value

    def __getitem__(self, name):
        return self.values[name]

    def _on_set(self, changes):
        proposed = dict(self.values)
        for p in changes:
            proposed[p.name] = p.value
        # A set to the value a parameter already has changes nothing (``ros2 param load`` of
        # the node's own dump): only the others count as changed.
        changed = [p.name for p in changes if p.value != self.values.get(p.name)]
        errors = params.validate(self.table, proposed, changed=changed, extra=self.extra)
        if errors:
            self.node.get_logger().warning('refused parameter change: ' + '; '.join(errors))
            return SetParametersResult(successful=False, reason='; '.join(errors))
        return SetParametersResult(successful=True)

    def _post_set(self, params):
        for p in params:
            self.values[p.name] = p.value
        names = [p.name for p in params]
        self.node.get_logger().info('parameters set: ' + ', '.join(
            '%s=%r' % (p.name, p.value) for p in params))
        if self.on_change is not None:
            self.on_change(names)
