"""
Compose the plant, controller and setpoint nodes (and optionally a recorder) in ONE executor.

``sea_bringup SCENARIO.yaml [--controller NAME]... [--csv OUT.csv] [--record PATH.mcap]``
runs a scenario (``sea_adrc_ros.core.scenario``) through the ROS nodes in lockstep; each run
is a :class:`~sea_adrc_ros.core.record.RunRecord`, so the CSV is ``sea_sim``'s (one writer).
One path for K >= 1 actuators (:func:`as_run`): a single-actuator scenario binds the
single-actuator topics and parameter names (one composition per compared controller), a
K-actuator one the array topics and ``<actuator>.<setting>`` parameters (one composition).

Who steps what (lockstep): the plant node publishes ``/clock`` = t_k and sample k; the
setpoint node answers ``/clock`` with the setpoint of sample k+1 (so the one for sample k
arrived a cycle earlier); the controller node computes on the motor/load pair stamped t_k and
publishes the command stamped t_k; the plant applies it for one exact ZOH step and publishes
sample k+1. The per-step order is the offline runner's: measure, setpoint(t_k), controller
step, plant step -- so noise-free runs agree with ``run_scenario`` to rounding.
"""
import argparse
from dataclasses import replace
import json
import os
import time
from typing import List, Optional

import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from sea_adrc_ros.core.errors import (add_version_argument, check_output_file, help_line,
                                      InputError, one_line, output_file, run_cli, USER_ERRORS)
from sea_adrc_ros.core.params import SEA_FIELDS
from sea_adrc_ros.core.record import COLUMN_NAMES, write_csv
from sea_adrc_ros.core.scenario import ActuatorCase, MultiScenario
from sea_adrc_ros.core.settings import (CONTROLLER_SETTINGS, MODEL_PREFIX, SETPOINT_SETTINGS,
                                        setting)
from sea_adrc_ros.nodes.process import make_executor, spin_until
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.domain import foreign_participants
from sea_adrc_ros.tools.run_logger import logged_records, RunLogger

__all__ = ['Composition', 'build_parser', 'compose', 'run_ros_scenario', 'CSV_COLUMNS', 'main',
           'as_run', 'plant_parameters', 'controller_parameters', 'setpoint_parameters',
           'RunLogger', 'WATCHED_TOPICS', 'MULTI_WATCHED_TOPICS']

CSV_COLUMNS = COLUMN_NAMES

MEASUREMENT_TIMEOUT = setting('measurement_timeout')
PROFILE = {s.name: s for s in SETPOINT_SETTINGS}['profile']


def _spec(value) -> str:
    """Encode a profile spec as the JSON string parameter the nodes take ('' for none)."""
    return '' if value is None else json.dumps(value)


def _form(scenario) -> MultiScenario:
    """Return ``scenario`` as K >= 1 actuators (a single-actuator one: K = 1, no variant)."""
    if isinstance(scenario, MultiScenario):
        return scenario
    return MultiScenario(name=scenario.name, description=scenario.description,
                         duration=scenario.duration, rate=scenario.rate,
                         actuators=(ActuatorCase(None, None, scenario),),
                         source=scenario.source, k_form=False)


def as_run(scenario, variant: Optional[str] = None) -> MultiScenario:
    """
    Return what one composition runs: ``scenario`` as K >= 1 actuators with their variants.

    Parameters
    ----------
    scenario : Scenario or MultiScenario
        A single-actuator scenario (the K = 1 case: its one actuator binds the
        single-actuator topics and runs ``variant``) or a K-actuator one (each actuator its
        own variant, on the array topics).
    variant : str, optional
        The controller of a single-actuator scenario (required there).

    Raises
    ------
    ValueError
        For a single-actuator scenario without ``variant``, or a K-actuator one with it.

    """
    run = _form(scenario)
    if run.k_form:
        if variant is not None:
            raise ValueError('a K-actuator scenario gives each actuator its variant')
        return run
    if variant is None and run.actuators[0].variant is None:
        raise ValueError(f'{run.name}: a single-actuator run needs the variant to run')
    if variant is None:
        return run
    return replace(run, actuators=(replace(run.actuators[0], variant=variant),))


def _bind(run: MultiScenario, own: List[List[Parameter]], per_actuator) -> List[Parameter]:
    """
    Bind each actuator's parameters ``own`` to one node of ``run``'s form.

    A single-actuator run takes its one actuator's parameters as they are (the node's
    single-actuator names); a K-actuator run sets ``actuators``, the node-level parameters
    once (the first actuator's) and every ``per_actuator`` one as ``<actuator>.<name>``.
    """
    if not run.k_form:
        return list(own[0])
    params = [Parameter('actuators', value=list(run.names))]
    params += [p for p in own[0] if p.name not in per_actuator]
    for case, mine in zip(run.actuators, own):
        params += [Parameter(f'{case.name}.{p.name}', value=p.value) for p in mine
                   if p.name in per_actuator]
    return params


def _plant_settings(scenario, duration, publish_truth) -> List[Parameter]:
    """Return one actuator's plant parameters (lockstep, started by :func:`compose`)."""
    p = scenario.plant
    return [Parameter('timing', value='lockstep'),
            Parameter('publish_truth', value=bool(publish_truth)),
            Parameter('rate', value=float(scenario.rate)),
            Parameter('duration', value=float(scenario.duration if duration is None
                                              else duration)),
            Parameter('load_torque', value=_spec(scenario.load_torque)),
            Parameter('motor_torque', value=_spec(scenario.motor_torque)),
            Parameter('noise_std_deg', value=[float(v) for v in scenario.noise_std_deg]),
            Parameter('seed', value=int(scenario.seed)),
            Parameter('initial_state', value=[float(v) for v in scenario.initial_state]),
            Parameter('coulomb_friction', value=float(scenario.coulomb_friction)),
            Parameter('command_delay', value=float(scenario.command_delay)),
            Parameter('autostart', value=False)] + \
        [Parameter('sea.' + f, value=float(getattr(p, f))) for f in SEA_FIELDS]


def plant_parameters(scenario, duration=None, publish_truth=True) -> List[Parameter]:
    """
    Return the plant node's parameters for ``scenario`` (lockstep, started by :func:`compose`).

    ``scenario`` is a single-actuator :class:`~sea_adrc_ros.core.scenario.Scenario` (the
    node's single-actuator parameters) or a K-actuator ``MultiScenario`` (the loop's, then
    ``<actuator>.<setting>``).
    """
    from sea_adrc_ros.nodes.plant_node import ACTUATOR_PLANT_SETTINGS
    run = _form(scenario)
    own = [_plant_settings(case.scenario, duration, publish_truth) for case in run.actuators]
    return _bind(run, own, {s.name for s in ACTUATOR_PLANT_SETTINGS})


def _controller_settings(scenario, variant, sim_time, publish_estimates) -> List[Parameter]:
    """Return one actuator's controller parameters: ``scenario.controller_config(variant)``."""
    cfg = scenario.controller_config(variant)
    params = [Parameter('use_sim_time', value=bool(sim_time)),
              Parameter('publish_estimates', value=bool(publish_estimates)),
              # lockstep: the plant waits for us, however slow the wall clock is
              Parameter('measurement_timeout', value=float(MEASUREMENT_TIMEOUT.maximum)),
              # the offline runner's controller starts from the zero state at full torque
              Parameter('soft_engage', value=False)]
    for s in CONTROLLER_SETTINGS:            # the one table: every design setting
        if s.field.startswith(MODEL_PREFIX):
            value = getattr(cfg.model, s.field[len(MODEL_PREFIX):])
        else:
            value = getattr(cfg, s.field)
        params.append(Parameter(s.name, value=float(value) if s.kind == 'float' else value))
    return params


def controller_parameters(scenario, variant: Optional[str] = None, sim_time=True,
                          publish_estimates=True) -> List[Parameter]:
    """
    Return the controller node's parameters for ``variant`` of ``scenario``.

    Same config as the offline runner: ``scenario.controller_config(variant)``; of a
    K-actuator ``MultiScenario`` (no ``variant``), each actuator's whole design prefixed
    ``<actuator>.`` and the rate once.
    """
    run = as_run(scenario, variant)
    own = [_controller_settings(case.scenario, case.variant, sim_time, publish_estimates)
           for case in run.actuators]
    return _bind(run, own, {s.name for s in CONTROLLER_SETTINGS} - {'rate'})


def setpoint_parameters(scenario) -> List[Parameter]:
    """Return the setpoint node's parameters: each scenario profile, synchronised to /clock."""
    run = _form(scenario)
    own = [[Parameter('profile', value=_spec(case.scenario.setpoint) or PROFILE.default),
            Parameter('rate', value=float(case.scenario.rate)),
            Parameter('sync_to_clock', value=True), Parameter('lookahead_steps', value=1)]
           for case in run.actuators]
    return _bind(run, own, {'profile'})


#: The topics whose publishers a run checks: only the run's own nodes may publish there.
WATCHED_TOPICS = (topics.MOTOR_STATE, topics.LOAD_STATE, topics.SETPOINT, topics.TORQUE_COMMAND,
                  topics.CLOCK, topics.EMERGENCY_STOP, topics.ESTIMATES, topics.TRUE_STATE)
#: The K form's topics whose publishers a run checks.
MULTI_WATCHED_TOPICS = (topics.JOINT_STATES, topics.SETPOINTS, topics.TORQUE_COMMANDS,
                        topics.EFFORT_COMMANDS, topics.CLOCK, topics.EMERGENCY_STOP,
                        topics.ESTIMATES, topics.TRUE_STATE)


UNKNOWN_NODE = '_NODE_NAME_UNKNOWN_'   # rmw's name for an endpoint whose node is unknown


class ForeignGraphError(RuntimeError):
    """Another ROS graph publishes on a run's topics (same domain)."""


class Composition:
    """The nodes of one lockstep run in one executor; :meth:`run` steps it to the end."""

    def __init__(self, context, executor, plant, controller, setpoint, logger=None,
                 recorder=None, watched=WATCHED_TOPICS):
        self.context, self.executor = context, executor
        self.plant, self.controller, self.setpoint = plant, controller, setpoint
        self.logger, self.recorder = logger, recorder
        self.watched = watched

    @property
    def nodes(self):
        """Every node of the composition."""
        return [n for n in (self.plant, self.controller, self.setpoint, self.logger,
                            self.recorder) if n is not None]

    def run(self, timeout: float = 600.0) -> float:
        """
        Start the plant once the controller has its setpoint; spin until the plant is done.

        Returns the wall time of the loop [s]. Raises the plant's
        :class:`~sea_adrc_ros.nodes.plant_node.LockstepTimeout` if the loop stalls.
        """
        ready = spin_until(self.executor, lambda: self.controller.has_setpoint
                           and self.plant.controller_connected()
                           and (self.logger is None or self._logger_connected()), timeout=10.0)
        if not ready:
            raise RuntimeError('bringup: the controller did not connect to the plant and the '
                               'setpoint source within 10 s')
        if self.recorder is not None and hasattr(self.recorder, 'wait_until_subscribed'):
            self.recorder.wait_until_subscribed(self.executor, timeout_sec=2.0)
        self.check_no_foreign_publishers()
        start = time.perf_counter()
        self.plant.start()
        done = spin_until(self.executor, lambda: self.plant.finished, timeout=timeout,
                          period=1.0)
        wall = time.perf_counter() - start
        if not done:
            raise RuntimeError(f'bringup: the run did not finish within {timeout} s (plant at '
                               f'sample {self.plant.k})')
        # let the last analysis messages arrive
        spin_until(self.executor, lambda: False, timeout=0.05, period=0.01)
        self.check_no_foreign_publishers()
        return wall

    def foreign_publishers(self) -> List[str]:
        """Return ``'TOPIC <- /ns/node'`` for every publisher on this run's topics not ours."""
        ours = {(n.get_namespace(), n.get_name()) for n in self.nodes}
        found = []
        probe = self.plant
        for topic in self.watched:
            name = probe.resolve_topic_name(topic)
            for info in probe.get_publishers_info_by_topic(name):
                # an endpoint whose node is not (or no longer) known: a node of this process
                # destroyed a moment ago, or one still being discovered (the participant
                # probe before the run catches another process on this host)
                if info.node_name == UNKNOWN_NODE:
                    continue
                if (info.node_namespace, info.node_name) not in ours:
                    ns = info.node_namespace.rstrip('/')
                    found.append(f'{name} <- {ns}/{info.node_name}')
        return sorted(set(found))

    def check_no_foreign_publishers(self):
        """
        Raise :class:`ForeignGraphError` if another graph publishes on this run's topics.

        A foreign setpoint, plant or clock on the same domain would silently change the
        results (a latched old setpoint, a second plant's samples), so the run stops instead.
        """
        found = self.foreign_publishers()
        if found:
            domain = self.context.get_domain_id()
            raise ForeignGraphError(
                f'foreign publisher(s) on ROS domain {domain}: {"; ".join(found)}. Another '
                'ROS graph shares this domain; run with an unused ROS_DOMAIN_ID (unset, '
                'make demo picks a free one) -- docs/ros.md, Isolation')

    def _logger_connected(self):
        return all(s.get_publisher_count() > 0 for s in self.logger.subscriptions)

    def destroy(self):
        """Close the recorder and destroy every node."""
        if self.recorder is not None and hasattr(self.recorder, 'close'):
            self.recorder.close()
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()


def compose(scenario, variant: Optional[str], context, *, duration: Optional[float] = None,
            log: bool = True, record: Optional[str] = None, executor: str = 'events',
            sim_time: bool = True) -> Composition:
    """
    Create the plant, controller and setpoint nodes of ``scenario`` in one executor.

    Parameters
    ----------
    scenario : Scenario or MultiScenario
        What runs (:func:`as_run`): one actuator on the single-actuator topics, or K on the
        array topics.
    variant : str or None
        The controller of a single-actuator scenario (None for a K-actuator one).
    context : rclpy.context.Context
        An initialised context (the nodes and the executor use it).
    duration : float, optional
        Simulated time [s] (default: the scenario's).
    log : bool
        Add a :class:`~sea_adrc_ros.tools.bag_records.RunLogger` (needed for the records).
    record : str, optional
        Also record every topic of the run's form to this MCAP file, with
        ``sea_adrc_ros.nodes.recorder_node.make_recorder``.
    executor : {'events', 'single_threaded'}
        Executor kind (:func:`sea_adrc_ros.nodes.process.make_executor`).
    sim_time : bool
        ``use_sim_time`` on the controller (its clock follows ``/clock``).

    """
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    from sea_adrc_ros.nodes.plant_node import PlantNode
    from sea_adrc_ros.nodes.setpoint_node import SetpointNode

    run = as_run(scenario, variant)
    ex = make_executor(context, executor)
    analysis = log or record is not None
    plant = PlantNode(context=context, parameter_overrides=plant_parameters(
        run, duration, publish_truth=analysis))
    controller = ControllerNode(context=context, parameter_overrides=controller_parameters(
        run, sim_time=sim_time, publish_estimates=analysis))
    setpoint = SetpointNode(context=context, parameter_overrides=setpoint_parameters(run))
    logger = RunLogger(run, context=context) if log else None
    recorder = None
    if record is not None:
        try:
            from sea_adrc_ros.nodes.recorder_node import make_recorder
        except ImportError as exc:   # the recorder is another layer; report, do not crash
            raise RuntimeError(f'--record needs sea_adrc_ros.nodes.recorder_node: {exc}')
        recorded = {'topics': list(topics.MULTI_ACTUATOR_TOPICS)} if run.k_form else {}
        recorder = make_recorder(context, str(record), use_sim_time=True, **recorded)
    comp = Composition(context, ex, plant, controller, setpoint, logger, recorder,
                       watched=MULTI_WATCHED_TOPICS if run.k_form else WATCHED_TOPICS)
    for node in comp.nodes:
        ex.add_node(node)
    return comp


def _own_context(domain_id, log_level):
    """Return a private context on ``domain_id`` (default ``ROS_DOMAIN_ID``), if it is free."""
    domain = int(os.environ.get('ROS_DOMAIN_ID', '0') or 0) if domain_id is None \
        else domain_id
    if foreign_participants(domain):
        raise ForeignGraphError(
            f'ROS domain {domain} already has DDS participants of another program on '
            'this host: its publishers would change the results. Run with an unused '
            'ROS_DOMAIN_ID (unset, make demo picks a free one) -- docs/ros.md, Isolation')
    context = Context()
    args = ['sea_bringup'] + (['--ros-args', '--log-level', log_level] if log_level else [])
    rclpy.init(args=args, context=context, domain_id=domain_id)
    return context


def run_ros_scenario(scenario, variant: Optional[str] = None, *,
                     duration: Optional[float] = None, record: Optional[str] = None,
                     executor: str = 'events', sim_time: bool = True,
                     domain_id: Optional[int] = None, context=None,
                     log_level: Optional[str] = None):
    """
    Run ``scenario`` through the ROS nodes (lockstep, one executor): K >= 1 actuators.

    A single-actuator scenario runs its controller ``variant`` on the single-actuator topics
    and gives its :class:`~sea_adrc_ros.core.record.RunRecord`; a K-actuator one (no
    ``variant``) runs on the array topics and gives ``{actuator: RunRecord}`` in actuator
    order, each equal to :func:`~sea_adrc_ros.core.runner.run_multi_scenario`'s record of
    that actuator to rounding. Records have ``source='ros'``, metrics and the plant's
    counters under ``configuration['plant_counters']``. A private context is created (and
    shut down) unless one is given; ``log_level`` (``'warn'`` ...) is rcl's ``--log-level``
    for it (process wide, as rcl's default severity is).
    """
    if duration is not None and not (isinstance(duration, (int, float)) and duration > 0
                                     and duration < float('inf')):
        raise InputError(f'duration must be a positive number of seconds, got {duration!r}')
    run = as_run(scenario, variant)
    own = context is None
    if own:
        context = _own_context(domain_id, log_level)
    try:
        comp = compose(run, None, context, duration=duration, record=record,
                       executor=executor, sim_time=sim_time)
        try:
            wall = comp.run()
            logged = comp.logger.logged(comp.plant.k)
            counters = comp.plant.describe()
        finally:
            comp.destroy()
    finally:
        if own:
            rclpy.try_shutdown(context=context)
    records = logged_records(run, logged, wall, counters)
    return records if run.k_form else records[None]


def build_parser():
    """Return the argument parser of ``sea_bringup``."""
    parser = argparse.ArgumentParser(prog='sea_bringup',
                                     description=help_line(__doc__))
    add_version_argument(parser)
    parser.add_argument('scenario', help='scenario YAML (config/scenarios/*.yaml)')
    parser.add_argument('--controller', action='append', default=None,
                        help="controller variant (repeatable; default: the scenario's list)")
    parser.add_argument('--csv', help='write the per-step CSV here (replaced if it exists)')
    parser.add_argument('--record', metavar='BAG',
                        help='record every topic to this MCAP file or bag folder (must not '
                        'exist; one --controller)')
    parser.add_argument('--duration', type=float,
                        help="simulated time [s], > 0 (default: the scenario's)")
    parser.add_argument('--executor', default='events', choices=('events', 'single_threaded'),
                        help='rclpy executor of the composed nodes (default: events, the '
                        'EventsExecutor; single_threaded: SingleThreadedExecutor)')
    return parser


def main(argv=None) -> int:
    """``sea_bringup SCENARIO.yaml [--controller NAME]... [--csv OUT] [--record BAG.mcap]``."""
    args = build_parser().parse_args(argv)
    return run_cli('sea_bringup', lambda: _run(args))


def _with_duration(scenario, duration):
    """Return ``scenario`` (single or K-actuator) with ``--duration``, if given."""
    if duration is None:            # 0 is refused, not read as "the scenario's"
        return scenario
    try:
        return scenario.with_duration(duration)
    except InputError as error:
        raise InputError(f'--duration: {error}') from None


def _check_outputs(args):
    """Check ``--csv`` and ``--record`` before the run, not after it."""
    from sea_adrc_ros.bag.writer import check_output
    if args.csv:
        check_output_file(args.csv, '--csv')
    if args.record:
        try:
            check_output(args.record)
        except InputError as error:
            raise InputError(f'--record {error}') from None


def _run(args):
    """``sea_bringup`` on a scenario of either form: one composition per run, a record each."""
    from sea_adrc_ros.core.scenario import load_any_scenario
    from sea_adrc_ros.tools.sim import check_variants
    scenario = load_any_scenario(args.scenario)
    if scenario.k_form and args.controller:
        raise InputError('--controller: a K-actuator scenario gives each actuator its '
                         f'variant ({scenario.name}: ' + ', '.join(
                             f'{c.name} {c.variant}' for c in scenario.actuators) + ')')
    scenario = _with_duration(scenario, args.duration)
    if scenario.k_form:
        runs = [scenario]
    else:
        single = scenario.single
        variants = check_variants(single, args.controller or list(single.controllers))
        if args.record and len(variants) > 1:
            raise InputError(f'--record takes one --controller (the scenario lists '
                             f'{variants})')
        runs = [as_run(single, variant) for variant in variants]
    _check_outputs(args)
    records = []
    for run in runs:
        try:
            result = run_ros_scenario(run, record=args.record, executor=args.executor)
        except USER_ERRORS:
            raise
        except Exception as exc:   # a run that failed (e.g. a lockstep timeout): one line
            what = run.name if run.k_form else f'{run.name}/{run.actuators[0].variant}'
            raise InputError(f'{what}: {one_line(exc)}') from None
        done = list(result.values()) if run.k_form else [result]
        _print_run(run, done)
        records += done
    if args.csv:
        with output_file(args.csv, '--csv') as temporary:
            write_csv(temporary, records)
        print(f'wrote {args.csv}')
    return 0


def _print_run(run, records):
    """Print one line about a finished run (and one per actuator of a K-actuator run)."""
    first = records[0]
    sim = first.steps / run.rate
    rtf = f'{first.wall_time:.2f} s (real-time factor {sim / max(first.wall_time, 1e-9):.1f})'
    if not run.k_form:
        print(f'{run.name} {first.variant}: {first.steps} steps, {sim:g} s simulated in {rtf}')
        return
    print(f'{run.name}: {len(records)} actuators, {first.steps} steps, {sim:g} s simulated '
          f'in {rtf}')
    for record in records:
        print(f'  {record.label}: rms error {record.metrics["rms_error"]:.4g}')


if __name__ == '__main__':
    raise SystemExit(main())
