"""
``sea_sim``: run a scenario's controllers offline (no ROS), print metrics, write CSV/PNG.

Usage::

    sea_sim SCENARIO.yaml [--controller NAME]... [--rate HZ] [--seed N]
            [--csv OUT.csv] [--plot OUT.png] [--design]

The CSV has one row per control step and controller; the ``controller`` column names it.
"""
import argparse
import sys

from ..core.metrics import format_metric, METRIC_LABELS
from ..core.record import write_csv
from ..core.runner import run_scenario
from ..core.scenario import load_scenario

__all__ = ['main', 'format_metrics_table']


def format_metrics_table(name, rows):
    """Format a fixed-width table: ``rows`` is a list of ``(controller, metrics)``."""
    header = f"{'controller':<12}" + ''.join(f'{label:>12}' for _, label in METRIC_LABELS)
    lines = [f'scenario {name}', header, '-' * len(header)]
    for controller, metrics in rows:
        cells = ''.join(f'{format_metric(metrics.get(key)):>12}' for key, _ in METRIC_LABELS)
        lines.append(f'{controller:<12}' + cells)
    return '\n'.join(lines)


def main(argv=None):
    """Console entry point of ``sea_sim``."""
    parser = argparse.ArgumentParser(prog='sea_sim', description=__doc__.strip().split('\n')[0])
    parser.add_argument('scenario', help='scenario YAML (see config/scenarios/)')
    parser.add_argument('--controller', action='append', default=None,
                        help="controller variant (repeatable; default: the scenario's list)")
    parser.add_argument('--rate', type=float, default=None, help='control rate [Hz]')
    parser.add_argument('--seed', type=int, default=None, help='noise seed')
    parser.add_argument('--csv', default=None, help='write per-step CSV here')
    parser.add_argument('--plot', default=None, help='write the paper-style PNG figure here')
    parser.add_argument('--design', action='store_true',
                        help='also print each design: observer gains, u_d, N_x/N_u')
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.rate is not None:
            scenario = scenario.with_rate(args.rate)
        variants = args.controller or list(scenario.controllers)
        results = []
        for variant in variants:
            print(f'running {scenario.name} / {variant} ({scenario.steps} steps at '
                  f'{scenario.rate:g} Hz)', file=sys.stderr, flush=True)
            results.append(run_scenario(scenario, variant, seed=args.seed))
    except (ValueError, OSError) as error:
        print(f'sea_sim: error: {error}', file=sys.stderr)
        return 2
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
        write_csv(args.csv, results)
        print(f'wrote {args.csv}', file=sys.stderr)
    if args.plot:
        from .plotting import plot_runs
        plot_runs(results, args.plot, title=scenario.name)
        print(f'wrote {args.plot}', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
