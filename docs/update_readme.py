"""
Rewrite the generated parts of README.md: the parameter tables, from ascurve_ros/params.py.

Run: .venv/bin/python docs/update_readme.py   (test/test_readme.py checks they agree)
"""

from pathlib import Path
import sys

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = '<!-- params:begin -->', '<!-- params:end -->'


def rendered(readme_text):
    """Return the README text with the parameter tables regenerated."""
    from ascurve_ros.params import parameter_tables
    head, rest = readme_text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return head + BEGIN + '\n' + parameter_tables() + END + tail


def main():
    """Rewrite README.md in place."""
    path = ROOT / 'README.md'
    path.write_text(rendered(path.read_text()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
