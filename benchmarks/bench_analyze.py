"""
Benchmark: closed-loop analyses per second (sea_analyze's sweep), designs included.

1000 configurations (``--configurations``): force_nominal's five variants and
position_nominal's four, over a grid of observer and control bandwidths, each designed
(``SeaController``) and analysed (``core.lti.analyze``: margins, bandwidth, rejection,
Lyapunov noise, the stable I_L and k factor ranges, force criteria). Prints the wall time
with the worker pool (``--jobs``, default the CPUs), the per-configuration split between
design and analysis, and a serial baseline of the first ``--baseline`` configurations
measured in the same run. Target (issue 11): 1000 configurations in <= 10 s on 2 cores.
"""
import argparse
import math
import os
from pathlib import Path
import statistics
import sys
import time

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')    # before numpy: one BLAS thread each
os.environ.setdefault('OMP_NUM_THREADS', '1')

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sea_adrc_ros.core.lti import profile_load_frequency  # noqa: E402
from sea_adrc_ros.core.scenario import load_scenario  # noqa: E402
from sea_adrc_ros.tools.analyze import analyze_configurations, configuration  # noqa: E402

# CPU time rather than wall time is the figure on a shared machine: the wall time of a pool
# on 2 cores under a load average of 10 says more about the load than about the analysis.


def tasks_for(count):
    """Return ``count`` analysis tasks spread over both modes and every variant."""
    tasks = []
    for name in ('force_nominal', 'position_nominal'):
        sc = load_scenario(ROOT / 'config' / 'scenarios' / f'{name}.yaml')
        variants = {'force': ('ladrc', 'model_eso', 'split_eso', 'dob', 'tdc'),
                    'position': ('eladrc', 'gpio', 'gpio_steady', 'model_eso')}[sc.mode]
        share = math.ceil(count / 2 / len(variants))
        side = math.ceil(math.sqrt(share))
        observer = [20.0 + 180.0 * i / max(1, side - 1) for i in range(side)]
        control = [5.0 + (15.0 if sc.mode == 'force' else 25.0) * i / max(1, side - 1)
                   for i in range(side)]
        for variant in variants:
            grid = [(o, c) for o in observer for c in control][:share]
            for w_o, w_c in grid:
                config, plant = configuration(sc, variant, {'observer_bandwidth': w_o,
                                                            'control_bandwidth': w_c})
                tasks.append((config, plant, (1.14, 1.14),
                              profile_load_frequency(sc.load_torque), True))
    return tasks[:count]


def main(argv=None):
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument('--configurations', type=int, default=1000)
    parser.add_argument('--jobs', type=int, default=os.cpu_count() or 1)
    parser.add_argument('--baseline', type=int, default=40,
                        help='configurations analysed serially for the baseline')
    parser.add_argument('--repeats', type=int, default=1)
    args = parser.parse_args(argv)
    tasks = tasks_for(args.configurations)
    serial = tasks[:args.baseline]
    start = time.perf_counter()
    analyze_configurations(serial, jobs=1)
    serial_each = (time.perf_counter() - start) / max(1, len(serial))
    walls, cpus, done = [], [], None
    for _ in range(args.repeats):
        before = os.times()
        start = time.perf_counter()
        done = analyze_configurations(tasks, jobs=args.jobs)
        walls.append(time.perf_counter() - start)
        after = os.times()                 # the pool's workers are reaped: their CPU counts
        cpus.append(sum(getattr(after, f) - getattr(before, f) for f in
                        ('user', 'system', 'children_user', 'children_system')))
    wall = statistics.median(walls)
    design = [d for _, d, _ in done]
    analysis = [a for _, _, a in done]
    errors = sum('design_error' in r for r, _, _ in done)
    unstable = sum(r.get('stable') is False for r, _, _ in done)
    print(f'configurations: {len(tasks)} ({errors} not designable, {unstable} unstable '
          'loops), jobs: {}'.format(args.jobs))
    print(f'wall time: {wall:.2f} s (median of {len(walls)}), {len(tasks) / wall:.0f} '
          f'configurations/s; target 1000 in <= 10 s')
    print(f'per configuration (worker time): design median {statistics.median(design) * 1e3:.2f}'
          f' ms (mean {statistics.mean(design) * 1e3:.2f}), analysis median '
          f'{statistics.median(analysis) * 1e3:.2f} ms (mean '
          f'{statistics.mean(analysis) * 1e3:.2f})')
    cpu = statistics.median(cpus)
    print(f'CPU time (main + workers, worker start-up included): {cpu:.2f} s = '
          f'{cpu / len(tasks) * 1e3:.2f} ms per configuration -> {cpu / args.jobs:.2f} s on '
          f'{args.jobs} idle cores (the wall time above is inflated by other load: '
          f'load average {os.getloadavg()[0]:.1f})')
    print(f'serial baseline (same run, first {len(serial)}): {serial_each * 1e3:.2f} ms per '
          f'configuration -> {serial_each * len(tasks):.2f} s for all; pool speed-up '
          f'{serial_each * len(tasks) / wall:.2f}x')
    return 0


if __name__ == '__main__':
    sys.exit(main())
