"""
``sea_reeval BAG --controller NAME``: run another controller over a recorded run, offline.

No ROS executor: the bag's measurements (and the torque the plant really received) drive
the chosen controller open loop; its commands and estimates are compared with the recorded
ones, and written as a CSV and a figure. Typical use: try another ESO tuning on recorded
hardware data before touching the robot.
"""
import argparse
import csv
import math
import sys

import numpy as np

from sea_adrc_ros.core.controllers import ControllerConfig, DesignError
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, MODEL_PREFIX
from sea_adrc_ros.tools.analysis import load_recorded_run, reevaluate

__all__ = ['main', 'compare']

#: The design settings a re-evaluation may change (from the one table, core.settings).
_SETTINGS = [s for s in CONTROLLER_SETTINGS if s.field not in ('mode', 'variant', 'rate')
             and not s.field.startswith(MODEL_PREFIX)]


def compare(run, result):
    """RMS difference of the new commands and (shared) estimates against the recorded ones."""
    ok = np.isfinite(result['tau_new']) & np.isfinite(result['tau_recorded'])
    summary = {'steps': int(ok.sum()),
               'command_rms_difference': float(np.sqrt(np.mean(
                   (result['tau_new'][ok] - result['tau_recorded'][ok]) ** 2))) if ok.any()
               else math.nan,
               'recorded_command_rms': float(np.sqrt(np.mean(result['tau_recorded'][ok] ** 2)))
               if ok.any() else math.nan}
    for i, name in enumerate(result['estimate_names']):
        if name in run.estimate_names:
            recorded = run.estimate(name)
            both = ok & np.isfinite(recorded)
            summary[f'estimate_rms_difference.{name}'] = float(np.sqrt(np.mean(
                (result['estimates'][both, i] - recorded[both]) ** 2))) if both.any() else math.nan
    return summary


def main(argv=None):
    """Console entry point of ``sea_reeval``."""
    parser = argparse.ArgumentParser(prog='sea_reeval', description=__doc__.strip().split('\n')[0])
    parser.add_argument('bag', help='MCAP file or bag folder')
    parser.add_argument('--controller', required=True, help='variant to run')
    parser.add_argument('--mode', choices=('force', 'position'), default=None,
                        help="default: the recorded controller's mode")
    for s in _SETTINGS:
        unit = f' [{s.unit}]' if s.unit else ''
        parser.add_argument('--' + s.name.replace('_', '-'), dest=s.field, default=None,
                            type=float if s.kind == 'float' else str,
                            choices=s.choices_for('force') if s.choices else None,
                            help=f'{s.description}{unit} (default: the recorded '
                                 "controller's, else the paper value for the mode)")
    parser.add_argument('--model', action='append', default=[], metavar='FIELD=VALUE',
                        help="the controller's model, e.g. --model I_L=0.045 (repeatable; "
                             f"fields {', '.join(SEA_FIELDS)})")
    parser.add_argument('--csv', help='per-step CSV: t, tau_recorded, tau_new, estimates')
    parser.add_argument('--plot', help='PNG: recorded against re-evaluated command and f2')
    args = parser.parse_args(argv)
    try:
        run = load_recorded_run(args.bag)
        mode = args.mode or run.mode
        recorded = run.configuration.get('controller_config')
        changes = {s.field: getattr(args, s.field) for s in _SETTINGS
                   if getattr(args, s.field) is not None}
        model = {}
        for item in args.model:
            key, _, value = item.partition('=')
            model[key] = float(value)
        if recorded is not None and recorded.mode == mode:
            # start from the recorded controller (settings, model); change what is asked
            config = recorded.replace(variant=args.controller, **changes,
                                      model=SeaParameters.from_mapping(model, base=recorded.model))
        else:
            config = ControllerConfig.default(mode, variant=args.controller,
                                              model=SeaParameters.from_mapping(model), **changes)
        result = reevaluate(run, config)
    except (ValueError, OSError, DesignError) as error:
        print(f'sea_reeval: error: {error}', file=sys.stderr)
        return 2
    summary = compare(run, result)
    print(f'{args.bag}: recorded {run.controller} ({run.mode}), re-evaluated '
          f'{args.controller} at {result["config"].rate:g} Hz over {summary["steps"]} steps')
    for key, value in summary.items():
        print(f'  {key}: {value:.6g}' if isinstance(value, float) else f'  {key}: {value}')
    if args.csv:
        names = list(result['estimate_names'])
        with open(args.csv, 'w', newline='') as stream:
            writer = csv.writer(stream)
            writer.writerow(['t', 'tau_recorded', 'tau_new'] + [f'{n}_new' for n in names])
            for k in range(len(result['t'])):
                writer.writerow([repr(float(result['t'][k])),
                                 repr(float(result['tau_recorded'][k])),
                                 repr(float(result['tau_new'][k]))]
                                + [repr(float(v)) for v in result['estimates'][k]])
    if args.plot:
        _plot(run, result, args.plot, args.controller)
    return 0


def _plot(run, result, path, name):
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig, (ax_u, ax_f) = plt.subplots(2, 1, figsize=(9, 6), sharex=True)
    t = result['t']
    ax_u.plot(t, result['tau_recorded'], 'k', lw=1.2, label=f'recorded ({run.controller})')
    ax_u.plot(t, result['tau_new'], lw=1.0, ls='--', label=f're-evaluated ({name})')
    ax_u.set_ylabel('motor torque [N m]')
    ax_u.set_title('Command: recorded against re-evaluated (open loop, recorded torque applied)')
    names = result['estimate_names']
    for key in ('f2', 'f', 'd_hat'):
        if key in names:
            ax_f.plot(t, result['estimates'][:, names.index(key)], lw=1.0, ls='--',
                      label=f'{key} re-evaluated')
            if key in run.estimate_names:
                ax_f.plot(t, run.estimate(key), 'k', lw=1.0, label=f'{key} recorded')
            break
    if 'f2_true' in run.columns:
        ax_f.plot(t, run.columns['f2_true'], color='grey', lw=0.8, label='f2 true (sim)')
    ax_f.set_ylabel('disturbance estimate')
    ax_f.set_xlabel('time [s]')
    for ax in (ax_u, ax_f):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


if __name__ == '__main__':
    sys.exit(main())
