"""
Benchmark: the offline K-actuator runner against K single-actuator runs (issue 12).

``run_multi_scenario`` steps K plants and one batched ControllerBank; the baseline is K calls
of ``run_scenario``, one per actuator, measured in the same run. The actuators cycle through
the three of ``config/scenarios/leg_three_actuators.yaml`` (hip, knee, ankle: two position,
one force mode), renamed ``hip0, knee0, ankle0, hip1, ...``; no noise-free twin in either.

Run: ``.venv/bin/python benchmarks/bench_multi_offline.py [--repeats 5] [--duration 1.0]``.
Prints medians of repeats [s of wall time] and their ratio.
"""
import argparse
from dataclasses import replace
from pathlib import Path
import statistics
import sys
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sea_adrc_ros.core.scenario import load_multi_scenario  # noqa
from sea_adrc_ros.core.runner import run_multi_scenario, run_scenario  # noqa

LEG = ROOT / 'config' / 'scenarios' / 'leg_three_actuators.yaml'


def scenario_of(k, duration):
    """Return a K-actuator scenario of ``duration`` [s]: the leg's actuators, cycled."""
    leg = load_multi_scenario(LEG).with_duration(duration)
    cases = tuple(replace(leg.actuators[i % 3], name=f'{leg.actuators[i % 3].name}{i // 3}')
                  for i in range(k))
    return replace(leg, name=f'leg_x{k}', actuators=cases)


def median_wall(function, repeats):
    """Return the median wall time [s] of ``repeats`` calls of ``function``."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        samples.append(time.perf_counter() - start)
    return statistics.median(samples)


def main():
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--duration', type=float, default=1.0, help='simulated time [s]')
    parser.add_argument('--sizes', type=int, nargs='+', default=[1, 3, 12])
    args = parser.parse_args()
    print(f'{"K":>4}{"steps":>8}{"multi s":>10}{"K x single s":>14}{"ratio":>8}'
          f'{"us/step/actuator":>18}')
    for k in args.sizes:
        multi = scenario_of(k, args.duration)
        run_multi_scenario(multi, clean_twin=False)              # warm-up

        def run_multi(multi=multi):
            run_multi_scenario(multi, clean_twin=False)

        def run_singles(multi=multi):
            for case in multi.actuators:
                run_scenario(case.scenario, case.variant, clean_twin=False)

        together = median_wall(run_multi, args.repeats)
        apart = median_wall(run_singles, args.repeats)
        print(f'{k:>4}{multi.steps:>8}{together:>10.3f}{apart:>14.3f}{together / apart:>8.2f}'
              f'{together / multi.steps / k * 1e6:>18.1f}')


if __name__ == '__main__':
    main()
