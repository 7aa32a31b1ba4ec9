"""
``sea_tune``: choose omega_o, omega_c and the variant from the predicted loop, within budgets.

The model is a params file (``controller_node``'s, e.g. from ``sea_identify``), a scenario's
plant, or Table 1. For every variant of the mode and every pair on a log grid of observer
and control bandwidths, the closed loop with that model (:mod:`sea_adrc_ros.core.lti`) is
analysed at the given rate and measurement noise; a candidate passes when its loop is
stable, its torque noise RMS is at most ``--max-torque-noise``, the distance of its loop
gain from -1 in phase at every gain crossover is at least ``--min-phase-margin`` and its
stable ``I_L`` factor range contains ``[1/m, m]`` (``--inertia-margin m``). The passing
candidates are ranked by disturbance rejection, the smallest ``|output / tau_L|`` (its peak
over frequency, or at ``--disturbance-frequency``); the best is written as a params file.
"""
import argparse
import math
import sys

import numpy as np

from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.errors import (add_version_argument, check_output_file, InputError,
                                      run_cli, write_text)
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.settings import setting, VARIANTS
from sea_adrc_ros.tools.analyze import analyze_configurations
from sea_adrc_ros.tools.model_file import read_sea_model

__all__ = ['main', 'build_parser', 'read_model', 'tune', 'params_text', 'DESCRIPTION',
           'DEFAULT_RANGES', 'passes']

DESCRIPTION = ('Choose observer and control bandwidths and the best variant for a model, '
               'rate and measurement noise from the predicted closed loop, within budgets '
               'of torque noise, phase margin and load-inertia error; write a params file.')
"""The one-line description of ``sea_tune --help`` (plain text, no reST)."""

DEFAULT_RANGES = {'force': {'observer': (10.0, 400.0), 'control': (2.0, 60.0)},
                  'position': {'observer': (10.0, 400.0), 'control': (5.0, 60.0)}}
"""Default search ranges [rad/s] of omega_o and omega_c per mode (log grids)."""


def read_model(path) -> SeaParameters:
    """Return the SEA model of a params file, a scenario or a plain mapping (``--model``)."""
    return read_sea_model(path, '--model')


def passes(result, max_torque_noise, min_phase_margin, inertia_margin):
    """
    Return ``(ok, reason)``: whether a candidate's predicted figures meet the budgets.

    The phase budget is on ``|phase_margin_deg|``: a model-based force law cancels the spring
    with positive feedback, so its loop gain crosses the unit circle above the real axis
    (python-control's sign convention gives a negative margin for a stable loop); the
    distance from -1 in phase is what a phase error must cover either way.
    """
    if 'design_error' in result:
        return False, 'not designable'
    if not result['stable']:
        return False, 'unstable'
    if result['noise_torque_rms'] > max_torque_noise:
        return False, 'torque noise'
    pm = result['phase_margin_deg']
    if pm is not None and abs(pm) < min_phase_margin:
        return False, 'phase margin'
    lo, hi = result['stable_I_L_factor']
    if lo is None or lo > 1.0 / inertia_margin or hi < inertia_margin:
        return False, 'inertia margin'
    return True, ''


def _grid(lo, hi, n):
    return [float(v) for v in np.geomspace(lo, hi, n)]


def tune(model, mode, variants, rate, noise_std_deg, max_torque_noise, min_phase_margin,
         inertia_margin, observer_range=None, control_range=None, points=10,
         disturbance_frequency=None, jobs=None, settings=None):
    """
    Search the bandwidth grid for every variant; return all candidates, best first.

    Parameters
    ----------
    model : SeaParameters
        The model (also the plant of the prediction).
    mode : {'force', 'position'}
        Control mode.
    variants : sequence of str
        Variants of ``mode`` to consider.
    rate : float
        Control rate [Hz].
    noise_std_deg : (float, float)
        Measurement noise std on ``[theta_M, theta_L]`` [deg].
    max_torque_noise : float
        Budget of the motor torque noise RMS [N m].
    min_phase_margin : float
        Budget of ``|phase margin|`` [deg].
    inertia_margin : float >= 1
        The stable ``I_L`` factor range must contain ``[1/m, m]``.
    observer_range, control_range : (float, float), optional
        Search ranges [rad/s] (:data:`DEFAULT_RANGES`); clipped below Nyquist.
    points : int
        Grid points per bandwidth.
    disturbance_frequency : float, optional
        Frequency [rad/s] of the rejection ranked by; the peak over frequency if None.
    jobs : int, optional
        Worker processes.
    settings : dict, optional
        Other controller settings held fixed (``feedforward_cutoff``, ``eso_form``, ...).

    Returns
    -------
    list of dict
        ``variant``, ``observer_bandwidth``, ``control_bandwidth``, ``rejection``, ``ok``,
        ``reason`` and the predicted figures; passing candidates first, by rejection.

    """
    nyquist = math.pi * rate
    ranges = DEFAULT_RANGES[mode]
    o_lo, o_hi = observer_range or ranges['observer']
    c_lo, c_hi = control_range or ranges['control']
    observers = _grid(o_lo, min(o_hi, 0.5 * nyquist), points)
    controls = _grid(c_lo, min(c_hi, 0.5 * nyquist), points)
    frequency = 0.0 if disturbance_frequency is None else float(disturbance_frequency)
    tasks, keys = [], []
    for variant in variants:
        base = ControllerConfig.default(mode, variant=variant, rate=float(rate), model=model,
                                        **(settings or {}))
        for w_o in observers:
            for w_c in controls:
                config = base.replace(observer_bandwidth=w_o, control_bandwidth=w_c)
                tasks.append((config, model, tuple(noise_std_deg), frequency, True))
                keys.append((variant, w_o, w_c))
    done = analyze_configurations(tasks, jobs=jobs)
    candidates = []
    for (variant, w_o, w_c), (result, _, _) in zip(keys, done):
        ok, reason = passes(result, max_torque_noise, min_phase_margin, inertia_margin)
        rejection = math.inf
        if result.get('stable'):
            rejection = result['disturbance_gain_peak'] if disturbance_frequency is None \
                else result['disturbance_gain_at_load_frequency']
        candidates.append(dict(result, variant=variant, observer_bandwidth=w_o,
                               control_bandwidth=w_c, rejection=rejection, ok=ok,
                               reason=reason))
    candidates.sort(key=lambda c: (not c['ok'], c['rejection']))
    return candidates


def params_text(candidate, mode, rate, model, header=(), settings=None) -> str:
    """Return a ``controller_node`` params file of ``candidate`` (variant, bandwidths, model)."""
    lines = [f'# {line}' for line in header]
    lines += ['/**:', '  ros__parameters:', f'    mode: {mode}',
              f'    controller: {candidate["variant"]}', f'    rate: {float(rate)!r}',
              f'    observer_bandwidth: {candidate["observer_bandwidth"]!r}',
              f'    control_bandwidth: {candidate["control_bandwidth"]!r}']
    lines += [f'    {name}: {value!r}' if not isinstance(value, str) else f'    {name}: {value}'
              for name, value in (settings or {}).items()]
    lines += [f'    model.{n}: {getattr(model, n)!r}' for n in SEA_FIELDS]
    return '\n'.join(lines) + '\n'


def _fmt(value, digits=4):
    if value is None:
        return '-'
    if isinstance(value, list):
        return '[' + ', '.join(_fmt(v, 3) for v in value) + ']'
    return f'{value:.{digits}g}'


def candidate_table(candidates, top) -> str:
    """Return the ranked Markdown table of the first ``top`` candidates."""
    lines = ['| rank | variant | ω_o [rad/s] | ω_c [rad/s] | rejection | noise τ [N m] | '
             'PM [deg] | Ms | I_L factor | passes |', '|---|' * 1 + '---|' * 9]
    for i, c in enumerate(candidates[:top], 1):
        lines.append(f'| {i} | {c["variant"]} | {c["observer_bandwidth"]:.4g} | '
                     f'{c["control_bandwidth"]:.4g} | {_fmt(c["rejection"])} | '
                     f'{_fmt(c.get("noise_torque_rms"))} | {_fmt(c.get("phase_margin_deg"))}'
                     f' | {_fmt(c.get("sensitivity_peak"))} | '
                     f'{_fmt(c.get("stable_I_L_factor"))} | '
                     f'{"yes" if c["ok"] else "no: " + c["reason"]} |')
    return '\n'.join(lines)


def _range(text, flag):
    try:
        lo, hi = (float(v) for v in text.split(':'))
    except ValueError:
        raise InputError(f'{flag} {text!r}: expected LO:HI in rad/s') from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
        raise InputError(f'{flag} {text!r}: need 0 < LO < HI, finite')
    return lo, hi


def _positive(value, flag, minimum=0.0, strict=True):
    if not math.isfinite(value) or (value <= minimum if strict else value < minimum):
        raise InputError(f'{flag} {value!r}: must be a finite number '
                         f'{">" if strict else ">="} {minimum:g}')
    return value


HELD_SETTINGS = ('feedforward_cutoff', 'q_filter_cutoff', 'tdc_inertia', 'torque_limit',
                 'torque_rate_limit', 'eso_form')
"""Controller settings ``--setting`` may hold fixed (the bandwidths are searched)."""


def _settings(specs, mode):
    """Parse ``--setting NAME=VALUE`` items into checked ``ControllerConfig`` fields."""
    out = {}
    for spec in specs:
        name, sep, text = spec.partition('=')
        name = name.strip()
        if not sep or name not in HELD_SETTINGS:
            raise InputError(f'--setting {spec!r}: expected NAME=VALUE with NAME one of '
                             f'{", ".join(HELD_SETTINGS)}')
        if name == 'eso_form':
            out[name] = text.strip()
        else:
            try:
                out[name] = float(text)
            except ValueError:
                raise InputError(f'--setting {spec!r}: the value must be a number') from None
    try:
        ControllerConfig.default(mode, **out).validate()
    except ValueError as error:
        raise InputError(f'--setting: {" ".join(str(error).split())}') from None
    return out


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``sea_tune`` (every flag with its help)."""
    parser = argparse.ArgumentParser(prog='sea_tune', description=DESCRIPTION)
    parser.add_argument('--model', metavar='FILE',
                        help='params file (model.*), scenario (plant:) or mapping; default '
                             'Table 1')
    mode, rate = setting('mode'), setting('rate')
    parser.add_argument('--mode', choices=mode.choices, default=mode.default,
                        help=f'control mode (default {mode.default})')
    parser.add_argument('--controller', action='append', metavar='NAME',
                        help='variant to consider (repeatable; default every variant of '
                             'the mode)')
    parser.add_argument('--rate', type=float, default=rate.default,
                        help=f'control rate [{rate.unit}]')
    parser.add_argument('--noise-std-deg', type=float, nargs='+', default=[1.14],
                        metavar='DEG', help='measurement noise std [deg]: one value for '
                                            'both angles or motor and load')
    parser.add_argument('--max-torque-noise', type=float, required=True, metavar='NM',
                        help='budget of the motor torque noise [N m RMS]')
    parser.add_argument('--min-phase-margin', type=float, default=30.0, metavar='DEG',
                        help='budget of |phase margin| at the motor torque [deg] (30)')
    parser.add_argument('--inertia-margin', type=float, default=2.0, metavar='M',
                        help='the stable I_L factor range must contain [1/M, M] (2)')
    parser.add_argument('--observer-range', metavar='LO:HI',
                        help='omega_o search range [rad/s]')
    parser.add_argument('--control-range', metavar='LO:HI',
                        help='omega_c search range [rad/s]')
    parser.add_argument('--points', type=int, default=10,
                        help='grid points per bandwidth (10)')
    parser.add_argument('--disturbance-frequency', type=float, metavar='RAD_S',
                        help='rank by |output/tau_L| at this frequency (default its peak)')
    parser.add_argument('--setting', action='append', metavar='NAME=VALUE',
                        help='hold another controller setting (repeatable), e.g. '
                             'feedforward_cutoff=40')
    parser.add_argument('--top', type=int, default=10, help='rows of the ranked table (10)')
    parser.add_argument('--out', metavar='PARAMS.yaml',
                        help='write the best candidate as a controller_node params file')
    parser.add_argument('--jobs', type=int, default=None, metavar='N',
                        help='worker processes (default the number of CPUs)')
    add_version_argument(parser)
    return parser


def run(args, out=None):
    """Do what the parsed ``args`` ask; return the ranked candidates."""
    out = out or sys.stdout
    if args.out:
        check_output_file(args.out, '--out')
    noise = list(args.noise_std_deg)
    if len(noise) not in (1, 2):
        raise InputError(f'--noise-std-deg {noise}: one or two values')
    for value in noise:
        _positive(value, '--noise-std-deg', strict=False)
    noise = noise * 2 if len(noise) == 1 else noise
    _positive(args.rate, '--rate')
    _positive(args.max_torque_noise, '--max-torque-noise')
    _positive(args.min_phase_margin, '--min-phase-margin', strict=False)
    _positive(args.inertia_margin, '--inertia-margin', minimum=1.0, strict=False)
    if args.points < 2 or args.points > 100:
        raise InputError(f'--points {args.points}: between 2 and 100')
    if args.top < 1:
        raise InputError(f'--top {args.top}: must be >= 1')
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f'--jobs {args.jobs}: must be >= 1')
    if args.disturbance_frequency is not None:
        _positive(args.disturbance_frequency, '--disturbance-frequency', strict=False)
    feedback = [v for v in VARIANTS[args.mode] if v != 'open_loop']   # open loop: no tuning
    variants = args.controller or feedback
    for name in variants:
        if name not in feedback:
            raise InputError(f'--controller {name!r}: not a {args.mode} controller; choose '
                             f'from {", ".join(feedback)}')
    observer = _range(args.observer_range, '--observer-range') if args.observer_range else None
    control = _range(args.control_range, '--control-range') if args.control_range else None
    settings = _settings(args.setting or (), args.mode)
    model = read_model(args.model) if args.model else SeaParameters()
    candidates = tune(model, args.mode, variants, args.rate, noise, args.max_torque_noise,
                      args.min_phase_margin, args.inertia_margin, observer, control,
                      args.points, args.disturbance_frequency, args.jobs, settings)
    undesignable = [c for c in candidates if 'design_error' in c]
    if candidates and len(undesignable) == len(candidates):
        first = undesignable[0]
        raise InputError(f'{args.model or "the Table 1 model"}: no candidate can be designed '
                         f'({len(candidates)} tried): {first["variant"]} with omega_o '
                         f'{first["observer_bandwidth"]:.4g}, omega_c '
                         f'{first["control_bandwidth"]:.4g} rad/s: {first["design_error"]}')
    passing = sum(c['ok'] for c in candidates)
    print(f'# sea_tune: {args.mode}, {args.rate:g} Hz, noise {noise} deg; budgets: torque '
          f'noise <= {args.max_torque_noise:g} N m, |PM| >= {args.min_phase_margin:g} deg, '
          f'I_L factor [1/{args.inertia_margin:g}, {args.inertia_margin:g}]; '
          f'{passing} of {len(candidates)} candidates pass', file=out)
    print(candidate_table(candidates, args.top), file=out)
    if not passing:
        raise InputError('no candidate meets the budgets (loosen them or widen the ranges)')
    if args.out:
        best = candidates[0]
        header = [f'tuned by sea_tune: {best["variant"]}, predicted torque noise '
                  f'{best["noise_torque_rms"]:.4g} N m RMS at {noise} deg, |PM| '
                  f'{abs(best["phase_margin_deg"] or 0.0):.3g} deg, rejection '
                  f'{best["rejection"]:.4g}, stable I_L factor {best["stable_I_L_factor"]}']
        write_text(args.out, params_text(best, args.mode, args.rate, model, header, settings),
                   '--out')
        print(f'wrote {args.out}', file=out)
    return candidates


def main(argv=None):
    """Console entry point of ``sea_tune``."""
    args = build_parser().parse_args(argv)
    return run_cli('sea_tune', lambda: run(args) and None)


if __name__ == '__main__':
    sys.exit(main())
