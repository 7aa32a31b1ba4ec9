"""
Turn a recorded bag into per-step arrays, and re-run controllers over it offline.

A bag written by the recorder holds the package's topics as CDR. :func:`load_recorded_run`
deserializes them (``rclpy.serialization``; no node, no executor) and aligns everything on the
measurement stamps: the plant stamps both angles of sample k with ``t_k``, the controller
stamps the command answering it with the same ``t_k``. A bag of a hardware run, without the
simulator's ``plant/true_state``, still gives measurements, commands and estimates.

:func:`reevaluate` runs any controller variant open loop over the recorded measurements:
its observers are fed the recorded (applied) torque, so their estimates are those the new
tuning would have produced on that data; its own commands are returned for comparison.
"""
import math
from pathlib import Path

import numpy as np

from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.core.controllers import ControllerConfig, SeaController, VARIANTS
from sea_adrc_ros.core.metrics import step_time
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.record import empty_columns, RunRecord, TRUTH_COLUMNS
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import configuration_from_message, stamp_to_ns

__all__ = ['RecordedRun', 'load_recorded_run', 'reevaluate', 'run_metrics', 'guess_mode',
           'load_step_events', 'describe_run']

TOPICS = {
    'motor': topics.MOTOR_STATE, 'load': topics.LOAD_STATE, 'command': topics.TORQUE_COMMAND,
    'setpoint': topics.SETPOINT, 'estimates': topics.ESTIMATES, 'truth': topics.TRUE_STATE,
    'diagnostics': topics.DIAGNOSTICS, 'controller_configuration': topics.CONTROLLER_CONFIGURATION,
    'plant_configuration': topics.PLANT_CONFIGURATION,
}


RecordedRun = RunRecord
"""A recorded run is a :class:`~sea_adrc_ros.core.record.RunRecord` like any other."""


def load_step_events(t, tau_load):
    """
    Return the times [s] where a recorded true load torque steps (the fallback rule).

    Used when a bag does not say which load profile ran: a step is a sample-to-sample change
    50x larger than the median change, so a sine is not mistaken for one.
    """
    if tau_load is None or not np.any(np.isfinite(tau_load)):
        return ()
    change = np.abs(np.diff(np.nan_to_num(tau_load)))
    if change.size == 0:
        return ()
    threshold = max(50.0 * float(np.median(change)), 1e-9)
    return tuple(float(x) for x in t[np.flatnonzero(change > threshold) + 1])


def _deserializer(type_name):
    from rclpy.serialization import deserialize_message

    from sea_adrc_ros.ros.contract import message_class
    cls = message_class(type_name)
    return lambda data: deserialize_message(data, cls)


def _stamp_ns(msg):
    return stamp_to_ns(msg.header.stamp)


def guess_mode(path, estimate_names=(), diagnostics_mode=None):
    """
    Fallback mode of a bag without ``controller/configuration``.

    The controller's diagnostics if recorded, else from the estimates (ELADRC's and gpio's
    states exist in position mode only), else force. Never from the path: a file name says
    nothing reliable.
    """
    if diagnostics_mode in VARIANTS:
        return diagnostics_mode
    if "theta_l'" in estimate_names or "f2'" in estimate_names:
        return 'position'
    return 'force'


def describe_run(controller_config, plant_config, diagnostics, estimate_names, t, tau_load):
    """
    Return what a bag says about its run: mode, variant, rate, model, events, and how known.

    From the recorded ``controller/configuration`` and ``plant/configuration`` (the first of
    each: the configuration at the start). Without them, the stated fallbacks: mode from
    :func:`guess_mode`, the variant from the diagnostics, the rate from the median sample
    period, Table 1 as the model, load-torque steps from the recorded truth
    (:func:`load_step_events`); ``source`` says which.
    """
    if controller_config:
        settings = {k: v for k, v in controller_config.items()
                    if k in {s.name for s in CONTROLLER_SETTINGS}}
        config = ControllerConfig.from_settings(settings)
        described = {'mode': config.mode, 'variant': config.variant, 'rate': config.rate,
                     'model': config.model, 'config': config, 'source': 'recorded'}
    else:
        described = {'mode': guess_mode(None, estimate_names, diagnostics.get('mode')),
                     'variant': diagnostics.get('controller', ''),
                     'rate': 1.0 / float(np.median(np.diff(t))) if t.size > 1 else math.nan,
                     'model': SeaParameters(), 'config': None, 'source': 'fallback'}
    if plant_config and 'events' in plant_config:
        described['events'] = tuple(float(e) for e in plant_config['events'])
    else:
        described['events'] = load_step_events(t, tau_load)
    return described


def load_recorded_run(path, motor_joint=None, load_joint=None) -> RecordedRun:
    """
    Read a bag into a :class:`RecordedRun` (see the module docstring).

    Parameters
    ----------
    path : str or Path
        ``.mcap`` file or bag folder.
    motor_joint, load_joint : str, optional
        Joint names to pick from the state messages (default: the first joint of each).

    """
    reader = BagReader(path)
    decode = {topic: _deserializer(info.msg_type) for topic, info in reader.topics.items()}
    # recorded names are absolute ('/motor/joint_state', or under a namespace)
    role = {}
    for topic in reader.topics:
        for key, name in TOPICS.items():
            bare = name.lstrip('/')
            if topic.lstrip('/') == bare or topic.endswith('/' + bare):
                role[topic] = key
    motor, load, command, estimates, truth = {}, {}, {}, {}, {}
    setpoints = []                       # (log_time_ns, value)
    estimate_names = ()
    diagnostics = {}
    configurations = {'controller_configuration': [], 'plant_configuration': []}

    def pick(msg, joint):
        names = list(msg.name)
        i = names.index(joint) if joint in names else 0
        return float(msg.position[i]) if len(msg.position) > i else math.nan

    for m in reader.messages(topics=set(role)):
        msg = decode[m.topic](m.data)
        kind = role[m.topic]
        if kind == 'motor':
            motor[_stamp_ns(msg)] = pick(msg, motor_joint)
        elif kind == 'load':
            load[_stamp_ns(msg)] = pick(msg, load_joint)
        elif kind == 'command':
            if len(msg.effort):
                command[_stamp_ns(msg)] = float(msg.effort[0])
        elif kind == 'setpoint':
            setpoints.append((m.log_time, float(msg.data)))
        elif kind == 'estimates':
            estimate_names = tuple(msg.name)
            estimates[_stamp_ns(msg)] = np.array(msg.position, dtype=float)
        elif kind == 'truth':
            truth[_stamp_ns(msg)] = dict(zip(msg.name, msg.position))
        elif kind in configurations:
            configurations[kind].append(configuration_from_message(msg))
        elif kind == 'diagnostics':
            for status in msg.status:
                for kv in status.values:
                    if kv.key in ('mode', 'controller'):
                        diagnostics[kv.key] = kv.value
    stamps = np.array(sorted(set(motor) & set(load)), dtype=np.int64)
    if stamps.size == 0:
        raise ValueError(f'{path}: no motor/load measurement pairs with matching stamps')
    t = stamps / 1e9
    columns = empty_columns(stamps.size)
    columns.update({
        't': t,
        'theta_m_meas': np.array([motor[s] for s in stamps]),
        'theta_l_meas': np.array([load[s] for s in stamps]),
        'tau_m': np.array([command.get(int(s), math.nan) for s in stamps]),
    })
    est = None
    if estimates:
        width = len(estimate_names)
        est = np.array([estimates.get(int(s), np.full(width, np.nan)) for s in stamps])
    if est is not None and 'setpoint' in estimate_names:
        columns['setpoint'] = est[:, estimate_names.index('setpoint')]
    elif setpoints:
        log_times = np.array([lt for lt, _ in setpoints])
        values = np.array([v for _, v in setpoints])
        idx = np.searchsorted(log_times, stamps, side='right') - 1
        columns['setpoint'] = np.where(idx >= 0, values[np.clip(idx, 0, None)], math.nan)
    has_truth = bool(truth)
    if has_truth:
        for key, column in TRUTH_COLUMNS.items():
            columns[column] = np.array([truth.get(int(s), {}).get(key, math.nan)
                                        for s in stamps])
    controllers = configurations['controller_configuration']
    plants = configurations['plant_configuration']
    about = describe_run(controllers[0] if controllers else None,
                         plants[0] if plants else None, diagnostics, estimate_names, t,
                         columns['tau_load'] if has_truth else None)
    label = about['variant'] or Path(str(path)).stem
    return RunRecord(label=label, mode=about['mode'], columns=columns, rate=about['rate'],
                     variant=about['variant'], estimate_names=tuple(estimate_names),
                     estimates=est, model=about['model'], has_truth=has_truth,
                     events=about['events'], source=str(path),
                     configuration={'topics': {k: v.count for k, v in reader.topics.items()},
                                    'controller': controllers, 'plant': plants,
                                    'described_by': about['source'],
                                    'controller_config': about['config']})


def run_metrics(run: RunRecord) -> dict:
    """Closed-loop metrics of a recorded run (the record's one rule)."""
    return run.compute_metrics()


def reevaluate(run: RecordedRun, config: ControllerConfig) -> dict:
    """
    Run ``config``'s controller open loop over ``run``'s measurements.

    The observers see the recorded torque (what the plant received); steps without a
    recorded command are skipped. The rate is the recorded controller's (its
    ``controller/configuration``); only for a bag without one, the median sample period.

    Returns
    -------
    dict
        ``t``, ``tau_recorded``, ``tau_new`` [N m], ``estimate_names`` and ``estimates``
        ``(steps, n)`` of the new controller, and ``config`` (the one actually used).

    """
    c = run.columns
    if math.isfinite(run.rate):
        config = config.replace(rate=float(run.rate))
    controller = SeaController(config)
    tau_new = np.full(run.steps, math.nan)
    est = np.full((run.steps, len(controller.estimate_names)), math.nan)
    setpoint = np.nan_to_num(c['setpoint'], nan=0.0)
    for k in range(run.steps):
        applied = c['tau_m'][k]
        y = (c['theta_m_meas'][k], c['theta_l_meas'][k])
        if not (math.isfinite(applied) and math.isfinite(y[0]) and math.isfinite(y[1])):
            continue
        tau_new[k] = controller.step(y, setpoint[k], applied=applied)
        est[k] = controller.estimates()
    return {'t': c['t'], 'tau_recorded': c['tau_m'], 'tau_new': tau_new,
            'estimate_names': controller.estimate_names, 'estimates': est, 'config': config}


def setpoint_step_time(run: RecordedRun):
    """Time [s] of the largest setpoint jump in the run (None if constant)."""
    c = run.columns
    ok = np.isfinite(c['setpoint'])
    return step_time(c['setpoint'][ok], c['t'][ok])
