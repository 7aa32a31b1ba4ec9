"""Draw docs/figures/nodes_topics.png: the nodes of sea_adrc_ros and the topics between them."""
import sys

import matplotlib
matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch  # noqa: E402

NODES = {   # name -> (x, y, label)
    'setpoint': (0.5, 4.0, 'setpoint_node\n(profile, /clock-synced)'),
    'controller': (4.0, 4.0, 'controller_node\n(core.SeaController,\ncore.SafetyMonitor)'),
    'plant': (7.5, 4.0, 'plant_node  |  your driver\n(core.SeaPlant, exact ZOH)'),
    'recorder': (4.0, 0.8, 'recorder_node\n(raw CDR -> MCAP)'),
    'tools': (7.5, 0.8, 'sea_report / sea_reeval\nsea_replay (bags)'),
}
W, H = 2.3, 0.9   # box size
EDGES = [   # (from point, to point, label, label position, bend)
    ((1.65, 4.0), (2.85, 4.0), 'setpoint\nFloat64 (reliable, latched)', (2.25, 3.25), 0.0),
    ((6.35, 4.25), (5.15, 4.25), 'motor/joint_state, load/joint_state\nJointState (best effort)',
     (5.75, 4.75), 0.0),
    ((5.15, 3.75), (6.35, 3.75), 'motor/torque_command\nJointState effort,\nstamp of the sample',
     (5.75, 3.05), 0.0),
    ((7.5, 4.5), (0.5, 4.5), '/clock (lockstep)', (4.0, 5.45), 0.18),
    ((4.0, 3.55), (4.0, 1.25), 'controller/estimates,\ncontroller/configuration,\n/diagnostics',
     (3.0, 2.4), 0.0),
    ((7.2, 3.55), (4.6, 1.25), 'plant/true_state,\nplant/configuration', (6.55, 2.4), 0.0),
    ((5.15, 0.8), (6.35, 0.8), 'bag.mcap', (5.75, 1.1), 0.0),
]


def main(path='docs/figures/nodes_topics.png'):
    """Draw the figure into ``path``."""
    fig, ax = plt.subplots(figsize=(11, 6))
    ax.set_xlim(-1.2, 9.4)
    ax.set_ylim(0.0, 5.6)
    ax.axis('off')
    for x, y, label in NODES.values():
        ax.add_patch(FancyBboxPatch((x - W / 2, y - H / 2), W, H,
                                    boxstyle='round,pad=0.05', fc='#e8f0fa', ec='#2b5b8a'))
        ax.text(x, y, label, ha='center', va='center', fontsize=8.5)
    for start, end, label, where, bend in EDGES:
        ax.add_patch(FancyArrowPatch(start, end, connectionstyle=f'arc3,rad={bend}',
                                     arrowstyle='-|>', mutation_scale=14, lw=1.2,
                                     color='#444'))
        ax.text(*where, label, ha='center', va='center', fontsize=7.5,
                bbox={'fc': 'white', 'ec': 'none', 'alpha': 0.9, 'pad': 1.0})
    ax.set_title('sea_adrc_ros: nodes and topics (relative names, remappable; SI units)')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f'wrote {path}')


if __name__ == '__main__':
    main(*sys.argv[1:])
