"""
The ``ascurve`` console script: a Ctrl-C ends any command with one line and exit code 130.

The command line imports numpy (and scipy for the commands that need it; a second or more on
a busy machine) and some commands compute for seconds; Python's default handler turned a
Ctrl-C there into a ``KeyboardInterrupt`` traceback.  This entry point imports
:mod:`ascurve_ros.cli.main` only inside its handler, so a Ctrl-C during those imports is
caught too, and reports ``ascurve: interrupted`` with the shell's code for SIGINT (128 + 2).
"""

import sys

#: Exit code of a command interrupted by Ctrl-C (128 + SIGINT).
INTERRUPTED = 130


def main():
    """Run :func:`ascurve_ros.cli.main.main`; on Ctrl-C print one line and return 130."""
    try:
        from ascurve_ros.cli.main import main as run
        return run()
    except KeyboardInterrupt:
        print('ascurve: interrupted', file=sys.stderr)
        return INTERRUPTED


if __name__ == '__main__':  # python -m ascurve_ros.cli.entry, as the console script
    sys.exit(main())
