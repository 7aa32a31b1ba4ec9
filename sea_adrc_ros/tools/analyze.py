"""
``sea_analyze SCENARIO.yaml``: predict each controller's loop before running it.

For each variant of the scenario (or ``--controller``), the discrete closed loop of the
exact-ZOH plant and the controller as designed (:mod:`sea_adrc_ros.core.lti`): stability,
margins at the motor-torque input, bandwidth, load-torque rejection, noise RMS, the stable
``I_L`` and ``k`` factor ranges and, in force mode, torque bandwidth, impedance and passivity.
``--json`` writes them under ``controllers.<variant>.<key>``; ``--plot`` draws the Bode plots
of the loop gain, S, T and noise to torque.

``--sweep NAME=a,b,c`` or ``NAME=lo:hi:step`` (repeatable: the grid is their product) analyses
every combination, in parallel worker processes, and writes ``--csv`` (one row per
combination and variant) and, with ``--plot``, heat maps of ``--keys``. ``NAME`` is a
controller setting (``rate``, ``observer_bandwidth``, ``eso_form``, ...), a field of the
controllers' model (``model.I_L``) or of the simulated plant (``plant.I_L``).
"""
import argparse
from concurrent.futures import ProcessPoolExecutor
import csv
from dataclasses import fields
import itertools
import json
import math
import multiprocessing
import os
import sys
import time

import numpy as np

from sea_adrc_ros.core import lti
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.errors import (add_version_argument, check_output_file, InputError,
                                      output_file, run_cli, write_text)
from sea_adrc_ros.core.params import SEA_FIELDS
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS

__all__ = ['main', 'build_parser', 'parse_sweep', 'sweep_grid', 'analyze_configurations',
           'check_designed', 'configuration', 'result_table', 'DESCRIPTION', 'DEFAULT_KEYS',
           'flat_row', 'SWEEPABLE']

DESCRIPTION = ('Predict stability, margins, bandwidth, disturbance rejection, noise and '
               'robustness of each controller of a scenario from its discrete closed loop, '
               'without running it; sweep settings into a CSV and heat maps.')
"""The one-line description of ``sea_analyze --help`` (plain text, no reST)."""

CONFIG_FIELDS = tuple(f.name for f in fields(ControllerConfig)
                      if f.name not in ('mode', 'variant', 'model'))
SWEEPABLE = CONFIG_FIELDS + tuple(f'model.{n}' for n in SEA_FIELDS) \
    + tuple(f'plant.{n}' for n in SEA_FIELDS)
"""Names ``--sweep`` accepts: controller settings, controller-model and plant fields."""

DEFAULT_KEYS = ('spectral_radius', 'phase_margin_deg', 'sensitivity_peak',
                'noise_torque_rms', 'disturbance_gain_at_load_frequency')
"""Keys drawn as heat maps when ``--keys`` is not given."""

TABLE_KEYS = lti.SCALAR_KEYS + ('stable_I_L_factor', 'stable_k_factor') + lti.FORCE_KEYS


def _number_or_text(text: str):
    try:
        return float(text)
    except ValueError:
        return text.strip()


def parse_sweep(spec: str):
    """
    Parse ``NAME=a,b,c`` or ``NAME=lo:hi:step`` into ``(name, values)``.

    Raises
    ------
    InputError
        If the name is not sweepable or the values are not a list or a finite range.

    """
    name, sep, values = spec.partition('=')
    name = name.strip()
    if not sep or not values.strip():
        raise InputError(f'--sweep {spec!r}: expected NAME=a,b,c or NAME=lo:hi:step')
    if name not in SWEEPABLE:
        raise InputError(f'--sweep {name!r}: not a setting; choose one of '
                         f'{", ".join(SWEEPABLE)}')
    if ':' in values:
        parts = values.split(':')
        try:
            lo, hi, step = (float(p) for p in parts) if len(parts) == 3 else (None,) * 3
        except ValueError:
            lo = None
        if lo is None or not all(math.isfinite(v) for v in (lo, hi, step)) or step <= 0 \
                or hi < lo:
            raise InputError(f'--sweep {name}={values}: a range is lo:hi:step with finite '
                             'numbers, lo <= hi and step > 0')
        count = int(math.floor((hi - lo) / step + 1e-9)) + 1
        if count > 100000:
            raise InputError(f'--sweep {name}={values}: {count} values, more than 100000')
        out = [lo + i * step for i in range(count)]
    else:
        out = [_number_or_text(v) for v in values.split(',') if v.strip()]
    if not out:
        raise InputError(f'--sweep {name}={values}: no values')
    if name != 'eso_form' and any(isinstance(v, str) for v in out):
        raise InputError(f'--sweep {name}={values}: values must be numbers')
    if name == 'eso_form' and any(v not in ('current', 'predictor') for v in out):
        raise InputError(f'--sweep eso_form={values}: values are current or predictor')
    return name, out


def sweep_grid(sweeps):
    """Return every combination of the sweeps as a list of ``{name: value}`` (product)."""
    names = [n for n, _ in sweeps]
    if len(set(names)) != len(names):
        raise InputError(f'--sweep: a name appears twice in {names}')
    return [dict(zip(names, combo)) for combo in itertools.product(*[v for _, v in sweeps])]


def configuration(scenario, variant, changes):
    """Return ``(ControllerConfig, plant)`` of ``variant`` with the sweep ``changes`` applied."""
    rate = changes.get('rate')
    config = scenario.controller_config(variant, rate=rate)
    settings = {k: v for k, v in changes.items() if k in CONFIG_FIELDS and k != 'rate'}
    model = {k[len('model.'):]: v for k, v in changes.items() if k.startswith('model.')}
    plant_changes = {k[len('plant.'):]: v for k, v in changes.items()
                     if k.startswith('plant.')}
    if model:
        settings['model'] = config.model.replace(**model)
    if settings:
        config = config.replace(**settings)
    plant = scenario.plant.replace(**plant_changes) if plant_changes else scenario.plant
    return config, plant


def _analyze_one(task):
    """Design and analyse one configuration; return ``(result, design_s, analysis_s)``."""
    config, plant, noise, frequency, robustness = task
    start = time.perf_counter()
    try:
        controller = SeaController(config)
    except (DesignError, ValueError, ArithmeticError) as error:   # N = 1e-300: 0-division
        return {'design_error': ' '.join(str(error).split())}, \
            time.perf_counter() - start, 0.0
    designed = time.perf_counter()
    result = lti.analyze(config, plant, noise, frequency, robustness=robustness,
                         controller=controller)
    return result, designed - start, time.perf_counter() - designed


def _analyze_chunk(tasks):
    return [_analyze_one(t) for t in tasks]


def _single_threaded_numpy():
    """Keep each worker's BLAS on one thread (a pool of threaded BLAS oversubscribes)."""
    for name in ('OPENBLAS_NUM_THREADS', 'OMP_NUM_THREADS', 'MKL_NUM_THREADS'):
        os.environ.setdefault(name, '1')


def analyze_configurations(tasks, jobs=None, chunk=8):
    """
    Analyse ``tasks`` (``(config, plant, noise_std_deg, load_frequency, robustness)``).

    With ``jobs > 1`` a pool of ``jobs`` worker processes (spawned, BLAS single-threaded)
    takes chunks of ``chunk`` tasks. Returns a list of ``(result, design_s, analysis_s)``
    in task order.
    """
    jobs = jobs or os.cpu_count() or 1
    if jobs <= 1 or len(tasks) <= chunk:
        return [_analyze_one(t) for t in tasks]
    _single_threaded_numpy()
    chunks = [tasks[i:i + chunk] for i in range(0, len(tasks), chunk)]
    context = multiprocessing.get_context('spawn')
    with ProcessPoolExecutor(max_workers=jobs, mp_context=context) as pool:
        return [r for part in pool.map(_analyze_chunk, chunks) for r in part]


def flat_row(result: dict) -> dict:
    """Return a result with the ``[lo, hi]`` ranges split into ``_lo``/``_hi`` columns."""
    row = {}
    for key, value in result.items():
        if key in ('stable_I_L_factor', 'stable_k_factor'):
            row[key + '_lo'], row[key + '_hi'] = value
        elif key == 'passivity_violation_band_rad_s':
            row[key] = '' if value is None else ';'.join(f'{a:.6g}-{b:.6g}' for a, b in value)
        else:
            row[key] = value
    return row


def _cell(value) -> str:
    if value is None:
        return '-'
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if isinstance(value, float):
        return f'{value:.6g}'
    if isinstance(value, (list, tuple)):
        return '[' + ', '.join(_cell(v) for v in value) + ']'
    return str(value)


def result_table(results: dict) -> str:
    """Return a Markdown table: one row per key, one column per variant."""
    variants = list(results)
    keys = [k for k in TABLE_KEYS if any(k in results[v] for v in variants)]
    keys += sorted({k for v in variants for k in results[v]} - set(keys))
    lines = ['| key | ' + ' | '.join(variants) + ' |', '|---|' + '---|' * len(variants)]
    for key in keys:
        if key == 'passivity_violation_band_rad_s':
            cells = ['; '.join(f'{a:.4g}-{b:.4g}' for a, b in results[v].get(key) or [])
                     or '-' for v in variants]
        else:
            cells = [_cell(results[v].get(key)) for v in variants]
        lines.append(f'| {key} | ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)


def _json_value(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, (list, tuple)):
        return [_json_value(v) for v in value]
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def check_designed(source, index, done):
    """
    Refuse a run in which no configuration could be designed.

    A table of ``design_error`` rows only is no prediction: the command ends with one line
    naming the scenario file and the first design error, and exit code 1 (as ``sea_sim``
    does on the same file). Some designable configurations keep the table (and the CSV of a
    sweep), with the others' ``design_error``.

    Parameters
    ----------
    source : str
        The scenario file, for the message.
    index : list of (dict, str)
        The sweep changes and the variant of each configuration.
    done : list of (dict, float, float)
        :func:`analyze_configurations`' results, in the same order.

    Raises
    ------
    InputError
        If every result is a ``design_error``.

    """
    errors = [(changes, variant, result['design_error'])
              for (changes, variant), (result, _, _) in zip(index, done)
              if 'design_error' in result]
    if not done or len(errors) < len(done):
        return
    changes, variant, error = errors[0]
    where = f' with {changes}' if changes else ''
    others = f'; the other {len(errors) - 1} cannot be designed either' \
        if len(errors) > 1 else ''
    raise InputError(f'{source}: no controller to analyse: {variant}{where} cannot be '
                     f'designed: {error}{others}')


def _variants(scenario, requested):
    if not requested:
        return list(scenario.controllers) or list(VARIANTS[scenario.mode])
    for name in requested:
        if name not in VARIANTS[scenario.mode]:
            raise InputError(f'--controller {name!r}: not a {scenario.mode} controller; '
                             f'choose one of {", ".join(VARIANTS[scenario.mode])}')
    return list(dict.fromkeys(requested))


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of ``sea_analyze`` (every flag with its help)."""
    parser = argparse.ArgumentParser(prog='sea_analyze', description=DESCRIPTION)
    parser.add_argument('scenario', metavar='SCENARIO.yaml',
                        help='scenario file (plant, controller settings, noise, load)')
    parser.add_argument('--controller', action='append', metavar='NAME',
                        help='controller variant to analyse (repeatable; default the '
                             'list of the scenario)')
    parser.add_argument('--json', metavar='OUT.json',
                        help='write the results under controllers.<variant>.<key>')
    parser.add_argument('--plot', metavar='OUT.png',
                        help='Bode plots of loop gain, S, T and noise to torque; with '
                             '--sweep, heat maps of --keys')
    parser.add_argument('--sweep', action='append', metavar='NAME=VALUES',
                        help='NAME=a,b,c or NAME=lo:hi:step (repeatable, product grid); '
                             'NAME a controller setting, model.FIELD or plant.FIELD')
    parser.add_argument('--csv', metavar='OUT.csv',
                        help='with --sweep: one row per combination and variant')
    parser.add_argument('--keys', metavar='K1,K2',
                        help='result keys of the heat maps (default: '
                             + ','.join(DEFAULT_KEYS) + ')')
    parser.add_argument('--jobs', type=int, default=None, metavar='N',
                        help='worker processes of a sweep (default: the number of CPUs)')
    parser.add_argument('--no-robustness', action='store_true',
                        help='skip the stable I_L/k factor search (the slowest part)')
    add_version_argument(parser)
    return parser


def _check_keys(text):
    if not text:
        return list(DEFAULT_KEYS)
    keys = [k.strip() for k in text.split(',') if k.strip()]
    known = set(lti.SCALAR_KEYS) | set(lti.FORCE_KEYS) | {
        'stable_I_L_factor_lo', 'stable_I_L_factor_hi', 'stable_k_factor_lo',
        'stable_k_factor_hi', 'gain_crossover_rad_s', 'phase_crossover_rad_s'}
    unknown = [k for k in keys if k not in known]
    if unknown or not keys:
        raise InputError(f'--keys {text!r}: unknown key(s) {unknown}; choose from '
                         f'{", ".join(sorted(known))}')
    return keys


def run(args, out=None):
    """Do what the parsed ``args`` ask; return the results dict written to ``--json``."""
    out = out or sys.stdout
    if args.jobs is not None and args.jobs < 1:
        raise InputError(f'--jobs {args.jobs}: must be >= 1')
    for flag, path in (('--json', args.json), ('--plot', args.plot), ('--csv', args.csv)):
        if path:
            check_output_file(path, flag)
    if args.csv and not args.sweep:
        raise InputError('--csv: needs --sweep (the table of one scenario is --json)')
    keys = _check_keys(args.keys)
    sweeps = [parse_sweep(s) for s in args.sweep or ()]
    scenario = load_scenario(args.scenario)
    variants = _variants(scenario, args.controller)
    frequency = lti.profile_load_frequency(scenario.load_torque)
    robustness = not args.no_robustness
    grid = sweep_grid(sweeps) if sweeps else [{}]
    tasks, index = [], []
    for changes in grid:
        for variant in variants:
            try:
                config, plant = configuration(scenario, variant, changes)
            except (DesignError, ValueError) as error:
                raise InputError(f'--sweep {changes}: {" ".join(str(error).split())}') \
                    from None
            tasks.append((config, plant, scenario.noise_std_deg, frequency, robustness))
            index.append((changes, variant))
    start = time.perf_counter()
    done = analyze_configurations(tasks, jobs=args.jobs if sweeps else 1)
    wall = time.perf_counter() - start
    check_designed(args.scenario, index, done)
    document = {'scenario': scenario.name, 'mode': scenario.mode,
                'noise_std_deg': list(scenario.noise_std_deg),
                'load_frequency_rad_s': frequency}
    if not sweeps:
        results = {variant: result for (_, variant), (result, _, _) in zip(index, done)}
        document['controllers'] = {v: {k: _json_value(x) for k, x in r.items()}
                                   for v, r in results.items()}
        print(f'# {scenario.name} ({scenario.mode}): predicted closed loop', file=out)
        print(result_table(results), file=out)
        if args.plot:
            from sea_adrc_ros.tools.plotting import plot_bode
            curves = {}
            for variant in variants:
                if 'design_error' in results[variant]:
                    continue
                config, plant = configuration(scenario, variant, {})
                curves[variant] = lti.frequency_responses(config, plant)
            plot_bode(curves, args.plot, title=f'{scenario.name}: predicted loop',
                      mode=scenario.mode, what='--plot')
    else:
        rows = []
        for (changes, variant), (result, design_s, analysis_s) in zip(index, done):
            rows.append(dict(changes, variant=variant, design_s=design_s,
                             analysis_s=analysis_s, **flat_row(result)))
        document['sweep'] = [{k: _json_value(v) for k, v in r.items()} for r in rows]
        names = [n for n, _ in sweeps]
        if args.csv:
            columns = names + ['variant'] + sorted({k for r in rows for k in r}
                                                   - set(names) - {'variant'})
            with output_file(args.csv, '--csv') as temporary, \
                    open(temporary, 'w', newline='') as stream:
                writer = csv.DictWriter(stream, fieldnames=columns, restval='')
                writer.writeheader()
                for row in rows:
                    writer.writerow({k: ('' if v is None else v) for k, v in row.items()})
        if args.plot:
            from sea_adrc_ros.tools.plotting import plot_sweep
            plot_sweep(rows, sweeps, variants, keys, args.plot,
                       title=f'{scenario.name}: sweep', what='--plot')
        design = sum(d for _, d, _ in done)
        analysis = sum(a for _, _, a in done)
        print(f'{scenario.name}: {len(tasks)} configurations in {wall:.2f} s '
              f'({len(grid)} combinations x {len(variants)} variants; per configuration '
              f'design {design / len(tasks) * 1e3:.1f} ms, analysis '
              f'{analysis / len(tasks) * 1e3:.1f} ms of worker time)', file=out)
    if args.json:
        write_text(args.json, json.dumps(document, indent=2, sort_keys=True) + '\n', '--json')
    return document


def main(argv=None):
    """Console entry point of ``sea_analyze``."""
    args = build_parser().parse_args(argv)
    return run_cli('sea_analyze', lambda: run(args) and None)


if __name__ == '__main__':
    sys.exit(main())
