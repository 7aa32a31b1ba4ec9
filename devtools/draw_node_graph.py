"""
Draw docs/figures/nodes_topics.png: the nodes of sea_adrc_ros and the topics between them.

One controller node and one plant node serve K >= 1 actuators; what differs between one
actuator and K is the topic binding (``SingleTopics`` when ``actuators`` is empty, the K = 1
case; ``ArrayTopics`` for ``actuators: [hip, knee, ...]``), so each edge between the nodes
names both bindings' topics. Usage (from the repository root):
``.venv/bin/python devtools/draw_node_graph.py [OUT.png]``.
"""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

SINGLE = '#1f5f9e'   # text colour of the single-actuator binding (K = 1)
ARRAY = '#a4501b'    # text colour of the K-actuator binding

NODES = {   # name -> (centre x, centre y, width, height, title, body)
    'setpoint': (1.55, 5.6, 2.5, 1.5, 'setpoint_node',
                 'a time profile per actuator,\nanswers /clock (lockstep)'),
    'controller': (7.0, 5.6, 3.6, 1.5, 'controller_node  (ControllerNode)',
                   'one lifecycle node, K >= 1 actuators:\ncore.ControllerBank, SafetyMonitor '
                   'each\nbinding: SingleTopics | ArrayTopics'),
    'plant': (12.6, 5.6, 3.4, 1.5, 'plant_node  (PlantNode)  |  your driver',
              'one node, K >= 1 SEAs:\ncore.SeaPlantBank, exact ZOH\nbinding: SingleTopics | '
              'ArrayTopics'),
    'recorder': (7.0, 1.2, 3.6, 1.1, 'recorder_node',
                 'every topic of the run,\nraw CDR -> MCAP (rosbag2 layout)'),
    'tools': (2.0, 1.2, 3.2, 1.1, 'sea_report / sea_reeval / sea_replay',
              'tools.bag_records: bag -> RunRecord'),
}

ARROWS = [   # (from point, to point, connection style)
    ((2.8, 5.6), (5.2, 5.6), 'arc3,rad=0'),                 # setpoint -> controller
    ((10.9, 5.95), (8.8, 5.95), 'arc3,rad=0'),              # plant -> controller: samples
    ((8.8, 5.25), (10.9, 5.25), 'arc3,rad=0'),              # controller -> plant: commands
    ((12.6, 6.35), (1.55, 6.35), 'arc3,rad=0.38'),          # /clock over the top
    ((7.0, 7.35), (7.0, 6.4), 'arc3,rad=0'),                # emergency_stop -> controller
    ((7.0, 4.8), (7.0, 1.8), 'arc3,rad=0'),                 # controller -> recorder
    ((12.6, 4.8), (8.85, 1.35), 'angle,angleA=-90,angleB=0,rad=0'),  # plant -> recorder
    ((5.2, 1.2), (3.65, 1.2), 'arc3,rad=0'),                # recorder -> tools (the bag)
]

LABELS = [   # (x, y, [(text, colour), ...]): lines stacked downwards from y
    (4.0, 4.6, [('single: setpoint  Float64', SINGLE),
                ('K: setpoints  Float64MultiArray', ARRAY),
                ('reliable, latched', '#333')]),
    (9.85, 7.3, [('single: motor/joint_state,', SINGLE),
                 ('   load/joint_state', SINGLE),
                 ('K: joint_states', ARRAY),
                 ('JointState, best effort', '#333')]),
    (9.85, 4.6, [('single: motor/torque_command', SINGLE),
                 ('   (JointState effort)', SINGLE),
                 ('K: torque_commands (JointState),', ARRAY),
                 ('   effort_commands (array)', ARRAY),
                 ('reliable; stamp of the sample', '#333')]),
    (7.0, 8.45, [('/clock (lockstep: the plant owns time)', '#333')]),
    (5.6, 7.0, [('emergency_stop', '#333'), ('Bool, latched', '#333')]),
    (5.7, 3.5, [('controller/estimates,', '#333'),
                ('controller/configuration,', '#333'),
                ('/diagnostics', '#333')]),
    (11.55, 2.9, [('plant/true_state,', '#333'),
                  ('plant/configuration,', '#333'),
                  ('/diagnostics', '#333')]),
    (4.42, 1.5, [('bag.mcap', '#333')]),
]
LINE = 0.24   # [data units] height of one label line


def _box(ax, x, y, w, h, title, body):
    ax.add_patch(FancyBboxPatch((x - w / 2, y - h / 2), w, h, boxstyle='round,pad=0.05',
                                fc='#e8f0fa', ec='#2b5b8a'))
    ax.text(x, y + h / 2 - 0.22, title, ha='center', va='center', fontsize=9,
            fontweight='bold')
    ax.text(x, y - 0.12, body, ha='center', va='center', fontsize=8, linespacing=1.3)


def _label(ax, x, y, lines):
    width = max(len(text) for text, _ in lines) * 0.085 + 0.15
    ax.add_patch(plt.Rectangle((x - width / 2, y - LINE * (len(lines) - 0.5)), width,
                               LINE * len(lines), fc='white', ec='none', alpha=0.92,
                               zorder=2))
    for i, (text, colour) in enumerate(lines):
        ax.text(x, y - i * LINE, text, ha='center', va='center', fontsize=7.5, color=colour,
                zorder=3)


def main(path='docs/figures/nodes_topics.png'):
    """Draw the figure into ``path``."""
    fig, ax = plt.subplots(figsize=(13, 7.2))
    ax.set_xlim(0.0, 14.5)
    ax.set_ylim(0.3, 9.0)
    ax.axis('off')
    for x, y, w, h, title, body in NODES.values():
        _box(ax, x, y, w, h, title, body)
    for start, end, style in ARROWS:
        ax.add_patch(FancyArrowPatch(start, end, connectionstyle=style,
                                     arrowstyle='-|>', mutation_scale=14, lw=1.2,
                                     color='#444', zorder=1))
    for x, y, lines in LABELS:
        _label(ax, x, y, lines)
    ax.text(9.3, 0.95, 'single: the K = 1 binding (actuators empty),', color=SINGLE,
            fontsize=8)
    ax.text(9.3, 0.7, '    the single-actuator contract', color=SINGLE, fontsize=8)
    ax.text(9.3, 0.45, 'K: actuators [hip, knee, ...], array topics', color=ARRAY,
            fontsize=8)
    ax.set_title('sea_adrc_ros: one controller node and one plant node for K >= 1 actuators '
                 '(relative names, remappable; SI units)', fontsize=10.5)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f'wrote {path}')


if __name__ == '__main__':
    main(*sys.argv[1:])
