"""
User bags for the report and re-evaluation tests, written with the project's own writer.

A closed-loop run of the offline runner (real plant and controller) is written as the
recorder records a ROS run: one message per sample on each of the package's topics, stamped
with the sample time on the chosen clock, plus the latched configurations. What makes a
bag a *user's* bag is what can be switched: a wall-clock origin (stamps around 1.797e9 s), a
start transient (the recorder hears the plant before the controller's first command and
before the simulator's true state), dropped best-effort messages, no configuration topics,
no diagnostics.
"""
import json

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.bag.writer import BagWriter
from sea_adrc_ros.core.record import TRUTH_COLUMNS
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import scenario_from_dict
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

WALL_ORIGIN_NS = 1_797_287_360_000_000_000   # a real-time run's first stamp [ns] (2026-12)
LATENCY_NS = 150_000                          # recorder's receive delay on a wall clock [ns]

FORCE = {
    'name': 'user_force', 'mode': 'force', 'duration': 0.5, 'rate': 1000.0,
    'controller': {'observer_bandwidth': 40.0, 'control_bandwidth': 10.0,
                   'feedforward_cutoff': 200.0},
    'setpoint': {'type': 'step', 'time': 0.1, 'initial': 0.0, 'final': 1.0},
    'load_torque': [{'type': 'step', 'time': 0.3, 'final': 0.5}],
    'controllers': ['split_eso'],
}
POSITION = dict(FORCE, name='user_position', mode='position', controllers=['eladrc'],
                setpoint={'type': 'step', 'time': 0.1, 'initial': 0.0, 'final': 0.2},
                controller={'observer_bandwidth': 40.0, 'control_bandwidth': 20.0})


def offline_run(spec=FORCE, variant=None, **controller):
    """Run ``spec``'s scenario offline; return ``(scenario, record)``."""
    spec = dict(spec, controller=dict(spec['controller'], **controller))
    scenario = scenario_from_dict(spec)
    return scenario, run_scenario(scenario, variant or scenario.controllers[0])


def _stamp(ns):
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def _joint_state(ns, names, position=(), effort=()):
    msg = JointState(name=list(names), position=[float(v) for v in position],
                     effort=[float(v) for v in effort])
    msg.header.stamp = _stamp(ns)
    return msg


def write_user_bag(path, scenario, record, origin_ns=0, transient=0, truth_delay=0,
                   dropped_truth=(), configuration=True, diagnostics=True, clock=None,
                   output_override=None):
    """
    Write ``record`` as a recorder on ``origin_ns``'s clock would have recorded it.

    Parameters
    ----------
    path : Path
        ``.mcap`` file (its folder is created).
    scenario, record
        The offline scenario and its run (:func:`offline_run`).
    origin_ns : int
        Stamp of the first sample [ns]: 0 for sim time, :data:`WALL_ORIGIN_NS` for a wall clock.
    transient : int
        Number of first samples without a command and without estimates.
    truth_delay : int
        Number of first samples (beyond ``transient``) without ``plant/true_state``.
    dropped_truth : iterable of int
        Samples whose ``plant/true_state`` message was lost.
    configuration, diagnostics : bool
        Record the latched configurations / the controller's diagnostics.
    clock : bool or None
        Record ``/clock`` (default: on sim time, ``origin_ns == 0``).
    output_override : callable, optional
        ``f(t, tau_spring) -> tau_spring`` applied to the recorded true spring torque.

    """
    clock = origin_ns == 0 if clock is None else clock
    latency = 0 if origin_ns == 0 else LATENCY_NS
    c = record.columns
    config = scenario.controller_config(record.variant)
    names = tuple(record.estimate_names) + ('setpoint', 'tau_m', 'tau_unsaturated',
                                            'tau_load_hat')
    truth_names = list(TRUTH_COLUMNS)
    tau_spring = c['tau_spring'] if output_override is None \
        else output_override(c['t'], c['tau_spring'].copy())
    dropped = set(dropped_truth)
    path.parent.mkdir(parents=True, exist_ok=True)
    with BagWriter(str(path), compression='none') as bag:
        topic = {}
        for name, type_name in (
                ('/motor/joint_state', 'sensor_msgs/msg/JointState'),
                ('/load/joint_state', 'sensor_msgs/msg/JointState'),
                ('/motor/torque_command', 'sensor_msgs/msg/JointState'),
                ('/controller/estimates', 'sensor_msgs/msg/JointState'),
                ('/plant/true_state', 'sensor_msgs/msg/JointState'),
                ('/setpoint', 'std_msgs/msg/Float64'),
                ('/diagnostics', 'diagnostic_msgs/msg/DiagnosticArray'),
                ('/controller/configuration', 'std_msgs/msg/String'),
                ('/plant/configuration', 'std_msgs/msg/String'),
                ('/clock', 'rosgraph_msgs/msg/Clock')):
            topic[name] = bag.add_topic(name, type_name)

        def put(name, msg, log_ns):
            bag.write(topic[name], serialize_message(msg), log_time=int(log_ns))

        put('/setpoint', Float64(data=float(c['setpoint'][0])), origin_ns)
        if configuration:
            plant = {'timing': 'lockstep' if origin_ns == 0 else 'realtime',
                     'rate': scenario.rate, 'duration': scenario.duration,
                     'events': list(scenario.disturbance_events()), 'node': '/plant_node'}
            put('/plant/configuration', String(data=json.dumps(plant)), origin_ns)
        for k in range(record.steps):
            ns = origin_ns + round(float(c['t'][k]) * 1e9)
            if clock:
                put('/clock', Clock(clock=_stamp(ns)), ns)
            put('/motor/joint_state', _joint_state(ns, ['motor_joint'], [c['theta_m_meas'][k]]),
                ns + latency)
            put('/load/joint_state', _joint_state(ns, ['load_joint'], [c['theta_l_meas'][k]]),
                ns + latency)
            if k >= transient + truth_delay and k not in dropped:
                truth = [tau_spring[k] if n == 'tau_spring' else c[TRUTH_COLUMNS[n]][k]
                         for n in truth_names]
                put('/plant/true_state', _joint_state(ns, truth_names, truth), ns + latency)
            if k < transient:
                continue
            if k == transient and configuration:
                values = dict(config.as_settings(), node='/controller_node')
                put('/controller/configuration', String(data=json.dumps(values)), ns + latency)
            tau = c['tau_m'][k]
            put('/motor/torque_command', _joint_state(ns, ['motor_joint'], effort=[tau]),
                ns + 2 * latency)
            f2 = record.estimates[k, list(record.estimate_names).index('f2')] \
                if 'f2' in record.estimate_names else float('nan')
            put('/controller/estimates',
                _joint_state(ns, names, list(record.estimates[k]) +
                             [c['setpoint'][k], tau, tau, config.model.I_L * f2]),
                ns + 2 * latency)
            if diagnostics and k % 250 == transient % 250:
                status = DiagnosticStatus(name='sea/controller', values=[
                    KeyValue(key='mode', value=config.mode),
                    KeyValue(key='controller', value=config.variant)])
                msg = DiagnosticArray(status=[status])
                msg.header.stamp = _stamp(ns)
                put('/diagnostics', msg, ns + latency)
    return path


FLOAT64 = serialize_message(Float64(data=1.0))
"""One serialised ``std_msgs/Float64``: a valid message of the wrong type for state topics."""

NOT_CDR = b'\x00\x01\x00\x00 not CDR'
"""Bytes behind a CDR header that no message type deserialises."""


def raw_bag(path, records):
    """Write a bag of ``records`` ((topic, type name, serialised bytes)), all at log time 0."""
    with BagWriter(str(path)) as bag:
        for topic, type_name, data in records:
            bag.write(bag.add_topic(topic, type_name), data, log_time=0)
    return path
