"""
``sea_replay``: play an MCAP bag onto its topics with the recorded timing.

::

    sea_replay BAG [--rate R] [--topics T ...] [--remap OLD:=NEW ...] [--start-offset S]
               [--loop] [--clock] [--qos-depth N] [--wait-for-subscribers S]
               [--ros-args ...]

A thin wrapper over :class:`sea_adrc_ros.nodes.replay_node.ReplayNode` (same parameters).
"""
import argparse

__all__ = ['build_parser', 'main']


def build_parser():
    """Argument parser of ``sea_replay``."""
    parser = argparse.ArgumentParser(prog='sea_replay', description=__doc__.strip().split('\n')[0])
    parser.add_argument('bag', help='.mcap file or bag folder')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (default 1)')
    parser.add_argument('--topics', nargs='+', default=[], help='recorded topics to play')
    parser.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW',
                        help='publish recorded topic OLD on NEW')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='SEC',
                        help='skip this much of the bag [s]')
    parser.add_argument('--loop', action='store_true', help='repeat until interrupted')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the log times (for use_sim_time nodes)')
    parser.add_argument('--qos-depth', type=int, default=100, help='publisher depth')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SEC',
                        help='wait up to SEC for a subscriber on every topic first')
    return parser


def main(argv=None):
    """Entry point of ``sea_replay``."""
    import sys

    from rclpy.parameter import Parameter

    from sea_adrc_ros.nodes.replay_node import play_main

    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    args = build_parser().parse_args(argv)
    overrides = [Parameter('bag', value=args.bag), Parameter('rate', value=args.rate),
                 Parameter('topics', value=args.topics or ['']),
                 Parameter('remap', value=args.remap or ['']),
                 Parameter('start_offset', value=args.start_offset),
                 Parameter('loop', value=args.loop), Parameter('publish_clock', value=args.clock),
                 Parameter('qos_depth', value=args.qos_depth),
                 Parameter('wait_for_subscribers', value=args.wait_for_subscribers)]
    return play_main(['sea_replay'] + ros_args, overrides,
                     report=lambda stats: print(f'sea_replay: {stats}'))


if __name__ == '__main__':
    raise SystemExit(main())
