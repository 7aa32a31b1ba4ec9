"""
``sea_reeval BAG --controller NAME``: run another controller over a recorded run, offline.

No ROS executor: the bag's measurements (and the torque the plant really received) drive
the chosen controller open loop; its commands and estimates are compared with the recorded
ones, and written as a CSV and a figure. Typical use: try another ESO tuning on recorded
hardware data before touching the robot.

A bag of the K-form nodes holds several actuators: ``--actuator NAME`` picks the one to
re-evaluate (:func:`load_run`); the rest is the single-bag machinery on that actuator's
record.

Every printed difference carries its unit; the figure shows the commands [N m] and the load
torque estimate ``I_L f2_hat`` [N m] (each controller with its own model's ``I_L``) against
the true load torque when the bag has it, on a time axis from the bag's first sample.
"""
import argparse
import csv
import math
import os
import sys

import numpy as np

from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.errors import (add_version_argument, check_output_file, InputError,
                                      output_file, run_cli)
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.record import load_torque_estimate
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, MODEL_PREFIX, setting
from sea_adrc_ros.tools.analysis import CLOCK, estimate_unit, reevaluate
from sea_adrc_ros.tools.bag_records import is_multi_actuator_bag, load_multi_bag, load_recorded_run

__all__ = ['main', 'compare', 'build_parser', 'check_image_file', 'summary_unit',
           'plot_reevaluation', 'DESCRIPTION', 'load_run']

DESCRIPTION = ('Run another controller (or tuning) open loop over a recorded bag and compare '
               'its commands and estimates with the recorded ones.')
"""The one-line description of ``sea_reeval --help`` (plain text, no reST)."""

#: The design settings a re-evaluation may change (from the one table, core.settings).
_SETTINGS = [s for s in CONTROLLER_SETTINGS if s.field not in ('mode', 'variant', 'rate')
             and not s.field.startswith(MODEL_PREFIX)]


def check_image_file(path, flag='--plot'):
    """
    Check, before any work, that a figure can be written at ``path``.

    Raises
    ------
    InputError
        If :func:`~sea_adrc_ros.core.errors.check_output_file` refuses ``path``, or its
        extension is not an image format matplotlib writes.

    """
    check_output_file(path, flag)
    from matplotlib.backend_bases import FigureCanvasBase
    extension = os.path.splitext(path)[1].lstrip('.').lower()
    formats = FigureCanvasBase.get_supported_filetypes()
    if extension and extension not in formats:
        raise InputError(f'{flag} {path}: .{extension} is not an image format '
                         f'(use one of {", ".join(sorted(formats))})')


def summary_unit(key, mode):
    """Return the unit of a :func:`compare` entry in ``mode`` ('' for a count)."""
    if key == 'steps':
        return ''
    if key.startswith('estimate_rms_difference.'):
        return estimate_unit(key.split('.', 1)[1], mode)
    return 'N m'


def compare(run, result):
    """
    Return RMS differences of the new commands and estimates against the recorded ones.

    Returns
    -------
    dict
        ``steps`` (compared), ``command_rms_difference`` and ``recorded_command_rms`` [N m],
        ``load_torque_estimate_rms_difference`` [N m] (``I_L f2_hat``, each controller with
        its model) when both estimate it, and ``estimate_rms_difference.NAME`` for each
        estimate both have (units: :func:`summary_unit`).

    """
    ok = np.isfinite(result['tau_new']) & np.isfinite(result['tau_recorded'])

    def rms(values, where):
        return float(np.sqrt(np.mean(values[where] ** 2))) if where.any() else math.nan

    summary = {'steps': int(ok.sum()),
               'command_rms_difference': rms(result['tau_new'] - result['tau_recorded'], ok),
               'recorded_command_rms': rms(result['tau_recorded'], ok)}
    new_load = load_torque_estimate(result['estimate_names'], result['estimates'],
                                    result['config'].model)
    recorded_load = run.load_torque_estimate
    both = ok & np.isfinite(new_load) & np.isfinite(recorded_load)
    if both.any():
        summary['load_torque_estimate_rms_difference'] = rms(new_load - recorded_load, both)
    for i, name in enumerate(result['estimate_names']):
        if name in run.estimate_names:
            recorded = run.estimate(name)
            both = ok & np.isfinite(recorded)
            summary[f'estimate_rms_difference.{name}'] = rms(
                result['estimates'][:, i] - recorded, both)
    return summary


def _model_item(text):
    """Parse one ``--model FIELD=VALUE`` (argparse type): ``(field, value)``."""
    key, sep, value = text.partition('=')
    if not sep or key not in SEA_FIELDS:
        raise argparse.ArgumentTypeError(
            f'{text!r}: expected FIELD=VALUE with FIELD one of {", ".join(SEA_FIELDS)}')
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: {value!r} is not a number') from None
    if not math.isfinite(number) or number <= 0:
        raise argparse.ArgumentTypeError(f'{text!r}: {key} must be a finite number > 0')
    return key, number


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``sea_reeval`` (every flag with its help)."""
    parser = argparse.ArgumentParser(prog='sea_reeval', description=DESCRIPTION)
    parser.add_argument('bag', metavar='BAG', help='MCAP file or rosbag2 bag folder')
    parser.add_argument('--controller', required=True, metavar='VARIANT',
                        help='controller variant to run, e.g. ladrc, model_eso, split_eso '
                             '(force) or eladrc, gpio (position)')
    parser.add_argument('--actuator', metavar='NAME', default=None,
                        help='the actuator to re-evaluate in a K-actuator bag (of the K-form '
                             'nodes; required there, e.g. --actuator knee)')
    parser.add_argument('--mode', choices=setting('mode').choices, default=None,
                        help="mode to run in (default: the recorded controller's)")
    for s in _SETTINGS:
        unit = f' [{s.unit}]' if s.unit else ''
        help_text = (f"{s.description}{unit} (default: the recorded controller's, else the "
                     'paper value for the mode)')
        parser.add_argument('--' + s.name.replace('_', '-'), dest=s.field, default=None,
                            type=float if s.kind == 'float' else str,
                            choices=s.choices_for('force') if s.choices else None,
                            help=help_text.replace('%', '%%'))   # argparse formats help
    parser.add_argument('--model', action='append', default=[], metavar='FIELD=VALUE',
                        type=_model_item,
                        help="the controller's model, e.g. --model I_L=0.045 (repeatable; "
                             f"fields {', '.join(SEA_FIELDS)}; SI units)")
    parser.add_argument('--csv', metavar='FILE',
                        help='write a per-step CSV: t [s from the first sample], '
                             'tau_recorded and tau_new [N m], the new estimates')
    parser.add_argument('--plot', metavar='FILE',
                        help='write a figure (PNG): recorded against re-evaluated command and '
                             'load torque estimate I_L*f2_hat [N m]')
    add_version_argument(parser)
    return parser


def _config_for(run, args):
    """Return the controller to re-evaluate: the recorded one, changed as asked."""
    mode = args.mode or run.mode
    recorded = run.configuration.get('controller_config')
    changes = {s.field: getattr(args, s.field) for s in _SETTINGS
               if getattr(args, s.field) is not None}
    model = dict(args.model)
    if recorded is not None and recorded.mode == mode:
        # start from the recorded controller (settings, model); change what is asked
        return recorded.replace(variant=args.controller, **changes,
                                model=SeaParameters.from_mapping(model, base=recorded.model))
    return ControllerConfig.default(mode, variant=args.controller,
                                    model=SeaParameters.from_mapping(model), **changes)


def load_run(bag, actuator=None):
    """
    Return the recorded run to re-evaluate: a single bag's, or one actuator's of a K bag.

    Parameters
    ----------
    bag : str or Path
        MCAP file or bag folder.
    actuator : str, optional
        The actuator of a K-actuator bag (:func:`~sea_adrc_ros.tools.bag_records.
        is_multi_actuator_bag`); required for such a bag, refused for a single one.

    Raises
    ------
    InputError
        One line: the bag cannot be read, a K bag without ``--actuator`` or with one it
        does not hold (the message lists its actuators), ``--actuator`` on a single bag.

    """
    if not is_multi_actuator_bag(bag):
        if actuator is not None:
            raise InputError(f'{bag}: --actuator {actuator}: not a K-actuator bag (it has '
                             'one actuator; leave --actuator out)')
        return load_recorded_run(bag)
    runs = load_multi_bag(bag)
    names = ', '.join(runs)
    if actuator is None:
        raise InputError(f'{bag}: a K-actuator bag: choose one with --actuator NAME '
                         f'(actuators: {names})')
    if actuator not in runs:
        raise InputError(f'{bag}: --actuator {actuator}: no such actuator (actuators: '
                         f'{names})')
    return runs[actuator]


def _write_csv(path, result):
    names = list(result['estimate_names'])
    with output_file(path, '--csv') as temporary, open(temporary, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(['t', 'tau_recorded', 'tau_new'] + [f'{n}_new' for n in names])
        for k in range(len(result['t'])):
            writer.writerow([repr(float(result['t'][k])),
                             repr(float(result['tau_recorded'][k])),
                             repr(float(result['tau_new'][k]))]
                            + [repr(float(v)) for v in result['estimates'][k]])


def main(argv=None):
    """Console entry point of ``sea_reeval``."""
    args = build_parser().parse_args(argv)

    def body():
        if args.csv:
            check_output_file(args.csv, '--csv')
        if args.plot:
            check_image_file(args.plot, '--plot')
        run = load_run(args.bag, args.actuator)
        result = reevaluate(run, _config_for(run, args))
        summary = compare(run, result)
        mode = result['config'].mode
        where = f'{args.bag} [{args.actuator}]' if args.actuator else f'{args.bag}'
        print(f'{where}: recorded {run.controller} ({run.mode}), re-evaluated '
              f'{args.controller} at {result["config"].rate:g} Hz over {summary["steps"]} steps')
        for key, value in summary.items():
            unit = summary_unit(key, mode)
            shown = f'{value:.6g}' if isinstance(value, float) else f'{value}'
            print(f'  {key}: {shown}' + (f' {unit}' if unit else ''))
        if args.csv:
            _write_csv(args.csv, result)
        if args.plot:
            plot_reevaluation(run, result, args.plot, args.controller)

    return run_cli('sea_reeval', body)


def plot_reevaluation(run, result, path, name):
    """
    Draw the recorded and re-evaluated commands and load torque estimates; save a figure.

    The lower axes show ``I_L f2_hat`` [N m] of both controllers (each with its own model's
    ``I_L``, :func:`~sea_adrc_ros.core.record.load_torque_estimate`) and the true load torque
    when the bag has it; for variants without ``f2`` the disturbance estimate in its unit.

    Parameters
    ----------
    run : RunRecord
        The recorded run (:func:`~sea_adrc_ros.tools.bag_records.load_recorded_run`).
    result : dict
        :func:`~sea_adrc_ros.tools.analysis.reevaluate`'s result.
    path : str
        Output image.
    name : str
        The re-evaluated controller's name (legend).

    Returns
    -------
    dict
        ``ylabel`` and ``labels`` (legend) of the lower axes, ``xlabel``.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from sea_adrc_ros.tools.plotting import save_figure
    fig, (ax_u, ax_f) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = result['t']
    ax_u.plot(t, result['tau_recorded'], 'k', lw=1.2, label=f'recorded ({run.controller})')
    ax_u.plot(t, result['tau_new'], lw=1.0, ls='--', label=f're-evaluated ({name})')
    ax_u.set_ylabel('motor torque [N m]')
    ax_u.set_title('Command: recorded against re-evaluated (open loop, recorded torque applied)')
    names = list(result['estimate_names'])
    new_load = load_torque_estimate(names, result['estimates'], result['config'].model)
    recorded_load = run.load_torque_estimate
    if np.isfinite(new_load).any() or np.isfinite(recorded_load).any():
        ax_f.plot(t, new_load, lw=1.0, ls='--', label=f'I_L·f̂2 re-evaluated ({name})')
        ax_f.plot(t, recorded_load, 'k', lw=1.0, label=f'I_L·f̂2 recorded ({run.controller})')
        if np.isfinite(run.columns['tau_load']).any():
            ax_f.plot(t, run.columns['tau_load'], color='grey', lw=0.8, label='τL true (sim)')
        ax_f.set_ylabel('load torque [N m]')
        ax_f.set_title("External load torque estimate I_L·f̂2 (each with its model's I_L)")
    else:
        for key in ('f', 'd_hat', 'h_hat'):
            if key in names:
                ax_f.plot(t, result['estimates'][:, names.index(key)], lw=1.0, ls='--',
                          label=f'{key} re-evaluated')
                if key in run.estimate_names:
                    ax_f.plot(t, run.estimate(key), 'k', lw=1.0, label=f'{key} recorded')
                ax_f.set_ylabel(f'{key} [{estimate_unit(key, result["config"].mode)}]')
                ax_f.set_title(f'Disturbance estimate {key} (no load torque estimate)')
                break
    clock = run.configuration.get(CLOCK)
    ax_f.set_xlabel('time [s]' if clock is None else f'time since the first sample [s] '
                    f'({clock})')
    for ax in (ax_u, ax_f):
        ax.grid(True, alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    shown = {'ylabel': ax_f.get_ylabel(), 'labels': ax_f.get_legend_handles_labels()[1],
             'xlabel': ax_f.get_xlabel()}
    fig.tight_layout()
    save_figure(fig, path, 110, '--plot')
    return shown


if __name__ == '__main__':
    sys.exit(main())
