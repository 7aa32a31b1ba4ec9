"""
``sea_bag``: inspect and repair MCAP bags (no ROS graph needed).

::

    sea_bag info BAG [--json]        topics, types, counts, duration, QoS, completeness
    sea_bag recover IN OUT [--compression zstd|lz4|none] [--force]
                                     rewrite a truncated bag (e.g. after SIGKILL) as a
                                     complete one (summary, indexes, rosbag2 metadata)
"""
import argparse
import datetime
import errno
import json
import os

from sea_adrc_ros.bag.reader import BagReader, clock_kind, recover
from sea_adrc_ros.bag.writer import COMPRESSIONS, resolve_output
from sea_adrc_ros.core.errors import add_version_argument, help_line, run_cli, write_error

__all__ = ['build_parser', 'format_info', 'info_dict', 'main']


def info_dict(reader):
    """Summary of a :class:`~sea_adrc_ros.bag.reader.BagReader` as a JSON-able dict."""
    return {
        'path': reader.path,
        'size_bytes': os.path.getsize(reader.path),
        'complete': reader.complete,
        'profile': reader.header.profile if reader.header else '',
        'library': reader.header.library if reader.header else '',
        'ros_distro': str((reader.metadata or {}).get('ros_distro', '')),
        'messages': reader.message_count,
        'start_ns': reader.start_ns,
        'end_ns': reader.end_ns,
        'clock': clock_kind(reader.start_ns),
        'duration_s': reader.duration_ns / 1e9,
        'topics': [{'name': t.name, 'type': t.msg_type, 'count': t.count,
                    'encoding': t.message_encoding,
                    'type_hash': t.type_hash, 'offered_qos_profiles': t.offered_qos_profiles}
                   for t in reader.topics.values()],
    }


def _qos_short(profiles):
    if not profiles:
        return '-'
    return ', '.join(f"{p['reliability']}/{p['durability']}/{p['history']}:{p['depth']}"
                     for p in profiles)


def format_start(start_ns, messages=1, clock=None):
    """
    Return the start line's text: sim time in seconds, wall time as a UTC date.

    Parameters
    ----------
    start_ns : int
        First log time [ns].
    messages : int
        Message count (no messages: no start).
    clock : {'sim', 'wall'} or None
        Which clock stamped the bag (default: :func:`~sea_adrc_ros.bag.reader.clock_kind`).

    """
    if not messages:
        return '- (no messages)'
    seconds = '{}.{:09d}'.format(*divmod(int(start_ns), 10 ** 9))
    if (clock or clock_kind(start_ns)) == 'sim':
        return f'{seconds} s sim time'
    start = datetime.datetime.fromtimestamp(start_ns / 1e9, datetime.timezone.utc)
    return f'{start.isoformat()} ({seconds})'


def format_info(info):
    """Human-readable text of :func:`info_dict` (like ``ros2 bag info``)."""
    lines = [
        f"Files:             {info['path']}",
        f"Bag size:          {info['size_bytes'] / 1024:.1f} KiB",
        'Storage id:        mcap (profile {}, {})'.format(info['profile'] or '?',
                                                          info['ros_distro'] or 'no distro'),
        f"Complete:          {'yes' if info['complete'] else 'NO (truncated: sea_bag recover)'}",
        f"Duration:          {info['duration_s']:.9f} s",
        'Start:             ' + format_start(info['start_ns'], info['messages'],
                                             info.get('clock')),
        f"Messages:          {info['messages']}",
        'Topic information:',
    ]
    width = max((len(t['name']) for t in info['topics']), default=0)
    for t in info['topics']:
        kind = t['type'] or '(no schema)'
        if t.get('encoding', 'cdr') != 'cdr':
            kind += f" [{t['encoding']}]"
        lines.append(f"  {t['name']:<{width}}  {kind:<30} count {t['count']:>8}  "
                     f"QoS {_qos_short(t['offered_qos_profiles'])}")
    return '\n'.join(lines)


WRITE_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EIO, errno.EROFS)
"""The errors of writing a file that already opened (a full disk, a quota, an I/O error)."""


def _recover(args):
    """``recover`` the bag of ``args``; a failed write of the output names it (one line)."""
    existed = os.path.exists(resolve_output(args.output)[0])
    try:
        return recover(args.input, args.output, compression=args.compression,
                       overwrite=args.force)
    except OSError as error:
        if error.errno not in WRITE_ERRORS:
            raise
        raise write_error(args.output, error, 'output', existed) from None


def build_parser():
    """Return the argument parser of ``sea_bag``."""
    parser = argparse.ArgumentParser(prog='sea_bag', description=help_line(__doc__),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version_argument(parser)
    sub = parser.add_subparsers(dest='command', required=True)
    p_info = sub.add_parser('info', help='print topics, counts, duration and QoS')
    p_info.add_argument('bag', help='.mcap file or bag folder')
    p_info.add_argument('--json', action='store_true', help='print JSON')
    p_rec = sub.add_parser('recover', help='rewrite a truncated bag as a complete one')
    p_rec.add_argument('input', help='truncated .mcap (or bag folder)')
    p_rec.add_argument('output', help='output .mcap file or bag folder (never the input)')
    p_rec.add_argument('--compression', choices=sorted(COMPRESSIONS), default='zstd',
                       help='chunk compression of the output (default: zstd)')
    p_rec.add_argument('--force', action='store_true',
                       help='replace an existing output (written to a temporary file first, '
                       'renamed when complete)')
    return parser


def main(argv=None):
    """Entry point of ``sea_bag``; returns the exit code (1 and one line on bad input)."""
    args = build_parser().parse_args(argv)

    def body():
        if args.command == 'info':
            info = info_dict(BagReader(args.bag))
            print(json.dumps(info, indent=2) if args.json else format_info(info))
            return 0
        reader, writer = _recover(args)
        state = 'complete already' if reader.complete else 'truncated'
        print(f'{args.input} ({state}): {writer.message_count} messages on '
              f'{len(writer.topics)} topics -> {writer.path}')
        return 0

    return run_cli('sea_bag', body)


if __name__ == '__main__':
    raise SystemExit(main())
