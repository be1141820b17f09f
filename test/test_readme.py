"""The README's generated parts agree with the code they describe."""

import importlib.util
from pathlib import Path
import re

ROOT = Path(__file__).resolve().parents[1]


def _updater():
    spec = importlib.util.spec_from_file_location('update_readme', ROOT / 'docs/update_readme.py')
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_parameter_tables_match_params_module():
    text = (ROOT / 'README.md').read_text()
    assert _updater().with_tables(text) == text, 'run: .venv/bin/python docs/update_readme.py'


def _timeless(text):
    # The one figure of a console example that changes from run to run.
    return re.sub(r'^(tuning time +)\S+ ms', r'\1(time) ms', text, flags=re.M)


def test_console_examples_are_the_cli_output():
    text = (ROOT / 'README.md').read_text()
    examples = re.findall(r'<!-- cli:begin -->\n```console\n\$ ascurve tune ', text)
    assert len(examples) >= 2
    assert _timeless(_updater().with_examples(text)) == _timeless(text), \
        'run: .venv/bin/python docs/update_readme.py'


def test_first_two_commands_are_demo_and_test_and_ci_runs_the_test_one():
    text = (ROOT / 'README.md').read_text()
    commands = re.findall(r'^(\./scripts/\S+)', text, flags=re.M)
    assert commands[:2] == ['./scripts/demo', './scripts/test']
    assert './scripts/test' in (ROOT / '.ci/run').read_text()


def test_every_image_the_readme_shows_exists():
    text = (ROOT / 'README.md').read_text()
    images = re.findall(r'!\[[^\]]*\]\(([^)]+)\)', text)
    assert images
    for rel in images:
        assert (ROOT / rel).is_file(), rel
