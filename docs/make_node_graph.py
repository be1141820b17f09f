"""
Draw the node graph of ascurve_ros (docs/img/node_graph.png).

Run: .venv/bin/python docs/make_node_graph.py
"""

from pathlib import Path

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

OUT = Path(__file__).resolve().parent / 'img' / 'node_graph.png'

NODES = {
    'goal': (0.3, 3.0, 'your node\n(or ascurve demo)'),
    'server': (4.7, 3.0, 'profile_server\nplan + tune, 333 Hz'),
    'servo': (9.1, 3.0, 'servo_sim\nstage + flexible beam'),
    'monitor': (9.1, 0.6, 'vibration_monitor\nsettling, residual, fn'),
    'user': (4.7, 0.6, 'your node / bag_recorder\n/ ros2 bag record'),
}
EDGES = [
    ('goal', 'server', 'move_goal\nstd_msgs/Float64', 0.0),
    ('server', 'servo', 'setpoint\ntrajectory_msgs/JointTrajectory', 0.0),
    ('servo', 'monitor', 'tip_accel_batch\ntrajectory_msgs/JointTrajectory', 0.0),
    ('server', 'monitor', 'move_plan\ndiagnostic_msgs/DiagnosticStatus', -0.15),
    ('monitor', 'user', 'vibration_report\ndiagnostic_msgs/DiagnosticStatus', 0.0),
]


def main():
    """Render the figure."""
    fig, ax = plt.subplots(figsize=(11, 4.6))
    ax.set_xlim(-1.1, 10.5)
    ax.set_ylim(-0.5, 4.0)
    ax.axis('off')
    for x, y, text in NODES.values():
        ax.add_patch(FancyBboxPatch((x - 1.25, y - 0.45), 2.5, 0.9,
                                    boxstyle='round,pad=0.05', fc='#e8f0fb', ec='#2b5797'))
        ax.text(x, y, text, ha='center', va='center', fontsize=9.5)
    for a, b, label, rad in EDGES:
        (xa, ya, _), (xb, yb, _) = NODES[a], NODES[b]
        start = (xa + 1.3, ya) if ya == yb and xb > xa else (xa, ya - 0.5)
        end = (xb - 1.3, yb) if ya == yb and xb > xa else (xb, yb + 0.5)
        if ya == yb and xb < xa:
            start, end = (xa - 1.3, ya), (xb + 1.3, yb)
        if a == 'server' and b == 'monitor':
            start, end = (xa + 0.6, ya - 0.5), (xb - 0.8, yb + 0.5)
        ax.add_patch(FancyArrowPatch(start, end, arrowstyle='-|>', mutation_scale=14,
                                     connectionstyle='arc3,rad=%g' % rad, color='#333'))
        mx, my = (start[0] + end[0]) / 2, (start[1] + end[1]) / 2
        if a == 'server' and b == 'monitor':
            mx, my = mx - 0.9, my + 0.1
        ax.text(mx, my + (0.42 if ya == yb else 0.0), label, ha='center', va='center',
                fontsize=8, family='monospace',
                bbox={'fc': 'white', 'ec': 'none', 'alpha': 0.85, 'pad': 1})
    ax.text(9.1, 3.75, 'also: joint_states (sensor_msgs/JointState),\ntip_accel (sensor_msgs/Imu, '
            'when subscribed)', ha='center', fontsize=8, family='monospace')
    ax.text(4.7, 3.75, 'all nodes: /diagnostics (DiagnosticArray)', ha='center', fontsize=8,
            family='monospace')
    fig.tight_layout()
    OUT.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(OUT, dpi=110)
    print(OUT)


if __name__ == '__main__':
    main()
