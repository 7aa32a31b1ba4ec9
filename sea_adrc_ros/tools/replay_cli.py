"""
``sea_replay``: play an MCAP bag onto its topics with the recorded timing.

::

    sea_replay BAG [--rate R] [--topics T ...] [--remap OLD:=NEW ...] [--start-offset S]
               [--loop] [--clock] [--qos-depth N] [--wait-for-subscribers S]
               [--ros-args ...]

A thin wrapper over :class:`sea_adrc_ros.nodes.replay_node.ReplayNode` (same parameters).
"""
import argparse

from sea_adrc_ros.core.errors import add_version_argument, help_line, InputError, run_cli
from sea_adrc_ros.core.settings import check_values, REPLAY_SETTINGS, SettingError

__all__ = ['build_parser', 'main']

# flag -> replay parameter (checked against the one table before ROS starts)
_FLAGS = {'rate': '--rate', 'start_offset': '--start-offset', 'qos_depth': '--qos-depth',
          'wait_for_subscribers': '--wait-for-subscribers'}


def build_parser():
    """Argument parser of ``sea_replay``."""
    parser = argparse.ArgumentParser(prog='sea_replay', description=help_line(__doc__))
    add_version_argument(parser)
    parser.add_argument('bag', help='.mcap file or bag folder')
    parser.add_argument('--rate', type=float, default=1.0,
                        help='speed factor, 0 < R <= 1000 (default 1)')
    parser.add_argument('--topics', nargs='+', default=[],
                        help='recorded topics to play (default: all)')
    parser.add_argument('--remap', nargs='+', default=[], metavar='OLD:=NEW',
                        help='publish recorded topic OLD on NEW')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='SEC',
                        help='skip this much of the bag [s], >= 0')
    parser.add_argument('--loop', action='store_true', help='repeat until interrupted')
    parser.add_argument('--clock', action='store_true',
                        help='publish /clock from the log times (for use_sim_time nodes)')
    parser.add_argument('--qos-depth', type=int, default=100,
                        help='keep-last depth of the replay publishers [messages] (default 100)')
    parser.add_argument('--wait-for-subscribers', type=float, default=0.0, metavar='SEC',
                        help='wait up to SEC for a subscriber on every topic first')
    return parser


def main(argv=None):
    """Entry point of ``sea_replay``: exit code 0, or 1 and one line on bad input."""
    import sys

    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args = []
    if '--ros-args' in argv:
        i = argv.index('--ros-args')
        argv, ros_args = argv[:i], argv[i:]
    args = build_parser().parse_args(argv)
    return run_cli('sea_replay', lambda: _play(args, ros_args))


def _play(args, ros_args):
    from rclpy.parameter import Parameter

    from sea_adrc_ros.bag.reader import BagReader
    from sea_adrc_ros.bag.schedule import parse_remaps
    from sea_adrc_ros.nodes.replay_node import play_main

    values = {name: getattr(args, name) for name in _FLAGS}
    try:
        check_values(REPLAY_SETTINGS, values)
    except SettingError as error:
        name = str(error).split(' ', 1)[0]
        raise InputError(f'{_FLAGS.get(name, name)}: {error}') from None
    try:
        parse_remaps(args.remap)
    except ValueError as error:
        raise InputError(f'--remap: {error}') from None
    BagReader(args.bag)   # a missing or unreadable bag is said here, before ROS starts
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
