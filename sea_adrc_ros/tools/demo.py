"""
The closed-loop demo (``make demo``): every paper scenario through the ROS nodes, recorded.

For each scenario in ``config/scenarios/`` and each controller it lists, the plant, controller,
setpoint and recorder nodes run in one executor in lockstep (``sea_adrc_ros.tools.bringup``)
and the run is recorded to ``OUT/bags/<scenario>/<controller>.mcap``. The identification step
(issue 10, docs/identification.md) then fits the plant of ``identify_open_loop`` from its bag
(``OUT/identified.yaml``, a controller_node params file) and runs ``model_eso`` on
``force_nominal``'s task against that plant twice, with Table 1 and with the identified model
(scenarios ``identified_table_1`` and ``identified_model``). A K-actuator scenario
(``leg_three_actuators``, issue 12) runs through the K-form nodes, is recorded to
``OUT/bags/<scenario>/actuators.mcap``, checked against the offline runner and reported with
one panel group per actuator in ``OUT/report/<scenario>/report.md``. Then ``sea_report`` turns
the bags into ``OUT/report/report.md`` with one paper-style figure per scenario (and links to
the K-actuator reports), whose path is printed last.

Usage: ``python -m sea_adrc_ros.tools.demo [--out out/demo] [--scenario NAME]...
[--duration S]``
"""
import argparse
import os
from pathlib import Path
import shutil
import sys
import time

import numpy as np
from sea_adrc_ros.core.errors import (add_version_argument, help_line, InputError, run_cli,
                                      write_text)

__all__ = ['main', 'scenario_dir', 'identification_step', 'multi_step']


def scenario_dir() -> Path:
    """``config/scenarios`` of the source tree, else of the installed package (ament index)."""
    here = Path(__file__).resolve().parents[2] / 'config' / 'scenarios'
    if here.is_dir():
        return here
    from ament_index_python.packages import get_package_share_directory
    return Path(get_package_share_directory('sea_adrc_ros')) / 'config' / 'scenarios'


def identification_step(bag, bags_dir, out, duration=None, run=None):
    """
    Identify ``identify_open_loop``'s plant from ``bag``, then run model_eso on it twice.

    Parameters
    ----------
    bag : Path
        The recorded ``identify_open_loop`` run.
    bags_dir : Path
        Where the two model_eso runs are recorded (``<scenario>/model_eso.mcap``).
    out : Path
        Folder of ``identified.yaml``.
    duration : float, optional
        Simulated time of each model_eso run [s] (default force_nominal's).
    run : callable, optional
        ``run(scenario, variant, duration=, record=)`` (default
        :func:`~sea_adrc_ros.tools.bringup.run_ros_scenario`).

    Returns
    -------
    list of Path
        The two bags (none when the recording is too short to identify: a line says so).

    """
    from dataclasses import replace

    from sea_adrc_ros.core.identify import identify
    from sea_adrc_ros.core.params import SeaParameters
    from sea_adrc_ros.core.scenario import load_scenario
    from sea_adrc_ros.tools.identify import load_segments, params_file_text

    if run is None:
        from sea_adrc_ros.tools.bringup import run_ros_scenario as run
    try:
        segments, _ = load_segments(bag)
        fit = identify(segments, initial=SeaParameters())
    except InputError as error:
        print(f'identification skipped: {error}', flush=True)
        return []
    write_text(out / 'identified.yaml', params_file_text(fit, [bag]), '')
    truth = load_scenario(scenario_dir() / 'identify_open_loop.yaml').plant
    cells = []
    for n in fit.free:
        value = getattr(fit.params, n)
        cells.append(f'{n} {value:.4g} ({100 * (value / getattr(truth, n) - 1):+.2f} %, '
                     f'se {100 * fit.standard_errors[n] / value:.2g} %)')
    print(f'identified from {bag}: {", ".join(cells)}; {out / "identified.yaml"}', flush=True)
    task = load_scenario(scenario_dir() / 'force_nominal.yaml')
    bags, parts = [], []
    for name, model in (('identified_table_1', SeaParameters()),
                        ('identified_model', fit.params)):
        scenario = replace(task, name=name, plant=truth, controller_model=model,
                           controllers=('model_eso',),
                           description='force_nominal on the identify_open_loop plant, '
                           f'model_eso with {"Table 1" if "table" in name else "its fit"}')
        path = bags_dir / name / 'model_eso.mcap'
        result = run(scenario, 'model_eso', duration=duration, record=str(path),
                     log_level='warn')
        parts.append(f'{name} rms {result.metrics["rms_error"]:.4g}')
        bags.append(path)
    print('model_eso on the identified plant: ' + '; '.join(parts), flush=True)
    return bags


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
    # a closed standard output (| head) ends quietly; a file it cannot write: one line
    return run_cli('sea_demo', lambda: _demo(args), errors=(InputError,))


def _demo(args):
    """Run the demo of the parsed ``args``; return the exit code."""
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
    from sea_adrc_ros.core.scenario import load_any_scenario
    from sea_adrc_ros.tools.bringup import run_ros_scenario
    from sea_adrc_ros.tools.report import make_report

    out = Path(args.out)
    bags_dir = out / 'bags'
    if bags_dir.exists():
        shutil.rmtree(bags_dir)
    files = sorted(scenario_dir().glob('*.yaml'))
    read = [load_any_scenario(f) for f in files]      # K >= 1 actuators each
    multis = [r for r in read if r.k_form]
    scenarios = [r.single for r in read if not r.k_form]
    if args.scenario:
        scenarios = [s for s in scenarios if s.name in args.scenario]
        multis = [m for m in multis if m.name in args.scenario]
        if not scenarios and not multis:
            print(f'sea_demo: no scenario named {args.scenario}', file=sys.stderr)
            return 2
    total = sum(len(s.controllers) for s in scenarios) + len(multis)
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
    identified = bags_dir / 'identify_open_loop' / 'open_loop.mcap'
    if identified in bags:
        try:
            bags += identification_step(identified, bags_dir, out, duration=args.duration)
        except Exception as error:   # report which step failed, keep the exit code
            print(f'sea_demo: identification step failed: {error}', file=sys.stderr)
            return 1
    report_dir = out / 'report'
    for multi in multis:
        try:
            multi_step(multi, bags_dir, report_dir, duration=args.duration)
        except Exception as error:   # report which run failed, keep the exit code
            print(f'sea_demo: {multi.name} failed: {error}', file=sys.stderr)
            return 1
    if bags:
        make_report(bags, report_dir, progress=None)
    if multis:
        _link_multi_reports(report_dir, [m.name for m in multis])
    print(f'{total} runs in {time.monotonic() - started:.0f} s; report: '
          f'{(report_dir / "report.md").resolve()}', flush=True)
    return 0


def _link_multi_reports(report_dir, names):
    """Add a section to ``report_dir/report.md`` that links each K-actuator report."""
    report_dir.mkdir(parents=True, exist_ok=True)
    main = report_dir / 'report.md'
    text = main.read_text() if main.exists() else '# sea_adrc_ros demo report\n'
    text += '\n## Many actuators (one controller node and one plant node for K SEAs)\n\n'
    text += ''.join(f'- [{name}]({name}/report.md): one panel group per actuator\n'
                    for name in names)
    write_text(main, text, '')


def multi_step(multi, bags_dir, report_dir, duration=None):
    """
    Run a K-actuator scenario through the K-form nodes; record it; report it per actuator.

    The bag is ``bags_dir/<scenario>/actuators.mcap``; the report (one panel group per
    actuator) ``report_dir/<scenario>/report.md``. Each actuator's ROS record must equal the
    offline runner's (to 1e-9 in the angles and torques), else the step fails.
    """
    from sea_adrc_ros.core.runner import run_multi_scenario
    from sea_adrc_ros.tools.bringup import run_ros_scenario
    from sea_adrc_ros.tools.report import write_actuator_report

    if duration is not None:
        multi = multi.with_duration(duration)
    bag = bags_dir / multi.name / 'actuators.mcap'
    bag.parent.mkdir(parents=True, exist_ok=True)
    ros = run_ros_scenario(multi, record=str(bag), log_level='warn')
    offline = run_multi_scenario(multi)
    worst = max(float(np.nanmax(np.abs(ros[n].columns[c] - offline[n].columns[c])))
                for n in multi.names for c in ('tau_m', 'theta_m', 'theta_l'))
    if not worst <= 1e-9:
        raise RuntimeError(f'the ROS run differs from the offline runner by {worst:.3g}')
    parts = []
    for name, record in ros.items():
        parts.append(f'{record.label} rms {record.metrics["rms_error"]:.4g}')
    wall = next(iter(ros.values())).wall_time
    sim = next(iter(ros.values())).steps / multi.rate
    print(f'[K={len(ros)}] {multi.name}: ' + '; '.join(parts) +
          f' ({sim / max(wall, 1e-9):.1f}x; ROS = offline to {worst:.1g})', flush=True)
    target = report_dir / multi.name
    write_actuator_report({n: [r] for n, r in ros.items()}, target, multi.name)
    print(f'{multi.name}: report {(target / "report.md").resolve()}', flush=True)


if __name__ == '__main__':
    sys.exit(main())
