"""
Rewrite the generated parts of README.md: the parameter tables, from ascurve_ros/params.py,
and the console examples of the ``ascurve`` command line, from its real output.

A console example is a block between ``<!-- cli:begin -->`` and ``<!-- cli:end -->`` whose
first line is ``$ ascurve ARGS``; the lines after it are what ``ascurve ARGS`` prints now.

Run: .venv/bin/python docs/update_readme.py   (test/test_readme.py checks they agree)
"""

import contextlib
import io
from pathlib import Path
import re
import shlex
import sys

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = '<!-- params:begin -->', '<!-- params:end -->'
CLI = re.compile(r'(<!-- cli:begin -->\n```console\n\$ ascurve ([^\n]*)\n)(.*?)'
                 r'(```\n<!-- cli:end -->)', flags=re.S)


def cli_output(args):
    """Return what ``ascurve ARGS`` prints (run in this process)."""
    from ascurve_ros.cli.main import main
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(shlex.split(args))
    if code != 0:
        raise RuntimeError('ascurve %s exited with %d' % (args, code))
    return out.getvalue()


def with_tables(readme_text):
    """Return the README text with the parameter tables regenerated."""
    from ascurve_ros.params import parameter_tables
    head, rest = readme_text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + '\n' + parameter_tables() + END + tail


def with_examples(readme_text):
    """Return the README text with the console examples regenerated."""
    return CLI.sub(lambda m: m.group(1) + cli_output(m.group(2)) + m.group(4), readme_text)


def rendered(readme_text):
    """Return the README text with the parameter tables and console examples regenerated."""
    return with_examples(with_tables(readme_text))


def main():
    """Rewrite README.md in place."""
    path = ROOT / 'README.md'
    path.write_text(rendered(path.read_text()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
