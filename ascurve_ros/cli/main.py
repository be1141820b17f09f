"""
The ``ascurve`` command line: dispatch of the commands, their errors and exit codes.

Every command prints a human-readable summary, or with ``--json`` one JSON document (infinite
numbers as the strings ``"inf"`` / ``"-inf"``, undefined ones as ``null``).  Bad arguments give
one line ``ascurve: error: ...`` on stderr and exit code 2.

Commands are listed in :data:`COMMANDS`.  To add one, append a :class:`Command` naming a module
and two functions in it: ``add(subparser)`` declares the arguments and ``run(args) -> int`` does
the work.  The design commands (:mod:`ascurve_ros.cli.design`) are always loaded; other
modules are imported only when their command is invoked, so a missing module costs nothing
until then and gives a one-line error (exit code 1) when it is used.
"""

import argparse
from collections import namedtuple
import importlib
import os
import re
import sys
import warnings

from ascurve_ros.core.validation import AscurveValueError

PROG = 'ascurve'
#: The module of the design commands, loaded for every invocation (``ascurve --help``).
DESIGN = 'ascurve_ros.cli.design'

#: One subcommand: ``module.add(subparser)`` declares its arguments, ``module.run(args)`` runs.
Command = namedtuple('Command', 'name help module add run')

COMMANDS = [
    Command('tune', 'tune beta and gamma for a natural frequency (crater, chasm, ...)',
            DESIGN, 'add_tune_arguments', 'run_tune'),
    Command('plan', 'plan a move: segment durations, peaks, distance case',
            DESIGN, 'add_plan_arguments', 'run_plan'),
    Command('residual', 'residual vibration amplitude a* of eq. (12)',
            DESIGN, 'add_residual_arguments', 'run_residual'),
    Command('sensitivity', 'insensitivity band and the sensitivity curve (Fig. 9)',
            DESIGN, 'add_sensitivity_arguments', 'run_sensitivity'),
    Command('map', 'a* contour map over the gamma-beta plane (Fig. 5)',
            DESIGN, 'add_map_arguments', 'run_map'),
    Command('demo', "the paper's experiment with the ROS 2 nodes as processes",
            'ascurve_ros.cli.demo', 'add_arguments', 'run'),
    Command('analyze', 'settling and residual vibration of the moves in a recorded bag',
            'ascurve_ros.cli.analyze', 'add_arguments', 'run'),
    Command('prepare', "compile the robust tuner's kernels (once per install, then cached)",
            'ascurve_ros.cli.prepare', 'add_arguments', 'run'),
]


class UsageError(Exception):
    """Raise for a command-line usage error (reported in one line, exit code 2)."""


class UnavailableCommand(Exception):
    """Raise when a command's module cannot be imported (reported in one line, exit code 1)."""


class _Parser(argparse.ArgumentParser):
    """
    An argument parser that raises :class:`UsageError` instead of printing usage text.

    Negative numbers in any float notation (``-1e-3``, ``-.5``, ``-inf``) are taken as values,
    not as options (argparse alone recognises only ``-1`` and ``-0.5``).
    """

    _NEGATIVE_NUMBER = re.compile(r'^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$',
                                  re.IGNORECASE)

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = self._NEGATIVE_NUMBER

    def error(self, message):
        """
        Raise the parse error as a :class:`UsageError`.

        Parameters
        ----------
        message : str
            The argparse message.

        """
        raise UsageError(message)


def _load(command):
    """Import a command's module and return its ``(add, run)`` functions."""
    try:
        module = importlib.import_module(command.module)
        return getattr(module, command.add), getattr(module, command.run)
    except (ImportError, AttributeError) as exc:
        raise UnavailableCommand('%s is not available (%s)' % (command.name, exc)) from None


def _selected(argv):
    """Return the command name ``argv`` invokes (its first non-option word), or None."""
    for word in argv:
        if not word.startswith('-'):
            return word
    return None


def build_parser(argv=()):
    """
    Build the argument parser; modules of other files load only for the invoked command.

    Parameters
    ----------
    argv : sequence of str
        The arguments that will be parsed (used to find the invoked command).

    Returns
    -------
    argparse.ArgumentParser
        The parser; each subcommand sets ``args.run``.

    Raises
    ------
    UnavailableCommand
        If the invoked command's module cannot be imported.

    """
    parser = _Parser(prog=PROG, allow_abbrev=False,
                     description='Vibration-free AS-curve motion profiles for lightly damped '
                     'systems (tuning, planning, robustness).')
    sub = parser.add_subparsers(dest='command', metavar='COMMAND')
    sub.required = True
    chosen = _selected(list(argv))
    for command in COMMANDS:
        p = sub.add_parser(command.name, help=command.help, description=command.help,
                           allow_abbrev=False)
        if command.module == DESIGN or command.name == chosen:
            add, run = _load(command)
            add(p)
            p.set_defaults(run=run)
    return parser


def main(argv=None):
    """
    Run the ``ascurve`` command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit code: 0 on success, 2 for bad arguments (including values so extreme that the
        arithmetic overflows), 1 for an unavailable command or a file that cannot be written.

    """
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        with warnings.catch_warnings():
            # A floating-point overflow or invalid value means the arguments are outside what
            # the numbers can represent: report it instead of printing inf or NaN results.
            warnings.simplefilter('error', RuntimeWarning)
            parser = build_parser(argv)
            args = parser.parse_args(argv)
            code = int(args.run(args) or 0)
            sys.stdout.flush()  # a closed pipe shows here, inside the handlers below
            return code
    except (UsageError, AscurveValueError) as exc:
        print('%s: error: %s' % (PROG, _one_line(exc)), file=sys.stderr)
        return 2
    except (OverflowError, RuntimeWarning) as exc:
        print('%s: error: arguments out of the representable range (%s)'
              % (PROG, _one_line(exc)), file=sys.stderr)
        return 2
    except BrokenPipeError:
        # The reader of our output went away (``ascurve analyze BAG | head``): stop quietly,
        # and point stdout at /dev/null so the interpreter's final flush does not fail again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except (UnavailableCommand, OSError) as exc:
        print('%s: error: %s' % (PROG, _one_line(exc)), file=sys.stderr)
        return 1


def _one_line(exc):
    """Return an exception's message on one line."""
    return ' '.join(str(exc).split())


if __name__ == '__main__':
    sys.exit(main())
