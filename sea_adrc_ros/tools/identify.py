"""
``sea_identify``: identify an actuator's parameters from recorded bags.

Usage::

    sea_identify BAG... [--fix NAME[=VALUE]]... [--free NAME]... [--initial PARAMS.yaml]
                 [--out PARAMS.yaml] [--scenario-out BLOCK.yaml] [--json FIT.json]
                 [--plot FIT.png] [--no-offsets]

It fits I_M, C_M, k, I_L, C_L and K_L (N fixed unless ``--free N``) to the recorded motor
torque commands and both measured angles of every bag at once, by output error through the
exact ZOH model (:mod:`sea_adrc_ros.core.identify`, docs/identification.md). ``--out`` is a
``controller_node`` params file (``model.*``); the ``plant:``/``controller_model:`` block for
a scenario is printed and, with ``--scenario-out``, written.
"""
import argparse
import json
import math
import os
import sys

import numpy as np

from .model_file import read_sea_model
from ..core.errors import (add_version_argument, check_output_file, help_line, InputError,
                           run_cli, write_text)
from ..core.identify import (DEFAULT_FIXED, frequency_response, identify,
                             model_frequency_response, segments_from_columns)
from ..core.params import SEA_FIELDS, SEA_UNITS, SeaParameters
from ..core.settings import MODEL_PREFIX

__all__ = ['build_parser', 'main', 'read_initial', 'params_file_text', 'scenario_block_text',
           'plot_fit', 'load_segments']


def _fix_argument(text):
    """Parse ``--fix NAME`` or ``--fix NAME=VALUE`` (argparse type)."""
    name, _, value = text.partition('=')
    name = name.strip()
    if name not in SEA_FIELDS:
        raise argparse.ArgumentTypeError(f'{name!r} is not a parameter; choose from '
                                         f'{list(SEA_FIELDS)}')
    if not value:
        return name, None
    try:
        number = float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r}: {value!r} is not a number') from None
    if not math.isfinite(number):
        raise argparse.ArgumentTypeError(f'{text!r}: the value must be finite')
    return name, number


def _free_argument(text):
    if text not in SEA_FIELDS:
        raise argparse.ArgumentTypeError(f'{text!r} is not a parameter; choose from '
                                         f'{list(SEA_FIELDS)}')
    return text


def build_parser():
    """Return the argument parser of ``sea_identify``."""
    parser = argparse.ArgumentParser(prog='sea_identify', description=help_line(__doc__))
    add_version_argument(parser)
    parser.add_argument('bags', nargs='+', metavar='BAG',
                        help='recorded bags (.mcap file or bag folder); one model fits all')
    parser.add_argument('--fix', action='append', type=_fix_argument, default=[],
                        metavar='NAME[=VALUE]',
                        help='hold a parameter at its initial value, or at VALUE (SI units); '
                        'repeatable; N is fixed unless --free N')
    parser.add_argument('--free', action='append', type=_free_argument, default=[],
                        metavar='NAME', help='estimate a parameter fixed by default (N)')
    parser.add_argument('--initial', metavar='PARAMS.yaml',
                        help='starting values: a controller_node params file (model.*), a '
                        'scenario (its plant:) or a mapping of names (default: the model '
                        'in the first bag, else Table 1)')
    parser.add_argument('--out', metavar='PARAMS.yaml',
                        help='write a controller_node params file with the identified model.*')
    parser.add_argument('--scenario-out', metavar='BLOCK.yaml',
                        help='write the plant:/controller_model: block for a scenario')
    parser.add_argument('--json', metavar='FIT.json',
                        help='write the fit (parameters, standard errors, NRMSE/VAF, warnings)')
    parser.add_argument('--plot', metavar='FIT.png',
                        help='draw the data FRF (csd/welch) against the model Bode, and the '
                        'residual spectrum')
    parser.add_argument('--coulomb-friction', action='store_true',
                        help='also estimate a Coulomb friction torque on the motor [N m] '
                             '(without it a linear model puts the friction into C_M); '
                             "written as the scenario block's plant_coulomb_friction")
    parser.add_argument('--no-offsets', action='store_true',
                        help='do not estimate constant angle offsets per bag')
    return parser


def read_initial(path) -> SeaParameters:
    """Read starting values from a params file, a scenario or a plain mapping (YAML)."""
    return read_sea_model(path, '--initial')


def _sources(recorded):
    """Return the recorded topic of each fitted column (for messages), as the bag names it."""
    from ..ros import contract as topics
    out = {}
    for key, name, field in (('torque', topics.TORQUE_COMMAND, 'effort'),
                             ('theta_m', topics.MOTOR_STATE, 'position'),
                             ('theta_l', topics.LOAD_STATE, 'position')):
        found = [t for t in recorded if t.lstrip('/') == name or t.endswith('/' + name)]
        out[key] = f'{found[0] if found else "/" + name} {field}'
    return out


def load_segments(path):
    """Return ``(segments, model)``: the bag's fit segments and its controller's model."""
    from .bag_records import load_recorded_run
    run = load_recorded_run(path)
    c = run.columns
    return segments_from_columns(c['t'], c['tau_m'], c['theta_m_meas'], c['theta_l_meas'],
                                 label=str(path),
                                 sources=_sources(run.configuration.get('topics', {}))), \
        run.model


def params_file_text(fit, sources) -> str:
    """Return a ``controller_node`` params file setting ``model.*`` to the fit."""
    lines = [f'# identified by sea_identify from {", ".join(map(str, sources))}',
             '# standard errors: ' + ', '.join(
                 f'{n} {fit.standard_errors[n]:.3g}' for n in fit.free),
             '/**:', '  ros__parameters:']
    lines += [f'    {MODEL_PREFIX}{n}: {getattr(fit.params, n)!r}' for n in SEA_FIELDS]
    return '\n'.join(lines) + '\n'


def scenario_block_text(fit) -> str:
    """Return the ``plant:`` and ``controller_model:`` lines of a scenario for the fit."""
    mapping = ', '.join(f'{n}: {getattr(fit.params, n):.6g}' for n in SEA_FIELDS)
    text = f'plant: {{{mapping}}}\ncontroller_model: {{{mapping}}}\n'
    if fit.coulomb_friction is not None:
        text += f'plant_coulomb_friction: {max(fit.coulomb_friction, 0.0):.6g}\n'
    return text


def plot_fit(fit, path):
    """
    Draw the fit and save a PNG: FRFs (data vs model), residual spectra, residuals in time.

    The data FRF of each angle is the H1 estimate ``P_uy/P_uu`` (``scipy.signal.csd`` and
    ``welch``) of the first recording; the model's is the ZOH model's
    (:func:`~sea_adrc_ros.core.identify.model_frequency_response`).
    """
    import matplotlib
    matplotlib.use('Agg')
    from matplotlib import pyplot as plt

    from .plotting import save_figure

    data = fit.datasets[0]
    f, H, coherence = frequency_response(data)
    keep = (f > 0) & (coherence.max(axis=1) > 0.5)
    model = model_frequency_response(fit.params, data.dt, f[keep])
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    for j, name in enumerate(('theta_m', 'theta_l')):
        axes[0, 0].loglog(f[keep], np.abs(H[keep, j]), '.', ms=3, label=f'{name}/u data')
        axes[0, 0].loglog(f[keep], np.abs(model[:, j]), '-', label=f'{name}/u model')
        axes[1, 0].semilogx(f[keep], np.degrees(np.unwrap(np.angle(H[keep, j]))), '.', ms=3)
        axes[1, 0].semilogx(f[keep], np.degrees(np.unwrap(np.angle(model[:, j]))), '-')
    axes[0, 0].axvline(fit.resonance, color='grey', ls=':', label='spring resonance')
    axes[0, 0].set(ylabel='|H| [rad/(N m)]', title='FRF: data (csd/welch) vs identified model')
    axes[0, 0].legend(fontsize=7)
    axes[1, 0].set(xlabel='frequency [Hz]', ylabel='phase [deg]')
    spectrum = fit.residual_spectrum
    for name in ('theta_m', 'theta_l'):
        axes[0, 1].loglog(spectrum['f'][1:], spectrum[name][1:], label=f'{name} residual')
    axes[0, 1].set(xlabel='frequency [Hz]', ylabel='PSD [rad^2/Hz]',
                   title='residual spectrum (flat for white measurement noise)')
    axes[0, 1].legend(fontsize=7)
    t = np.arange(data.samples) * data.dt
    residual = data.outputs - fit.predictions[0]
    for j, name in enumerate(('theta_m', 'theta_l')):
        axes[1, 1].plot(t, np.degrees(residual[:, j]), lw=0.5, label=name)
    axes[1, 1].set(xlabel='t [s]', ylabel='residual [deg]', title=data.label[-60:])
    axes[1, 1].legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, path, 110, '--plot')


def _relative(se, value):
    """Return the standard error relative to ``value`` in percent ('-' for a zero value)."""
    return f'{100 * se / abs(value):.3g}%' if value else '-'


def parameter_table(rows) -> list:
    """
    Return the lines of a table whose columns never run together, whatever the values.

    Each column is as wide as its widest cell (the header included) and columns are two
    spaces apart: the first (the names) and the last (units) left-aligned, the numbers
    right-aligned. ``rows`` are lists of cells (strings), the header first.
    """
    widths = [max(len(row[j]) for row in rows) for j in range(len(rows[0]))]
    last = len(widths) - 1
    lines = []
    for row in rows:
        cells = [cell.ljust(width) if j in (0, last) else cell.rjust(width)
                 for j, (cell, width) in enumerate(zip(row, widths))]
        lines.append('  '.join(cells).rstrip())
    return lines


def _report(fit, initial):
    rows = [['parameter', 'identified', 'std error', 'rel.', 'initial', 'unit']]
    for n in SEA_FIELDS:
        value, se = getattr(fit.params, n), fit.standard_errors[n]
        rel = _relative(se, value) if n in fit.free else 'fixed'
        rows.append([n, f'{value:.6g}', f'{se:.3g}', rel, f'{getattr(initial, n):.6g}',
                     SEA_UNITS[n]])
    if fit.coulomb_friction is not None:
        value, se = fit.coulomb_friction, fit.coulomb_friction_se
        rows.append(['F_c', f'{value:.6g}', f'{se:.3g}', _relative(se, value), f'{0.0:.6g}',
                     'N m (Coulomb friction on the motor)'])
    lines = parameter_table(rows)
    for i, (nrmse, vaf) in enumerate(zip(fit.nrmse, fit.vaf)):
        lines.append(f'recording {i} ({fit.datasets[i].label}, {fit.datasets[i].samples} '
                     f'samples): VAF theta_m {vaf["theta_m"]:.3f} %, theta_l '
                     f'{vaf["theta_l"]:.3f} %; NRMSE {nrmse["theta_m"]:.3g}, '
                     f'{nrmse["theta_l"]:.3g}')
    lines.append(f'residual std [deg]: theta_m {np.degrees(fit.noise_std[0]):.3g}, theta_l '
                 f'{np.degrees(fit.noise_std[1]):.3g}; condition number '
                 f'{fit.condition_number:.3g}; excitation {fit.band[0]:.3g}-{fit.band[1]:.3g}'
                 f' Hz, spring resonance {fit.resonance:.3g} Hz')
    return '\n'.join(lines)


def _run(args):
    for flag in ('out', 'scenario_out', 'json', 'plot'):
        if getattr(args, flag):
            check_output_file(getattr(args, flag), '--' + flag.replace('_', '-'))
    for path in args.bags:
        if not os.path.exists(path):
            raise InputError(f'{path}: no such bag')
    segments, model = [], None
    for path in args.bags:
        found, bag_model = load_segments(path)
        segments += found
        model = model or bag_model
    initial = read_initial(args.initial) if args.initial else (model or SeaParameters())
    fixed = set(DEFAULT_FIXED) - set(args.free)
    values = {}
    for name, value in args.fix:
        fixed.add(name)
        if value is not None:
            values[name] = value
    if values:
        try:
            initial = initial.replace(**values)
        except ValueError as error:
            raise InputError(f'--fix: {error}') from None
    fit = identify(segments, initial=initial, fixed=tuple(fixed), offsets=not args.no_offsets,
                   coulomb_friction=args.coulomb_friction)
    print(_report(fit, initial))
    for warning in fit.warnings:
        print(f'sea_identify: warning: {warning}', file=sys.stderr)
    block = scenario_block_text(fit)
    print('scenario block:\n' + block, end='')
    if args.out:
        write_text(args.out, params_file_text(fit, args.bags), '--out')
        print(f'wrote {args.out}')
    if args.scenario_out:
        write_text(args.scenario_out, block, '--scenario-out')
        print(f'wrote {args.scenario_out}')
    if args.json:
        write_text(args.json, json.dumps(fit.as_dict(), indent=1, default=float), '--json')
        print(f'wrote {args.json}')
    if args.plot:
        plot_fit(fit, args.plot)
        print(f'wrote {args.plot}')
    return 0


def main(argv=None) -> int:
    """``sea_identify BAG... [--fix N] [--initial P] [--out P] [--json J] [--plot F]``."""
    args = build_parser().parse_args(argv)
    return run_cli('sea_identify', lambda: _run(args))


if __name__ == '__main__':
    raise SystemExit(main())
