"""
``sea_sim``: run a scenario's controllers offline (no ROS), print metrics, write CSV/PNG.

Usage::

    sea_sim SCENARIO.yaml [--controller NAME]... [--rate HZ] [--seed N]
            [--csv OUT.csv] [--plot OUT.png] [--report DIR] [--design]

The CSV has one row per control step and controller; the ``controller`` column names it.

A K-actuator scenario (a top-level ``actuators:`` list, :mod:`sea_adrc_ros.core.scenario`) runs
all its actuators together (:func:`~sea_adrc_ros.core.runner.run_multi_scenario`); the
metrics are printed per actuator, and ``--csv``/``--plot`` write one file per actuator,
``OUT_<actuator>.csv`` / ``OUT_<actuator>.png`` (labels ``<actuator>/<variant>``).
``--report DIR`` writes report.md with one panel group per actuator. Each actuator runs its
block's ``variant`` and ``seed``, so ``--controller`` and ``--seed`` do not apply there.
"""
import argparse
from pathlib import Path
import sys

from ..core.errors import add_version_argument, check_output_file, help_line, InputError
from ..core.errors import one_line, output_file, run_cli
from ..core.metrics import format_metric, METRIC_LABELS
from ..core.record import write_csv
from ..core.runner import run_multi_scenario, run_scenario
from ..core.scenario import is_multi_actuator_file, load_multi_scenario, load_scenario
from ..core.settings import ALL_VARIANTS

__all__ = ['build_parser', 'check_variants', 'main', 'format_metrics_table', 'seed_argument',
           'actuator_output_path']


def format_metrics_table(name, rows, first_column='controller'):
    """
    Format a fixed-width table: ``rows`` is a list of ``(controller, metrics)``.

    ``first_column`` titles the label column (``'actuator/controller'`` for a K-actuator
    run); it is at least 12 characters wide, wider for longer labels.
    """
    width = max([12, len(first_column) + 1] + [len(label) + 1 for label, _ in rows])
    header = f'{first_column:<{width}}' + ''.join(f'{label:>12}' for _, label in METRIC_LABELS)
    lines = [f'scenario {name}', header, '-' * len(header)]
    for controller, metrics in rows:
        cells = ''.join(f'{format_metric(metrics.get(key)):>12}' for key, _ in METRIC_LABELS)
        lines.append(f'{controller:<{width}}' + cells)
    return '\n'.join(lines)


def actuator_output_path(path, actuator):
    """
    Return an actuator's output file for ``--csv``/``--plot``: ``run.csv`` -> ``run_hip.csv``.

    Parameters
    ----------
    path : str or Path
        The path given on the command line.
    actuator : str
        The actuator name.

    Returns
    -------
    Path
        The same folder and suffix, ``_<actuator>`` after the stem.

    """
    path = Path(path)
    return path.with_name(f'{path.stem}_{actuator}{path.suffix}')


def seed_argument(text):
    """Parse ``--seed``: an integer in [0, 2**31) (argparse type)."""
    try:
        seed = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f'not an integer: {text!r}') from None
    if not 0 <= seed < 2 ** 31:
        raise argparse.ArgumentTypeError(f'must be in [0, 2**31), got {seed}')
    return seed


def check_variants(scenario, variants):
    """
    Check ``--controller`` names against the scenario's mode before any run.

    Raises
    ------
    InputError
        Naming the first variant that is not a controller of the scenario's mode.

    """
    for variant in variants:
        if variant not in ALL_VARIANTS[scenario.mode]:
            raise InputError(f'--controller {variant}: not a {scenario.mode} controller; '
                             f'choose from {list(ALL_VARIANTS[scenario.mode])}')
    return list(variants)


DESIGN_ERRORS = (ValueError, ArithmeticError)
"""What a design that cannot be done raises (``DesignError`` is a ``ValueError``)."""


def check_designs(source, cases):
    """
    Design every controller of a run before it starts; one that cannot be designed is bad input.

    Parameters
    ----------
    source : str
        The scenario file, for the message.
    cases : iterable of (str, ControllerConfig)
        A name (the variant, or actuator/variant) and its configuration.

    Raises
    ------
    InputError
        Naming the file, the controller and the design error (an arithmetic error of a
        degenerate model, such as ``N`` = 1e-300, included).

    """
    from ..core.controllers import SeaController
    for name, config in cases:
        try:
            SeaController(config)
        except DESIGN_ERRORS as error:
            raise InputError(f'{source}: {name} cannot be designed: {one_line(error)}') \
                from None


def build_parser():
    """Return the argument parser of ``sea_sim``."""
    parser = argparse.ArgumentParser(prog='sea_sim', description=help_line(__doc__))
    add_version_argument(parser)
    parser.add_argument('scenario', help='scenario YAML (see config/scenarios/)')
    parser.add_argument('--controller', action='append', default=None,
                        help="controller variant (repeatable; default: the scenario's list)")
    parser.add_argument('--rate', type=float, default=None,
                        help="control rate [Hz] (default: the scenario's)")
    parser.add_argument('--seed', type=seed_argument, default=None,
                        help="noise seed, 0 <= N < 2**31 (default: the scenario's)")
    parser.add_argument('--csv', default=None,
                        help='write the per-step CSV here (replaced if it exists)')
    parser.add_argument('--plot', default=None, help='write the paper-style PNG figure here')
    parser.add_argument('--report', default=None, metavar='DIR',
                        help='write report.md, metrics.json and figures/ here (one panel '
                             'group per actuator of a K-actuator scenario)')
    parser.add_argument('--design', action='store_true',
                        help='also print each design: observer gains, u_d, N_x/N_u')
    return parser


def main(argv=None):
    """Console entry point of ``sea_sim``: exit code 0, or 1 and one line on bad input."""
    args = build_parser().parse_args(argv)
    return run_cli('sea_sim', lambda: _run(args))


def _run(args):
    if is_multi_actuator_file(args.scenario):
        return _run_multi(args)
    scenario = load_scenario(args.scenario)
    if args.rate is not None:
        try:
            scenario = scenario.with_rate(args.rate)
        except InputError as error:
            raise InputError(f'--rate: {error}') from None
    variants = check_variants(scenario, args.controller or list(scenario.controllers))
    check_designs(args.scenario, [(v, scenario.controller_config(v)) for v in variants])
    # outputs are checked before the run, not after it
    for flag, path in (('--csv', args.csv), ('--plot', args.plot)):
        if path is not None:
            check_output_file(path, flag)
    if args.report is not None:
        from .report import check_output_folder
        check_output_folder(args.report, '--report')
    results = []
    for variant in variants:
        print(f'running {scenario.name} / {variant} ({scenario.steps} steps at '
              f'{scenario.rate:g} Hz)', file=sys.stderr, flush=True)
        results.append(run_scenario(scenario, variant, seed=args.seed))
    print(format_metrics_table(scenario.name, [(r.controller, r.metrics) for r in results]))
    if args.design:
        from ..core.controllers import SeaController
        from ..core.summary import design_summary
        for variant in variants:
            print(design_summary(SeaController(scenario.controller_config(variant))))
    for r in results:
        print(f'{r.controller}: {scenario.steps} steps in {r.wall_time:.3f} s wall, real-time '
              f'factor {scenario.duration / max(r.wall_time, 1e-12):.1f}x', file=sys.stderr)
    if args.csv:
        with output_file(args.csv, '--csv') as temporary:
            write_csv(temporary, results)
        print(f'wrote {args.csv}', file=sys.stderr)
    if args.plot:
        from .plotting import plot_runs
        plot_runs(results, args.plot, title=scenario.name, what='--plot')
        print(f'wrote {args.plot}', file=sys.stderr)
    if args.report:
        _write_report({scenario.name: results}, args.report, scenario.name)
    return 0


def _write_report(groups, folder, title):
    from .report import write_actuator_report
    write_actuator_report(groups, folder, title,
                          progress=lambda line: print(line, file=sys.stderr))
    print(f'wrote {Path(folder) / "report.md"}', file=sys.stderr)


def _run_multi(args):
    """Run a K-actuator scenario: one bank of K controllers, outputs per actuator."""
    multi = load_multi_scenario(args.scenario)
    for flag, value, key in (('--controller', args.controller, 'variant'),
                             ('--seed', args.seed, 'seed')):
        if value is not None:
            raise InputError(f'{flag}: {args.scenario} is a K-actuator scenario; each '
                             f'actuator has its own {key} (in its block under actuators:)')
    if args.rate is not None:
        try:
            multi = multi.with_rate(args.rate)
        except InputError as error:
            raise InputError(f'--rate: {error}') from None
    check_designs(args.scenario, [(f'{c.name}/{c.variant}',
                                   c.scenario.controller_config(c.variant))
                                  for c in multi.actuators])
    for flag, path in (('--csv', args.csv), ('--plot', args.plot)):
        for name in multi.names if path is not None else ():
            check_output_file(actuator_output_path(path, name), flag)
    if args.report is not None:
        from .report import check_output_folder
        check_output_folder(args.report, '--report')
    print(f'running {multi.name}: {len(multi.actuators)} actuators '
          f'({", ".join(f"{c.name}/{c.variant}" for c in multi.actuators)}), {multi.steps} '
          f'steps at {multi.rate:g} Hz', file=sys.stderr, flush=True)
    records = run_multi_scenario(multi)
    print(format_metrics_table(multi.name, [(r.label, r.metrics) for r in records.values()],
                               first_column='actuator/controller'))
    if args.design:
        from ..core.controllers import SeaController
        from ..core.summary import design_summary
        for case in multi.actuators:
            print(f'actuator {case.name}:')
            print(design_summary(SeaController(case.scenario.controller_config(case.variant))))
    wall = next(iter(records.values())).wall_time
    print(f'{len(records)} actuators: {multi.steps} steps in {wall:.3f} s wall, real-time '
          f'factor {multi.duration / max(wall, 1e-12):.1f}x', file=sys.stderr)
    for name, record in records.items():
        if args.csv:
            with output_file(actuator_output_path(args.csv, name), '--csv') as temporary:
                write_csv(temporary, [record])
            print(f'wrote {actuator_output_path(args.csv, name)}', file=sys.stderr)
        if args.plot:
            from .plotting import plot_runs
            plot_runs([record], actuator_output_path(args.plot, name),
                      title=f'{multi.name}: {name}', what='--plot')
            print(f'wrote {actuator_output_path(args.plot, name)}', file=sys.stderr)
    if args.report:
        _write_report({name: [record] for name, record in records.items()}, args.report,
                      multi.name)
    return 0


if __name__ == '__main__':
    sys.exit(main())
