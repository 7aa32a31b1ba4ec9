"""
``sea_report BAG... --out DIR``: paper-style figures and a metrics table from bags.

Bags are grouped by scenario: the folder a bag file sits in (``.../force_nominal/ladrc.mcap``;
a rosbag2 bag folder counts as the file, its parent is the group). Each group gets one PNG
with every controller on shared axes (tracking, control signal, load disturbance against its
estimate), and ``report.md`` / ``metrics.json`` hold the metrics of every bag.
"""
import argparse
import json
import math
import os
from pathlib import Path
import sys

import numpy as np

from sea_adrc_ros.core.metrics import format_metric, METRIC_LABELS
from sea_adrc_ros.tools.analysis import load_recorded_run
from sea_adrc_ros.tools.plotting import plot_runs

__all__ = ['make_report', 'main']


def _group_and_label(path: Path):
    path = Path(path)
    if path.is_dir():                                  # rosbag2 bag folder
        return path.parent.name or 'bags', path.name
    if (path.parent / 'metadata.yaml').exists():      # file inside a bag folder
        return path.parent.parent.name or 'bags', path.parent.name
    return path.parent.name or 'bags', path.stem


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def make_report(bags, out_dir, mode=None, progress=print):
    """
    Write figures, ``report.md`` and ``metrics.json`` for ``bags`` into ``out_dir``.

    Returns
    -------
    dict
        ``{group: {label: metrics}}`` as written to ``metrics.json``.

    """
    out_dir = Path(out_dir)
    (out_dir / 'figures').mkdir(parents=True, exist_ok=True)
    groups = {}
    for bag in bags:
        group, label = _group_and_label(bag)
        run = load_recorded_run(bag)
        if mode:
            run.mode = mode
        groups.setdefault(group, []).append((label, run))
    results = {}
    lines = ['# SEA ADRC report', '',
             'Metrics of the controlled quantity (spring torque [N m] in force mode, load angle '
             '[rad] in position mode) against the setpoint; effort and dτ are motor torque '
             '[N m]. Overshoot and settling (2 % band) follow the largest setpoint step and end '
             'at the next load step; "dist peak" is the largest error after that load step.', '']
    for group, runs in groups.items():
        rows = []
        # the label is the recorded controller's (its configuration); the file name only
        # where the bag does not say, or to tell apart two bags of one variant
        recorded = [r.variant if r.configuration.get('described_by') == 'recorded' else ''
                    for _, r in runs]
        for i, (label, run) in enumerate(runs):
            variant = recorded[i]
            if variant:
                label = variant if recorded.count(variant) == 1 else f'{variant} ({label})'
            run.label = label
            metrics = dict(run.compute_metrics())
            metrics['steps'] = run.steps
            metrics['commands_missing'] = int(np.sum(~np.isfinite(run.columns['tau_m'])))
            rows.append((label, metrics))
        figure = out_dir / 'figures' / f'{group}.png'
        plot_runs([run for _, run in runs], figure, title=f'{group} (ROS run, recorded)')
        results[group] = {label: {k: _clean(v) for k, v in m.items()} for label, m in rows}
        lines += [f'## {group}', '', f'![{group}](figures/{figure.name})', '',
                  '| controller | ' + ' | '.join(lbl for _, lbl in METRIC_LABELS) + ' |',
                  '|---|' + '---|' * len(METRIC_LABELS)]
        for label, metrics in rows:
            cells = [format_metric(metrics.get(key)) for key, _ in METRIC_LABELS]
            lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
        lines.append('')
        if progress:
            progress(f'report: {group}: {len(runs)} bag(s) -> {figure}')
    (out_dir / 'report.md').write_text('\n'.join(lines) + '\n')
    (out_dir / 'metrics.json').write_text(json.dumps(results, indent=2, sort_keys=True) + '\n')
    return results


def main(argv=None):
    """Console entry point of ``sea_report``."""
    parser = argparse.ArgumentParser(prog='sea_report', description=__doc__.strip().split('\n')[0])
    parser.add_argument('bags', nargs='+', help='MCAP files or bag folders')
    parser.add_argument('--out', required=True, help='output folder')
    parser.add_argument('--mode', choices=('force', 'position'), default=None,
                        help='override the mode read from the bag (diagnostics or path)')
    args = parser.parse_args(argv)
    missing = [b for b in args.bags if not os.path.exists(b)]
    if missing:
        print(f'sea_report: error: no such bag: {missing[0]}', file=sys.stderr)
        return 2
    try:
        make_report([Path(b) for b in args.bags], args.out, mode=args.mode,
                    progress=lambda line: print(line, file=sys.stderr))
    except ValueError as error:
        print(f'sea_report: error: {error}', file=sys.stderr)
        return 2
    print(Path(args.out).resolve() / 'report.md')
    return 0


if __name__ == '__main__':
    sys.exit(main())
