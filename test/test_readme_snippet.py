"""
The README's "Sending moves from your own node" snippet, run as a user would: its own process.

The code block is taken from README.md as it stands, started beside the three nodes (the
paper's set-up) in the test's ROS domain; it must log the plan and the report of its move and
end cleanly on Ctrl-C (SIGINT).  Its ``move_plan`` subscription is volatile: the snippet sends
its goal only once discovery has matched the server's plan and the monitor's report publishers.
"""

from pathlib import Path
import re
import sys

from ascurve_ros.cli.demo import monitor_hears_tips
from ascurve_ros.launching.processes import NodeProcess
from diagnostic_msgs.msg import DiagnosticArray
import pytest

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'config' / 'paper_setup.yaml'


def snippet():
    """Return the Python block that follows 'Sending moves from your own node:' in the README."""
    text = (ROOT / 'README.md').read_text()
    found = re.search(r'Sending moves from your own node:\n\n```python\n(.*?)```', text, re.S)
    assert found, 'the snippet is gone from README.md'
    return found.group(1)


@pytest.mark.ros
def test_the_readme_snippet_moves_the_stage_and_logs_its_report(launch, probe, ros_domain,
                                                                tmp_path):
    diagnostics = probe.subscribe(DiagnosticArray, '/diagnostics')
    for exe in ('profile_server', 'servo_sim', 'vibration_monitor'):
        launch(exe, params_file=CONFIG)
    # The stack is up (a user starts it first): the monitor hears the tip.
    probe.wait_until(lambda: monitor_hears_tips(diagnostics.messages), 30,
                     'the monitor to receive tip samples')
    script = tmp_path / 'my_cell.py'
    script.write_text(snippet())
    cell = NodeProcess([sys.executable, str(script)], ros_domain.domain_id,
                       tmp_path / 'my_cell.log')
    try:
        probe.wait_until(lambda: 'move 1: settled at' in cell.log() or not cell.running(), 60,
                         'the report of move 1 in the log of the snippet')
        assert cell.running(), cell.log()
    finally:
        code = cell.stop()  # SIGINT first, as Ctrl-C
    log = cell.log()
    assert code == 0 and 'Traceback' not in log, (code, log)
    assert re.search(r'\[my_cell\]: move 1: \S+ -> 0\.27 m, ', log), log  # its plan
    assert re.search(r'\[my_cell\]: move 1: settled at \d+\.\d+ s \(', log), log
