"""
Lockstep real-time factor of the full ROS loop (plant + controller + setpoint, one executor).

Prints the median of repeats of simulated time / wall time at 1 kHz for each executor, with
and without the CSV logger, next to the offline runner (no ROS) in the same run.
Target: >= 10x real time at 1 kHz.
"""
from dataclasses import replace
import os
import statistics
import sys

from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REPEATS = int(os.environ.get('BENCH_REPEATS', 3))
DURATION = float(os.environ.get('BENCH_DURATION', 2.0))
DOMAIN = int(os.environ.get('BENCH_DOMAIN', 150))


def main():
    scenario = replace(load_scenario(os.path.join(ROOT, 'config', 'scenarios',
                                                  'force_nominal.yaml')), duration=DURATION)
    variant = 'model_eso'
    offline = statistics.median(DURATION / run_scenario(scenario, variant).wall_time
                                for _ in range(REPEATS))
    print(f'lockstep, {scenario.name}/{variant}, {DURATION:g} s simulated at '
          f'{scenario.rate:g} Hz, median of {REPEATS}')
    print(f'  offline runner (no ROS)              RTF {offline:8.1f}x')
    rows = []
    for executor in ('events', 'single_threaded'):
        for sim_time in (True, False):
            for log in (True, False):
                rtf = []
                for _ in range(REPEATS):
                    r = run_ros_scenario_nolog(scenario, variant, executor, sim_time, log)
                    rtf.append(DURATION / r)
                med = statistics.median(rtf)
                rows.append((executor, sim_time, log, med))
                print(f'  ROS {executor:15s} sim_time={sim_time!s:5s} logger={log!s:5s} '
                      f'RTF {med:8.1f}x  ({med / offline:.3f} of offline)', flush=True)
    best = max(rows, key=lambda r: r[3])
    print(f'best: {best[0]} sim_time={best[1]} logger={best[2]}: {best[3]:.1f}x '
          f'(target >= 10x: {"met" if best[3] >= 10 else "NOT met"})')
    return 0


def run_ros_scenario_nolog(scenario, variant, executor, sim_time, log):
    """Wall time [s] of one lockstep run (without the logger if ``log`` is False)."""
    import rclpy
    from rclpy.context import Context
    from sea_adrc_ros.tools.bringup import compose
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        comp = compose(scenario, variant, ctx, log=log, executor=executor, sim_time=sim_time)
        try:
            return comp.run()
        finally:
            comp.destroy()
    finally:
        rclpy.try_shutdown(context=ctx)


if __name__ == '__main__':
    sys.exit(main())
