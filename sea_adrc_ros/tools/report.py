"""
``sea_report BAG... --out DIR``: paper-style figures and a metrics table from bags.

Bags are grouped by the folder a bag file sits in (``.../force_nominal/ladrc.mcap``; a rosbag2
bag folder counts as the file, its parent is the group), and within a folder by clock and
mode: bags stamped on sim time and on a wall clock never share a time axis. Each group gets
one PNG with every controller on shared axes (tracking, control signal, load disturbance
against its estimate), and ``report.md`` / ``metrics.json`` hold the metrics of every bag.
Each group also gets a frequency-domain section: the predicted loop of every recorded
controller (:mod:`sea_adrc_ros.core.lti`: margins, bandwidth, rejection, noise, robustness)
as a table, a Bode figure and ``frequency_domain.json``.

How the bags are read (docs/reports.md): time from each bag's first sample, labels from the
recorded configuration (else the bag's topics, never the file name), divergence judged after
the start transient (:func:`~sea_adrc_ros.tools.analysis.divergence_time`).

A bag of the K-form nodes (:func:`~sea_adrc_ros.tools.bag_records.is_multi_actuator_bag`) gets
its own report in a subfolder (:func:`multi_bag_folder`) with one panel group per actuator
(:func:`write_actuator_report`), linked from ``report.md``; ``--mode`` applies to single bags
only (each actuator's mode is its recorded one).
"""
import argparse
import dataclasses
from datetime import datetime, timezone
import json
import math
import os
from pathlib import Path
import sys

import numpy as np

from sea_adrc_ros.core import lti
from sea_adrc_ros.core.errors import add_version_argument, InputError, run_cli, write_text
from sea_adrc_ros.core.metrics import format_metric, METRIC_LABELS, METRIC_UNITS
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.record import CONTROL_NOISE_METRIC
from sea_adrc_ros.tools.analysis import CLOCK, run_metrics, TIME_ORIGIN, WALL_CLOCK
from sea_adrc_ros.tools.analyze import result_table
from sea_adrc_ros.tools.bag_records import is_multi_actuator_bag, load_multi_bag, load_recorded_run
from sea_adrc_ros.tools.plotting import plot_bode, plot_runs

__all__ = ['make_report', 'main', 'build_parser', 'check_output_folder', 'DESCRIPTION',
           'write_actuator_report', 'metrics_table', 'multi_bag_folder']

DESCRIPTION = ('Write paper-style figures and a metrics table (report.md, metrics.json) '
               'from recorded bags.')
"""The one-line description of ``sea_report --help`` (plain text, no reST)."""


REPORT_LABELS = tuple(METRIC_LABELS) + tuple(
    (key, label) for key, label in ((CONTROL_NOISE_METRIC, 'u noise RMS'),)
    if key not in dict(METRIC_LABELS))
"""The report's columns: the metrics tools print, then the control noise RMS(u - u_clean)."""

REPORT_UNITS = dict({CONTROL_NOISE_METRIC: 'N m'}, **METRIC_UNITS)
"""Units of :data:`REPORT_LABELS`' keys."""


def _folder(path: Path) -> str:
    """Return the group a bag belongs to: the folder its file (or bag folder) sits in."""
    path = Path(path)
    if path.is_dir():                                  # rosbag2 bag folder
        return path.parent.name or 'bags'
    if (path.parent / 'metadata.yaml').exists():      # file inside a bag folder
        return path.parent.parent.name or 'bags'
    return path.parent.name or 'bags'


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def check_output_folder(path, flag='--out'):
    """
    Check, before any work, that ``path`` can be the output folder.

    Raises
    ------
    InputError
        If ``path`` (or the nearest of its parents that exists) is not a folder, or that
        folder is not writable; the message names ``flag`` and the path.

    """
    path = os.path.abspath(os.fspath(path))
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f'{flag} {path}: exists and is not a folder')
    existing = path
    while not os.path.exists(existing):
        existing = os.path.dirname(existing)
    if not os.path.isdir(existing):
        raise InputError(f'{flag} {path}: {existing} is not a folder')
    if not os.access(existing, os.W_OK | os.X_OK):
        raise InputError(f'{flag} {path}: {existing} is not writable')


def _recorded_settings(run) -> dict:
    """Return the run's first recorded controller configuration ({} if none)."""
    recorded = run.configuration.get('controller') or [{}]
    return recorded[0]


def _labels(runs):
    """
    Return one distinct label per run of a group.

    The run's own label (its recorded variant, else the variant its topics name); runs that
    share it are told apart by the recorded settings that differ between them, else numbered
    in the order given (``ladrc #1``, ``ladrc #2``). Never by file or folder name.
    """
    labels = [r.label for r in runs]
    for label in sorted(set(labels)):
        same = [i for i, other in enumerate(labels) if other == label]
        if len(same) < 2:
            continue
        settings = [_recorded_settings(runs[i]) for i in same]
        differ = sorted(k for k in set().union(*settings)
                        if len({json.dumps(s.get(k), sort_keys=True) for s in settings}) > 1)
        details = [', '.join(f'{k}={s.get(k)}' for k in differ[:2]) for s in settings]
        if not differ or len(set(details)) < len(details):
            details = [f'#{n}' for n in range(1, len(same) + 1)]
        for i, detail in zip(same, details):
            labels[i] = f'{label} ({detail})' if not detail.startswith('#') \
                else f'{label} {detail}'
    return labels


def _groups(loaded):
    """
    Split ``[(folder, run)]`` into figures: ``{name: [runs]}`` by folder, clock and mode.

    A folder whose bags all share one clock and one mode is one group named after it; else
    each clock (and mode) gets its own group, ``folder (wall clock)``.
    """
    by_folder = {}
    for folder, run in loaded:
        by_folder.setdefault(folder, []).append(run)
    groups = {}
    for folder, runs in by_folder.items():
        clocks = {r.configuration.get(CLOCK) for r in runs}
        modes = {r.mode for r in runs}
        for run in runs:
            parts = ([run.configuration.get(CLOCK)] if len(clocks) > 1 else []) + \
                ([run.mode] if len(modes) > 1 else [])
            name = f'{folder} ({", ".join(parts)})' if parts else folder
            groups.setdefault(name, []).append(run)
    return groups


def _file_name(group: str) -> str:
    """Return a figure file name for a group name (``a (wall clock)`` -> ``a_wall_clock``)."""
    stem = ''.join(ch if ch.isalnum() or ch in '-_.' else '_' for ch in group)
    return '_'.join(part for part in stem.split('_') if part) + '.png'


def _column_title(key, label, mode):
    """Return a table column title with its unit, e.g. ``RMS err [N m]``."""
    unit = REPORT_UNITS.get(key, '')
    if unit == 'N m | rad':
        unit = 'N m' if mode == 'force' else 'rad'
    if unit and label.endswith(' ' + unit):
        label = label[:-len(unit) - 1]
    return f'{label} [{unit}]' if unit else label


def _time_axis(runs) -> str:
    """Describe the group's time axis: clock and the first sample of each bag."""
    clock = runs[0].configuration.get(CLOCK)
    origins = [r.configuration.get(TIME_ORIGIN, 0) / 1e9 for r in runs]
    if clock == WALL_CLOCK:
        first = min(origins)
        when = datetime.fromtimestamp(first, timezone.utc).isoformat(timespec='milliseconds')
        return ("Time axis: seconds since each bag's first sample, wall clock (first "
                f'sample {when.replace("+00:00", "Z")}).')
    return (f"Time axis: seconds since each bag's first sample, {clock} (first sample at "
            + ', '.join(f'{o:.3f} s' for o in origins) + ').')


def _recorded_plant(run):
    """Return ``(plant, noise_std_deg, load_frequency)`` of the bag's plant configuration."""
    config = run.configuration.get('controller_config')
    plants = run.configuration.get('plant') or []
    recorded = plants[0] if plants and isinstance(plants[0], dict) else {}
    values = {n: recorded['sea.' + n] for n in SEA_FIELDS if 'sea.' + n in recorded}
    try:
        plant = SeaParameters.from_mapping(values, base=config.model) if values \
            else config.model
        noise = tuple(float(v) for v in recorded.get('noise_std_deg', (0.0, 0.0)))
        frequency = lti.profile_load_frequency(recorded.get('load_torque'))
    except (TypeError, ValueError):
        return config.model, (0.0, 0.0), 0.0
    return plant, noise if len(noise) == 2 else (0.0, 0.0), frequency


def frequency_domain(group, labels, runs, figure):
    """
    Return ``(markdown lines, {label: analysis})``: the group's predicted loops.

    Each run with a recorded controller configuration is analysed (:func:`~sea_adrc_ros.
    core.lti.analyze`) with the recorded plant (its ``sea.*`` parameters, else the
    controller's model), measurement noise and load frequency; the Bode plots of their
    loops go to ``figure``. Runs without a configuration are named as skipped.
    """
    results, curves, skipped = {}, {}, []
    for label, run in zip(labels, runs):
        config = run.configuration.get('controller_config')
        if config is None:
            skipped.append(label)
            continue
        plant, noise, frequency = _recorded_plant(run)
        try:
            results[label] = lti.analyze(config, plant, noise, frequency)
            curves[label] = lti.frequency_responses(config, plant)
        except ValueError as error:                  # a design the core refuses
            results[label] = {'design_error': ' '.join(str(error).split())}
    lines = [f'### {group}: frequency domain (predicted)', '']
    if results:
        lines += ['The discrete closed loop of the exact-ZOH plant and each recorded '
                  'controller, limits off (docs/analysis.md): margins with the loop broken '
                  'at the motor torque, noise RMS from the recorded measurement noise, the '
                  'stable controller-model/plant ratios of I_L and k.', '',
                  result_table(results), '']
    if curves:
        plot_bode(curves, figure, title=f'{group}: predicted loops', mode=runs[0].mode)
        lines += [f'![{group} Bode](figures/{figure.name})', '']
    if skipped:
        lines += ['No recorded controller configuration (not analysed): '
                  + ', '.join(skipped) + '.', '']
    return lines, results


def metrics_table(rows, mode):
    """
    Return the markdown lines of a metrics table: one row per ``(label, metrics)``.

    The columns are :data:`REPORT_LABELS` with their units in ``mode`` (``'force'``: N m,
    ``'position'``: rad); a diverged run shows its divergence time [s].
    """
    lines = ['| controller | '
             + ' | '.join(_column_title(key, lbl, mode) for key, lbl in REPORT_LABELS) + ' |',
             '|---|' + '---|' * len(REPORT_LABELS)]
    for label, metrics in rows:
        cells = [f'at {metrics["divergence_time"]:.3f} s'
                 if key == 'diverged' and metrics.get('divergence_time') is not None
                 else format_metric(metrics.get(key)) for key, _ in REPORT_LABELS]
        lines.append(f'| {label} | ' + ' | '.join(cells) + ' |')
    return lines


def make_report(bags, out_dir, mode=None, progress=print):
    """
    Write figures, ``report.md``, ``metrics.json`` and ``frequency_domain.json`` for ``bags``.

    Every bag is read before anything is written: a bad bag leaves no partial report.

    Parameters
    ----------
    bags : sequence of str or Path
        MCAP files or bag folders.
    out_dir : str or Path
        Output folder (created).
    mode : {'force', 'position'}, optional
        Override the recorded mode (of single-actuator bags; a K bag keeps its own).
    progress : callable, optional
        Called with one line per figure written.

    Returns
    -------
    dict
        ``{group: {label: metrics}}`` as written to ``metrics.json`` (metrics by
        :func:`~sea_adrc_ros.tools.analysis.run_metrics`, plus ``steps`` and
        ``commands_missing``); a K-actuator bag adds ``{subfolder: {label: metrics}}``.

    Raises
    ------
    InputError
        If a bag cannot be read (the message names it) or ``out_dir`` is not a folder.

    """
    check_output_folder(out_dir, 'output folder')
    loaded, multi = [], []
    for bag in bags:
        if is_multi_actuator_bag(bag):
            multi.append((bag, load_multi_bag(bag)))
            continue
        run = load_recorded_run(bag)
        if mode:
            run.mode = mode
        loaded.append((_folder(bag), run))
    out_dir = Path(out_dir)
    (out_dir / 'figures').mkdir(parents=True, exist_ok=True)
    results, analyses = {}, {}
    lines = ['# SEA ADRC report', '',
             'Metrics of the controlled quantity (spring torque [N m] in force mode, load angle '
             '[rad] in position mode) against the setpoint; effort and dτ are motor torque '
             '[N m]. Overshoot and settling (2 % band) follow the largest setpoint step and end '
             'at the next load step; "dist peak" is the largest error after that load step. '
             'A run is judged after its start transient (until the first sample with both an '
             'output and a command); it diverged where its output first leaves ±1e3 '
             '(docs/reports.md). dτ RMS is the step-to-step torque change, which mixes '
             'transients with noise; "u noise RMS" is the control noise RMS(u - u_clean) '
             "against the run's noise-free twin where the record has one (an offline run, "
             'or a lockstep bag of the simulated plant, whose twin is rebuilt from its '
             'configurations), '
             'and the frequency-domain section predicts it for every controller.', '']
    for group, runs in _groups(loaded).items():
        rows = []
        for label, run in zip(_labels(runs), runs):
            run.label = label
            metrics = dict(run_metrics(run))
            metrics['steps'] = run.steps
            metrics['commands_missing'] = int(np.sum(~np.isfinite(run.columns['tau_m'])))
            rows.append((label, metrics))
        figure = out_dir / 'figures' / _file_name(group)
        plot_runs(runs, figure, title=f'{group} (ROS run, recorded)')
        results[group] = {label: {k: _clean(v) for k, v in m.items()} for label, m in rows}
        group_mode = runs[0].mode
        lines += [f'## {group}', '', f'![{group}](figures/{figure.name})', '',
                  _time_axis(runs), '']
        lines += metrics_table(rows, group_mode)
        lines.append('')
        section, predicted = frequency_domain(
            group, [label for label, _ in rows], runs,
            out_dir / 'figures' / _file_name(group).replace('.png', '_bode.png'))
        lines += section
        analyses[group] = {label: {k: _clean(v) for k, v in r.items()}
                           for label, r in predicted.items()}
        if progress:
            progress(f'report: {group}: {len(runs)} bag(s) -> {figure}')
    if multi:
        lines += _multi_sections(multi, out_dir, results, progress)
    write_text(out_dir / 'report.md', '\n'.join(lines) + '\n', '')
    write_text(out_dir / 'metrics.json', json.dumps(results, indent=2, sort_keys=True) + '\n',
               '')
    write_text(out_dir / 'frequency_domain.json',
               json.dumps(analyses, indent=2, sort_keys=True) + '\n', '')
    return results


def multi_bag_folder(bag) -> str:
    """
    Return the subfolder of the report that holds a K-actuator bag's report.

    ``<group>_<bag name>`` (``bags/leg/actuators.mcap`` -> ``leg_actuators``), the group
    as for single bags (:func:`_folder`): two K bags of one folder get two subfolders.
    """
    path = Path(bag)
    name = path.name if path.is_dir() else path.stem
    return _file_name(f'{_folder(path)}_{name}')[:-len('.png')]


def _multi_sections(multi, out_dir, results, progress):
    """
    Write each K-actuator bag's report into its subfolder; return report.md's lines.

    Each bag gets :func:`write_actuator_report` (one panel group per actuator) in
    :func:`multi_bag_folder`; ``results`` gains ``{subfolder: {label: metrics}}`` (labels
    ``<actuator>/<variant>``, distinct within a bag).
    """
    lines = ['## K-actuator bags', '',
             'Bags of the K-form nodes (one controller and one plant node for all actuators, '
             'docs/ros.md "Many actuators"): each has its own report with one panel group per '
             'actuator.', '']
    used = set()
    for bag, records in multi:
        folder = multi_bag_folder(bag)
        base, n = folder, 1
        while folder in used:                    # the same bag name twice: number them
            n += 1
            folder = f'{base}_{n}'
        used.add(folder)
        written = write_actuator_report({name: [run] for name, run in records.items()},
                                        out_dir / folder, title=f'{Path(bag).name}',
                                        progress=progress)
        results[folder] = {label: m for per in written.values() for label, m in per.items()}
        summary = ', '.join(f'{name} ({run.mode}, {run.variant or "unknown controller"})'
                            for name, run in records.items())
        lines += [f'- [{folder}]({folder}/report.md): `{bag}`, {len(records)} actuators: '
                  f'{summary}']
    lines.append('')
    return lines


def write_actuator_report(groups, out_dir, title, progress=None):
    """
    Write a report of a K-actuator run: one panel group (figure and table) per actuator.

    Each actuator gets the single-actuator panels of :func:`~sea_adrc_ros.tools.plotting.
    plot_runs` (tracking, control signal, load disturbance and its estimate), titled with its
    name, and its metrics table (:func:`metrics_table`, metrics judged by
    :func:`~sea_adrc_ros.tools.analysis.run_metrics` as for bags).

    Parameters
    ----------
    groups : mapping of str -> sequence of RunRecord
        Per actuator name, in actuator order, its runs (offline records or loaded bags).
    out_dir : str or Path
        Output folder (created): ``report.md``, ``metrics.json`` and
        ``figures/<actuator>.png``.
    title : str
        The report's heading (the scenario name).
    progress : callable, optional
        Called with one line per figure written.

    Returns
    -------
    dict
        ``{actuator: {label: metrics}}`` as written to ``metrics.json``.

    Raises
    ------
    InputError
        If ``out_dir`` cannot be the output folder, or an actuator has no run.

    """
    check_output_folder(out_dir, 'output folder')
    empty = [name for name, runs in groups.items() if not runs]
    if empty or not groups:
        raise InputError(f'no runs to report for actuator(s) {empty}' if empty
                         else 'no actuators to report')
    out_dir = Path(out_dir)
    (out_dir / 'figures').mkdir(parents=True, exist_ok=True)
    lines = [f'# SEA ADRC report: {title}', '',
             f'{len(groups)} actuators stepped together ('
             + ', '.join(f'{name}: {runs[0].mode}' for name, runs in groups.items())
             + '); one panel group per actuator. Metrics as in the bag report '
             '(docs/reports.md): the controlled quantity against the setpoint, spring torque '
             '[N m] in force mode, load angle [rad] in position mode.', '']
    results = {}
    for name, runs in groups.items():
        rows = []
        for run in runs:
            metrics = dict(run_metrics(dataclasses.replace(run, metrics={})))
            metrics['steps'] = run.steps
            metrics['commands_missing'] = int(np.sum(~np.isfinite(run.columns['tau_m'])))
            rows.append((run.label, metrics))
        figure = out_dir / 'figures' / _file_name(name)
        plot_runs(runs, figure, title=f'{name} ({runs[0].mode} mode)')
        results[name] = {label: {k: _clean(v) for k, v in m.items()} for label, m in rows}
        clock = runs[0].configuration.get(CLOCK)
        lines += [f'## {name}', '', f'![{name}](figures/{figure.name})', '',
                  'Time axis: simulated time [s] (offline run).' if clock is None
                  else _time_axis(runs), '']
        lines += metrics_table(rows, runs[0].mode)
        lines.append('')
        if progress:
            progress(f'report: {name}: {len(runs)} run(s) -> {figure}')
    write_text(out_dir / 'report.md', '\n'.join(lines) + '\n', '')
    write_text(out_dir / 'metrics.json', json.dumps(results, indent=2, sort_keys=True) + '\n',
               '')
    return results


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``sea_report`` (every flag with its help)."""
    parser = argparse.ArgumentParser(prog='sea_report', description=DESCRIPTION)
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='MCAP files or rosbag2 bag folders; bags in one folder share a '
                             'figure (one per clock and mode)')
    parser.add_argument('--out', required=True, metavar='DIR',
                        help='output folder for report.md, metrics.json and figures/ '
                             '(created; must not be a file)')
    parser.add_argument('--mode', choices=('force', 'position'), default=None,
                        help='override the mode the bag records (its controller '
                             'configuration, else its diagnostics or estimates); single-'
                             'actuator bags only')
    add_version_argument(parser)
    return parser


def main(argv=None):
    """Console entry point of ``sea_report``."""
    args = build_parser().parse_args(argv)

    def body():
        check_output_folder(args.out)
        make_report([Path(b) for b in args.bags], args.out, mode=args.mode,
                    progress=lambda line: print(line, file=sys.stderr))
        print(Path(args.out).resolve() / 'report.md')

    return run_cli('sea_report', body)


if __name__ == '__main__':
    sys.exit(main())
