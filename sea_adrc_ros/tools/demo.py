"""
The closed-loop demo (``make demo``): every paper scenario through the ROS nodes, recorded.

For each scenario in ``config/scenarios/`` and each controller it lists, the plant, controller,
setpoint and recorder nodes run in one executor in lockstep (``sea_adrc_ros.tools.bringup``)
and the run is recorded to ``OUT/bags/<scenario>/<controller>.mcap``. Then ``sea_report`` turns the
bags into ``OUT/report/report.md`` with one paper-style figure per scenario, whose path is
printed last.

Usage: ``python -m sea_adrc_ros.tools.demo [--out out/demo] [--scenario NAME]...
[--duration S]``
"""
import argparse
import os
from pathlib import Path
import shutil
import sys
import time

from sea_adrc_ros.core.errors import add_version_argument, help_line

__all__ = ['main', 'scenario_dir']


def scenario_dir() -> Path:
    """``config/scenarios`` of the source tree, else of the installed package (ament index)."""
    here = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('sea_adrc_ros')) / 'config' / 'scenarios'


def main(argv=None):
    """Run the demo; returns the process exit code."""
    parser = argparse.ArgumentParser(prog='sea_demo', description=help_line(__doc__))
    add_version_argument(parser)
    parser.add_argument('--out', default='out/demo', help='output folder (bags/, report/)')
    parser.add_argument('--scenario', action='append', default=None,
                        help='only these scenarios (repeatable; default: all)')
    parser.add_argument('--duration', type=float, default=None,
                        help="simulated time per run [s] (default: the scenario's)")
    args = parser.parse_args(argv)
    if args.duration is not None and not 0.0 < args.duration < float('inf'):
        print(f'sea_demo: error: --duration must be a positive number of seconds, got '
              f'{args.duration:g}', file=sys.stderr)
        return 1

    from sea_adrc_ros.ros.domain import DomainIdError, isolate_environment
    try:
        # an unused, locked domain (unless ROS_DOMAIN_ID is set), discovery on this host only:
        # another ROS graph on the machine cannot change the results (and a foreign
        # publisher on the run's topics stops it: bringup.ForeignGraphError)
        domain_id = isolate_environment()
    except DomainIdError as error:
        print(f'sea_demo: error: {error}', file=sys.stderr)
        return 1
    from sea_adrc_ros.tools.bringup import run_ros_scenario
    from sea_adrc_ros.core.scenario import load_scenario
    from sea_adrc_ros.tools.report import make_report

    out = Path(args.out)
    bags_dir = out / 'bags'
    if bags_dir.exists():
        shutil.rmtree(bags_dir)
    files = sorted(scenario_dir().glob('*.yaml'))
    scenarios = [load_scenario(f) for f in files]
    if args.scenario:
        scenarios = [s for s in scenarios if s.name in args.scenario]
        if not scenarios:
            print(f'sea_demo: no scenario named {args.scenario}', file=sys.stderr)
            return 2
    total = sum(len(s.controllers) for s in scenarios)
    print(f'sea_adrc_ros demo: {len(scenarios)} scenarios, {total} ROS runs (plant, controller, '
          f'setpoint and recorder nodes in one executor, lockstep, ROS domain {domain_id}, '
          f'discovery {os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]}), bags in {bags_dir}',
          flush=True)
    bags, started = [], time.monotonic()
    for i, scenario in enumerate(scenarios, 1):
        parts = []
        for variant in scenario.controllers:
            bag = bags_dir / scenario.name / f'{variant}.mcap'
            try:
                # WARN: the nodes' start-up INFO lines would bury the progress lines
                result = run_ros_scenario(scenario, variant, duration=args.duration,
                                          record=str(bag), log_level='warn')
            except Exception as error:   # report which run failed, keep the exit code
                print(f'sea_demo: {scenario.name}/{variant} failed: {error}', file=sys.stderr)
                return 1
            m = result.metrics
            sim = result.steps / scenario.rate
            parts.append(f'{variant} rms {m["rms_error"]:.4g}'
                         f'{" DIVERGED" if m["diverged"] else ""} '
                         f'({sim / max(result.wall_time, 1e-9):.1f}x)')
            bags.append(bag)
        print(f'[{i}/{len(scenarios)}] {scenario.name} ({scenario.mode}): ' + '; '.join(parts),
              flush=True)
    report_dir = out / 'report'
    make_report(bags, report_dir, progress=None)
    print(f'{total} runs in {time.monotonic() - started:.0f} s; report: '
          f'{(report_dir / "report.md").resolve()}', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
