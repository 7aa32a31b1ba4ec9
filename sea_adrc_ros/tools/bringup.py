"""
Compose the plant, controller and setpoint nodes (and optionally a recorder) in ONE executor.

``sea_bringup SCENARIO.yaml [--controller NAME]... [--csv OUT.csv] [--record PATH.mcap]``
runs a scenario (``sea_adrc_ros.core.scenario``) through the ROS nodes in lockstep; each run
is a :class:`~sea_adrc_ros.core.record.RunRecord`, so the CSV is ``sea_sim``'s (one writer).

Who steps what (lockstep): the plant node publishes ``/clock`` = t_k and sample k; the
setpoint node answers ``/clock`` with the setpoint of sample k+1 (so the one for sample k
arrived a cycle earlier); the controller node computes on the motor/load pair stamped t_k and
publishes the command stamped t_k; the plant applies it for one exact ZOH step and publishes
sample k+1. The per-step order is the offline runner's: measure, setpoint(t_k), controller
step, plant step -- so noise-free runs agree with ``run_scenario`` to rounding.
"""
import argparse
import json
import os
import time
from typing import Dict, List, Optional

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.core.errors import add_version_argument, check_output_file, help_line
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.errors import one_line, run_cli, USER_ERRORS
from sea_adrc_ros.core.params import SEA_FIELDS
from sea_adrc_ros.core.record import COLUMN_NAMES, empty_columns, RunRecord, TRUTH_COLUMNS
from sea_adrc_ros.core.record import write_csv
from sea_adrc_ros.core.runner import scenario_record
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, MODEL_PREFIX
from sea_adrc_ros.nodes.process import make_executor, spin_until
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.domain import foreign_participants
from sea_adrc_ros.ros.msgs import named_values_to_dict, pick_joint, stamp_to_ns
from sea_adrc_ros.ros.qos import ANALYSIS_QOS, COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

__all__ = ['Composition', 'build_parser', 'compose', 'run_ros_scenario', 'CSV_COLUMNS', 'main',
           'compose_multi', 'run_ros_multi_scenario', 'MultiRunLogger']

CSV_COLUMNS = COLUMN_NAMES


def _spec(value) -> str:
    """Encode a profile spec as the JSON string parameter the nodes take ('' for none)."""
    return '' if value is None else json.dumps(value)


def plant_parameters(scenario, duration=None, publish_truth=True) -> List[Parameter]:
    """Return plant node parameters for ``scenario`` (lockstep, started by :func:`compose`)."""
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


def controller_parameters(scenario, variant: str, sim_time=True,
                          publish_estimates=True) -> List[Parameter]:
    """
    Return the controller node's parameters for ``variant`` of ``scenario``.

    Same config as the offline runner: ``scenario.controller_config(variant)``.
    """
    cfg = scenario.controller_config(variant)
    params = [Parameter('use_sim_time', value=bool(sim_time)),
              Parameter('publish_estimates', value=bool(publish_estimates)),
              # lockstep: the plant waits for us, however slow the wall clock is
              Parameter('measurement_timeout', value=60.0),
              # the offline runner's controller starts from the zero state at full torque
              Parameter('soft_engage', value=False)]
    for s in CONTROLLER_SETTINGS:            # the one table: every design setting
        if s.field.startswith(MODEL_PREFIX):
            value = getattr(cfg.model, s.field[len(MODEL_PREFIX):])
        else:
            value = getattr(cfg, s.field)
        params.append(Parameter(s.name, value=float(value) if s.kind == 'float' else value))
    return params


def setpoint_parameters(scenario) -> List[Parameter]:
    """Return the setpoint node's parameters: the scenario profile, synchronised to /clock."""
    return [Parameter('profile', value=_spec(scenario.setpoint) or '0.0'),
            Parameter('rate', value=float(scenario.rate)),
            Parameter('sync_to_clock', value=True), Parameter('lookahead_steps', value=1)]


class RunLogger(Node):
    """Collects, per sample stamp, what the offline runner records (a RunRecord's columns)."""

    def __init__(self, motor_joint='motor_joint', load_joint='load_joint', **kwargs):
        super().__init__('run_logger', **kwargs)
        self._joints = {'motor': motor_joint, 'load': load_joint}
        self.rows: Dict[int, dict] = {}
        self.estimates: Dict[int, list] = {}
        self.estimate_names = ()
        self.create_subscription(JointState, topics.TRUE_STATE, self._on_truth, ANALYSIS_QOS)
        self.create_subscription(JointState, topics.ESTIMATES, self._on_est,
                                 ANALYSIS_QOS)
        self.create_subscription(JointState, topics.MOTOR_STATE,
                                 lambda m: self._on_meas('theta_m_meas', 'motor', m), SENSOR_QOS)
        self.create_subscription(JointState, topics.LOAD_STATE,
                                 lambda m: self._on_meas('theta_l_meas', 'load', m), SENSOR_QOS)
        self.create_subscription(JointState, topics.TORQUE_COMMAND, self._on_cmd, COMMAND_QOS)

    def _row(self, msg):
        return self.rows.setdefault(stamp_to_ns(msg.header.stamp), {})

    def _on_truth(self, msg):
        v = named_values_to_dict(msg)
        self._row(msg).update({column: v[key] for key, column in TRUTH_COLUMNS.items()})

    def _on_est(self, msg):
        self._row(msg)['setpoint'] = named_values_to_dict(msg)['setpoint']
        self.estimate_names = tuple(msg.name)
        self.estimates[stamp_to_ns(msg.header.stamp)] = list(msg.position)

    def _on_meas(self, column, which, msg):
        self._row(msg)[column] = pick_joint(msg, self._joints[which])[0]

    def _on_cmd(self, msg):
        self._row(msg)['tau_m'] = float(msg.effort[0])

    def columns(self, n_steps: int) -> Dict[str, np.ndarray]:
        """Return every record column for samples 0..n_steps-1 (NaN where missing)."""
        stamps = sorted(self.rows)[:n_steps]
        out = empty_columns(len(stamps))
        for i, s in enumerate(stamps):
            out['t'][i] = s * 1e-9
            for c, v in self.rows[s].items():
                out[c][i] = v
        return out

    def estimate_array(self, n_steps: int) -> np.ndarray:
        """Return the controller's estimates per sample ``(n_steps, n)`` (NaN if missing)."""
        stamps = sorted(self.rows)[:n_steps]
        width = len(self.estimate_names)
        return np.array([self.estimates.get(s, [np.nan] * width) for s in stamps],
                        dtype=float).reshape(len(stamps), width)


#: The topics whose publishers a run checks: only the run's own nodes may publish there.
WATCHED_TOPICS = (topics.MOTOR_STATE, topics.LOAD_STATE, topics.SETPOINT, topics.TORQUE_COMMAND,
                  topics.CLOCK, topics.EMERGENCY_STOP, topics.ESTIMATES, topics.TRUE_STATE)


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


def compose(scenario, variant: str, context, *, duration: Optional[float] = None,
            log: bool = True, record: Optional[str] = None, executor: str = 'events',
            sim_time: bool = True) -> Composition:
    """
    Create the nodes of ``scenario`` with controller ``variant`` in one executor.

    Parameters
    ----------
    scenario : sea_adrc_ros.core.scenario.Scenario
        The scenario to run.
    variant : str
        Controller name (``VARIANTS[scenario.mode]``).
    context : rclpy.context.Context
        An initialised context (the nodes and the executor use it).
    duration : float, optional
        Simulated time [s] (default: the scenario's).
    log : bool
        Add a :class:`RunLogger` (needed for :meth:`columns`).
    record : str, optional
        Also record every topic to this MCAP file, with
        ``sea_adrc_ros.nodes.recorder_node.make_recorder``.
    executor : {'events', 'single_threaded'}
        Executor kind (:func:`sea_adrc_ros.nodes.process.make_executor`).
    sim_time : bool
        ``use_sim_time`` on the controller (its clock follows ``/clock``).

    """
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    from sea_adrc_ros.nodes.plant_node import PlantNode
    from sea_adrc_ros.nodes.setpoint_node import SetpointNode

    ex = make_executor(context, executor)
    analysis = log or record is not None
    plant = PlantNode(context=context, parameter_overrides=plant_parameters(
        scenario, duration, publish_truth=analysis))
    controller = ControllerNode(context=context, parameter_overrides=controller_parameters(
        scenario, variant, sim_time=sim_time, publish_estimates=analysis))
    setpoint = SetpointNode(context=context, parameter_overrides=setpoint_parameters(scenario))
    logger = RunLogger(context=context) if log else None
    recorder = None
    if record is not None:
        try:
            from sea_adrc_ros.nodes.recorder_node import make_recorder
        except ImportError as exc:   # the recorder is another layer; report, do not crash
            raise RuntimeError(f'--record needs sea_adrc_ros.nodes.recorder_node: {exc}')
        recorder = make_recorder(context, str(record), use_sim_time=True)
    comp = Composition(context, ex, plant, controller, setpoint, logger, recorder)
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


def run_ros_scenario(scenario, variant: str, *, duration: Optional[float] = None,
                     record: Optional[str] = None, executor: str = 'events',
                     sim_time: bool = True, domain_id: Optional[int] = None,
                     context=None, log_level: Optional[str] = None) -> RunRecord:
    """
    Run one controller of ``scenario`` through the ROS nodes (lockstep, one executor).

    Returns the run's :class:`~sea_adrc_ros.core.record.RunRecord` (``source='ros'``, with
    metrics; the plant's counters under ``configuration['plant_counters']``). A private
    context is created (and shut down) unless one is given; ``log_level`` (``'warn'`` ...)
    is rcl's ``--log-level`` for it (process wide, as rcl's default severity is).
    """
    if duration is not None and not (isinstance(duration, (int, float)) and duration > 0
                                     and duration < float('inf')):
        raise InputError(f'duration must be a positive number of seconds, got {duration!r}')
    own = context is None
    if own:
        context = _own_context(domain_id, log_level)
    try:
        comp = compose(scenario, variant, context, duration=duration, record=record,
                       executor=executor, sim_time=sim_time)
        try:
            wall = comp.run()
            steps = comp.plant.k
            columns = comp.logger.columns(steps)
            names = comp.logger.estimate_names
            estimates = comp.logger.estimate_array(steps)
            counters = comp.plant.describe()
        finally:
            comp.destroy()
    finally:
        if own:
            rclpy.try_shutdown(context=context)
    result = scenario_record(scenario, variant, columns, names, estimates, source='ros',
                             wall_time=wall)
    result.configuration['plant_counters'] = counters
    return result


# -- the K-actuator form (docs/ros.md, "Many actuators") ---------------------------------------
#: The K form's topics whose publishers a run checks.
MULTI_WATCHED_TOPICS = (topics.JOINT_STATES, topics.SETPOINTS, topics.TORQUE_COMMANDS,
                        topics.EFFORT_COMMANDS, topics.CLOCK, topics.EMERGENCY_STOP,
                        topics.ESTIMATES, topics.TRUE_STATE)
#: The single controller's node-level parameters that a K run sets once for the node.
_NODE_LEVEL = ('use_sim_time', 'publish_estimates', 'measurement_timeout', 'soft_engage')


def _prefixed(name, params, keep):
    return [Parameter(f'{name}.{p.name}', value=p.value) for p in params if p.name in keep]


def multi_plant_parameters(multi, duration=None, publish_truth=True) -> List[Parameter]:
    """Return the K-form plant node's parameters: the loop's, then ``<actuator>.<setting>``."""
    from sea_adrc_ros.nodes.plant_node import ACTUATOR_PLANT_SETTINGS
    per_actuator = {s.name for s in ACTUATOR_PLANT_SETTINGS} | {'noise_std_deg', 'seed',
                                                                'initial_state'}
    first = plant_parameters(multi.actuators[0].scenario, duration, publish_truth)
    params = [p for p in first if p.name not in per_actuator]
    params.append(Parameter('actuators', value=list(multi.names)))
    for case in multi.actuators:
        params += _prefixed(case.name, plant_parameters(case.scenario, duration, publish_truth),
                            per_actuator)
    return params


def multi_controller_parameters(multi, sim_time=True, publish_estimates=True
                                ) -> List[Parameter]:
    """Return the K-form controller's parameters: each actuator's whole design, prefixed."""
    per_actuator = {s.name for s in CONTROLLER_SETTINGS} - {'rate'}
    params = [Parameter('actuators', value=list(multi.names)),
              Parameter('rate', value=float(multi.rate))]
    first = True
    for case in multi.actuators:
        own = controller_parameters(case.scenario, case.variant, sim_time, publish_estimates)
        if first:
            params += [p for p in own if p.name in _NODE_LEVEL]
            first = False
        params += _prefixed(case.name, own, per_actuator)
    return params


def multi_setpoint_parameters(multi) -> List[Parameter]:
    """Return the K-form setpoint node's parameters: one profile per actuator."""
    params = [Parameter('actuators', value=list(multi.names)),
              Parameter('rate', value=float(multi.rate)),
              Parameter('sync_to_clock', value=True), Parameter('lookahead_steps', value=1)]
    for case in multi.actuators:
        params.append(Parameter(f'{case.name}.profile',
                                value=_spec(case.scenario.setpoint) or '0.0'))
    return params


class MultiRunLogger(Node):
    """Collects, per actuator and sample stamp, what the offline runner records."""

    def __init__(self, multi, **kwargs):
        super().__init__('run_logger', **kwargs)
        self.names = tuple(multi.names)
        self.rows = {name: {} for name in self.names}
        self.estimates = {name: {} for name in self.names}
        self.estimate_names = {name: () for name in self.names}
        self._joints = {}
        self._motors = {}
        for name in self.names:
            self._joints[f'{name}_motor'] = (name, 'theta_m_meas')
            self._joints[f'{name}_load'] = (name, 'theta_l_meas')
            self._motors[f'{name}_motor'] = name
        self.create_subscription(JointState, topics.TRUE_STATE, self._on_truth, ANALYSIS_QOS)
        self.create_subscription(JointState, topics.ESTIMATES, self._on_est, ANALYSIS_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints, SENSOR_QOS)
        self.create_subscription(JointState, topics.TORQUE_COMMANDS, self._on_cmd, COMMAND_QOS)

    def _row(self, name, msg):
        return self.rows[name].setdefault(stamp_to_ns(msg.header.stamp), {})

    def _split(self, msg):
        """``{actuator: {name: value}}`` of a named-values message (``<actuator>.<name>``)."""
        out = {}
        for key, value in named_values_to_dict(msg).items():
            actuator, _, name = key.partition('.')
            out.setdefault(actuator, {})[name] = value
        return out

    def _on_truth(self, msg):
        for actuator, values in self._split(msg).items():
            if actuator in self.rows:
                self._row(actuator, msg).update(
                    {column: values[key] for key, column in TRUTH_COLUMNS.items()})

    def _on_est(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        per = {}
        for key, value in zip(msg.name, msg.position):
            actuator, _, name = key.partition('.')
            per.setdefault(actuator, ([], []))
            per[actuator][0].append(name)
            per[actuator][1].append(float(value))
        for actuator, (names, values) in per.items():
            if actuator not in self.rows:
                continue
            self._row(actuator, msg)['setpoint'] = values[names.index('setpoint')]
            self.estimate_names[actuator] = tuple(names)
            self.estimates[actuator][stamp] = values

    def _on_joints(self, msg):
        for joint, position in zip(msg.name, msg.position):
            if joint in self._joints:
                actuator, column = self._joints[joint]
                self._row(actuator, msg)[column] = float(position)

    def _on_cmd(self, msg):
        for joint, effort in zip(msg.name, msg.effort):
            if joint in self._motors:
                self._row(self._motors[joint], msg)['tau_m'] = float(effort)

    def columns(self, name: str, n_steps: int) -> Dict[str, np.ndarray]:
        """Return actuator ``name``'s record columns for samples 0..n_steps-1."""
        rows = self.rows[name]
        stamps = sorted(rows)[:n_steps]
        out = empty_columns(len(stamps))
        for i, stamp in enumerate(stamps):
            out['t'][i] = stamp * 1e-9
            for column, value in rows[stamp].items():
                out[column][i] = value
        return out

    def estimate_array(self, name: str, n_steps: int) -> np.ndarray:
        """Return actuator ``name``'s estimates per sample ``(n_steps, n)``."""
        stamps = sorted(self.rows[name])[:n_steps]
        width = len(self.estimate_names[name])
        return np.array([self.estimates[name].get(s, [np.nan] * width) for s in stamps],
                        dtype=float).reshape(len(stamps), width)


def compose_multi(multi, context, *, duration: Optional[float] = None, log: bool = True,
                  record: Optional[str] = None, executor: str = 'events',
                  sim_time: bool = True) -> Composition:
    """Create the K-form plant, controller and setpoint nodes of ``multi`` in one executor."""
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    from sea_adrc_ros.nodes.plant_node import PlantNode
    from sea_adrc_ros.nodes.setpoint_node import SetpointNode

    ex = make_executor(context, executor)
    analysis = log or record is not None
    plant = PlantNode(context=context, parameter_overrides=multi_plant_parameters(
        multi, duration, publish_truth=analysis))
    controller = ControllerNode(context=context, parameter_overrides=multi_controller_parameters(
        multi, sim_time=sim_time, publish_estimates=analysis))
    setpoint = SetpointNode(context=context,
                            parameter_overrides=multi_setpoint_parameters(multi))
    logger = MultiRunLogger(multi, context=context) if log else None
    recorder = None
    if record is not None:
        from sea_adrc_ros.nodes.recorder_node import make_recorder
        recorder = make_recorder(context, str(record), topics=list(topics.MULTI_ACTUATOR_TOPICS),
                                 use_sim_time=True)
    comp = Composition(context, ex, plant, controller, setpoint, logger, recorder,
                       watched=MULTI_WATCHED_TOPICS)
    for node in comp.nodes:
        ex.add_node(node)
    return comp


def run_ros_multi_scenario(multi, *, duration: Optional[float] = None,
                           record: Optional[str] = None, executor: str = 'events',
                           domain_id: Optional[int] = None, context=None,
                           log_level: Optional[str] = None) -> Dict[str, RunRecord]:
    """
    Run a K-actuator scenario through the K-form nodes (lockstep, one executor).

    Returns ``{actuator: RunRecord}`` in actuator order (``source='ros'``), each equal to
    :func:`~sea_adrc_ros.core.multi.run_multi_scenario`'s record of that actuator to rounding.
    """
    from sea_adrc_ros.core.runner import actuator_label
    own = context is None
    if own:
        context = _own_context(domain_id, log_level)
    try:
        comp = compose_multi(multi, context, duration=duration, record=record,
                             executor=executor)
        try:
            wall = comp.run()
            steps = comp.plant.k
            logged = {name: (comp.logger.columns(name, steps),
                             comp.logger.estimate_names[name],
                             comp.logger.estimate_array(name, steps)) for name in multi.names}
            counters = comp.plant.describe()
        finally:
            comp.destroy()
    finally:
        if own:
            rclpy.try_shutdown(context=context)
    records = {}
    for case in multi.actuators:
        columns, names, estimates = logged[case.name]
        record_ = scenario_record(case.scenario, case.variant, columns, names, estimates,
                                  source='ros', wall_time=wall)
        record_.label = actuator_label(case.name, case.variant)
        record_.configuration['plant_counters'] = counters
        records[case.name] = record_
    return records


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
    from sea_adrc_ros.core.multi import is_multi_actuator_file
    from sea_adrc_ros.core.scenario import load_scenario
    from sea_adrc_ros.tools.sim import check_variants
    if is_multi_actuator_file(args.scenario):
        return _run_multi(args)
    scenario = load_scenario(args.scenario)
    scenario = _with_duration(scenario, args.duration)
    variants = check_variants(scenario, args.controller or list(scenario.controllers))
    if args.record and len(variants) > 1:
        raise InputError(f'--record takes one --controller (the scenario lists {variants})')
    _check_outputs(args)
    runs = []
    for variant in variants:
        try:
            result = run_ros_scenario(scenario, variant, record=args.record,
                                      executor=args.executor)   # scenario has --duration
        except USER_ERRORS:
            raise
        except Exception as exc:   # a run that failed (e.g. a lockstep timeout): one line
            raise InputError(f'{scenario.name}/{variant}: {one_line(exc)}') from None
        sim = result.steps / scenario.rate
        print(f'{scenario.name} {variant}: {result.steps} steps, {sim:g} s simulated in '
              f'{result.wall_time:.2f} s (real-time factor '
              f'{sim / max(result.wall_time, 1e-9):.1f})')
        runs.append(result)
    if args.csv:
        write_csv(args.csv, runs)
        print(f'wrote {args.csv}')
    return 0


def _run_multi(args):
    """``sea_bringup`` on a K-actuator scenario: the K-form nodes, one run, a record each."""
    from sea_adrc_ros.core.multi import load_multi_scenario
    multi = load_multi_scenario(args.scenario)
    if args.controller:
        raise InputError('--controller: a K-actuator scenario gives each actuator its '
                         f'variant ({multi.name}: ' + ', '.join(
                             f'{c.name} {c.variant}' for c in multi.actuators) + ')')
    multi = _with_duration(multi, args.duration)
    _check_outputs(args)
    try:
        records = run_ros_multi_scenario(multi, record=args.record, executor=args.executor)
    except USER_ERRORS:
        raise
    except Exception as exc:   # a run that failed (e.g. a lockstep timeout): one line
        raise InputError(f'{multi.name}: {one_line(exc)}') from None
    first = next(iter(records.values()))
    sim = first.steps / multi.rate
    print(f'{multi.name}: {len(records)} actuators, {first.steps} steps, {sim:g} s simulated '
          f'in {first.wall_time:.2f} s (real-time factor '
          f'{sim / max(first.wall_time, 1e-9):.1f})')
    for name, record in records.items():
        print(f'  {record.label}: rms error {record.metrics["rms_error"]:.4g}')
    if args.csv:
        write_csv(args.csv, list(records.values()))
        print(f'wrote {args.csv}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
