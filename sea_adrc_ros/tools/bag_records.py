"""
The bag loader: a recorded bag's producer of :class:`~sea_adrc_ros.core.record.RunRecord`.

A bag written by the recorder holds the package's topics as CDR. :func:`load_recorded_run`
deserializes them (``rclpy.serialization``; no node, no executor) and aligns everything on the
measurement stamps: the plant stamps both angles of sample k with ``t_k``, the controller
stamps the command answering it with the same ``t_k``. A bag of a hardware run, without the
simulator's ``plant/true_state``, still gives measurements, commands and estimates; a bag of
the K-form nodes gives one record per actuator (:func:`load_multi_bag`).

The run is what the recorded ``controller/configuration`` says, else what the bag's topics
say (:func:`variant_from_topics`), never the file name (docs/reports.md). The record's other
producers are the offline runner (:mod:`sea_adrc_ros.core.runner`) and the ROS run logger
(:mod:`sea_adrc_ros.tools.run_logger`); tools only read records
(:mod:`sea_adrc_ros.tools.analysis`).
"""
import functools
import math

import numpy as np
from sea_adrc_ros.bag.reader import BagReader
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.errors import InputError, one_line
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.record import empty_columns, RunRecord, TRUTH_COLUMNS
from sea_adrc_ros.core.runner import actuator_label
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, EXCITATION_VARIANTS, VARIANTS
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import configuration_from_message, stamp_to_ns
from sea_adrc_ros.tools.analysis import (CLOCK, clock_of, load_step_events, noise_free_twin_torque,
                                         SIM_TIME, TIME_ORIGIN)

__all__ = ['RecordedRun', 'load_recorded_run', 'guess_mode', 'describe_run',
           'variant_from_topics', 'TOPICS', 'TOPIC_TYPES', 'is_multi_actuator_bag',
           'load_multi_bag', 'MULTI_TOPICS', 'MULTI_TOPIC_TYPES', 'ACTUATOR', 'PUBLISHED_EXTRAS']

TOPICS = {
    'motor': topics.MOTOR_STATE, 'load': topics.LOAD_STATE, 'command': topics.TORQUE_COMMAND,
    'setpoint': topics.SETPOINT, 'estimates': topics.ESTIMATES, 'truth': topics.TRUE_STATE,
    'diagnostics': topics.DIAGNOSTICS, 'controller_configuration': topics.CONTROLLER_CONFIGURATION,
    'plant_configuration': topics.PLANT_CONFIGURATION,
}

TOPIC_TYPES = {
    'motor': 'sensor_msgs/msg/JointState', 'load': 'sensor_msgs/msg/JointState',
    'command': 'sensor_msgs/msg/JointState', 'setpoint': 'std_msgs/msg/Float64',
    'estimates': 'sensor_msgs/msg/JointState', 'truth': 'sensor_msgs/msg/JointState',
    'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'controller_configuration': 'std_msgs/msg/String',
    'plant_configuration': 'std_msgs/msg/String',
}
"""The message type each of :data:`TOPICS` must hold (docs/ros.md, Topics)."""

PUBLISHED_EXTRAS = ('setpoint', 'tau_m', 'tau_unsaturated', 'tau_load_hat')
"""What the controller node appends to its ``estimate_names`` on ``controller/estimates``."""


RecordedRun = RunRecord
"""A recorded run is a :class:`~sea_adrc_ros.core.record.RunRecord` like any other."""


def _deserializer(path, topic, type_name):
    from rclpy.serialization import deserialize_message

    from sea_adrc_ros.ros.contract import message_class
    cls = message_class(type_name)

    def decode(data):
        try:
            return deserialize_message(data, cls)
        except RuntimeError:          # rclpy's RMWError: not CDR of this type
            raise InputError(f'{path}: {topic}: a message is not a valid {type_name} '
                             '(damaged or foreign data)') from None
    return decode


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


@functools.lru_cache(maxsize=None)
def _estimate_names_of(mode):
    """Return ``{variant: estimate_names}`` of every variant of ``mode`` (default designs)."""
    return {v: tuple(SeaController(ControllerConfig.default(mode, variant=v)).estimate_names)
            for v in VARIANTS[mode]}


OPEN_LOOP_TOLERANCE = 1e-9
"""[N m] How close an open-loop command is to its setpoint (:func:`variant_from_topics`)."""


def _sends_its_setpoint(estimate_names, estimates):
    """
    Tell whether recorded extras-only estimates are those of ``open_loop``.

    Its law is the setpoint: the unsaturated torque equals the setpoint on at least half of
    the samples where both are recorded (the engage and stop ramps scale the others).
    """
    names = list(estimate_names)
    if estimates is None or 'setpoint' not in names or 'tau_unsaturated' not in names:
        return False
    estimates = np.asarray(estimates, dtype=float)
    setpoint = estimates[:, names.index('setpoint')]
    torque = estimates[:, names.index('tau_unsaturated')]
    known = np.isfinite(setpoint) & np.isfinite(torque)
    if not known.any():
        return False
    close = np.abs(torque[known] - setpoint[known]) <= OPEN_LOOP_TOLERANCE
    return 2 * int(close.sum()) >= int(known.sum())


def variant_from_topics(mode, estimate_names=(), diagnostics_variant='', estimates=None):
    """
    Return the controller variant a bag's topics name, '' if they do not.

    For a bag without ``controller/configuration``: the ``controller`` value of the
    controller's ``/diagnostics`` if recorded, else the variants of ``mode`` whose estimates
    are the ones recorded on ``controller/estimates`` (``'gpio or gpio_steady'`` when several
    have the same); ``'open_loop'`` when they are the node's extras only (that variant has no
    observer) and its unsaturated torque is its setpoint (its law; a ``torque_excitation``
    hides it, the bag then names no variant). Never from the file or folder name.

    Parameters
    ----------
    mode : {'force', 'position'}
        The run's mode (:func:`guess_mode`).
    estimate_names : sequence of str
        The names of ``controller/estimates`` (the node's extras included).
    diagnostics_variant : str
        The ``controller`` value of the controller's diagnostics ('' if none).
    estimates : array, optional
        The recorded estimates ``(steps, len(estimate_names))``, for the ``open_loop``
        rule: the unsaturated torque [N m] against the setpoint [N m].

    """
    if diagnostics_variant:
        return diagnostics_variant
    names = tuple(n for n in estimate_names if n not in PUBLISHED_EXTRAS)
    if mode not in VARIANTS:
        return ''
    if not names:
        return EXCITATION_VARIANTS[0] if _sends_its_setpoint(estimate_names, estimates) else ''
    return ' or '.join(v for v, known in _estimate_names_of(mode).items() if known == names)


def describe_run(controller_config, plant_config, diagnostics, estimate_names, t, tau_load,
                 plant_time_offset=0.0, estimates=None):
    """
    Return what a bag says about its run: mode, variant, rate, model, events, and how known.

    From the recorded ``controller/configuration`` and ``plant/configuration`` (the first of
    each: the configuration at the start). Without them, the stated fallbacks: mode from
    :func:`guess_mode`, the variant from the topics (:func:`variant_from_topics`), the rate
    from the median sample period, Table 1 as the model, load-torque steps from the recorded
    truth (:func:`load_step_events`); ``source`` says which.

    Parameters
    ----------
    controller_config, plant_config : dict or None
        The first recorded configuration of each (decoded JSON).
    diagnostics : dict
        ``mode`` and ``controller`` values of the controller's diagnostics, if recorded.
    estimate_names : sequence of str
        Names of ``controller/estimates``.
    t : array
        Sample times [s] from the first sample.
    tau_load : array or None
        Recorded true load torque [N m] per sample.
    plant_time_offset : float
        [s] Subtracted from the plant's event times to put them on the axis of ``t``.
    estimates : array, optional
        The recorded estimates per sample (for :func:`variant_from_topics`).

    Raises
    ------
    InputError
        If a recorded configuration is not one a controller or a plant can have.

    """
    if controller_config:
        settings = {k: v for k, v in controller_config.items()
                    if k in {s.name for s in CONTROLLER_SETTINGS}}
        try:
            config = ControllerConfig.from_settings(settings)
        except (ValueError, TypeError) as error:
            raise InputError(f'{topics.CONTROLLER_CONFIGURATION}: not a controller '
                             f'configuration ({error})') from None
        described = {'mode': config.mode, 'variant': config.variant, 'rate': config.rate,
                     'model': config.model, 'config': config, 'source': 'recorded'}
    else:
        mode = guess_mode(None, estimate_names, diagnostics.get('mode'))
        described = {'mode': mode,
                     'variant': variant_from_topics(mode, estimate_names,
                                                    diagnostics.get('controller', ''),
                                                    estimates),
                     'rate': 1.0 / float(np.median(np.diff(t))) if t.size > 1 else math.nan,
                     'model': SeaParameters(), 'config': None, 'source': 'fallback'}
    if plant_config and 'events' in plant_config:
        try:
            described['events'] = tuple(float(e) - plant_time_offset
                                        for e in plant_config['events'])
        except (TypeError, ValueError):
            raise InputError(f'{topics.PLANT_CONFIGURATION}: events must be a list of times '
                             f'[s], got {plant_config["events"]!r}') from None
    else:
        described['events'] = load_step_events(t, tau_load)
    return described


def _roles(reader, path):
    """
    Return ``{recorded topic: role}`` for the package's topics in ``reader``.

    Raises
    ------
    InputError
        If one of them holds another message type than :data:`TOPIC_TYPES` says.

    """
    role = {}
    for topic, info in reader.topics.items():
        for key, name in TOPICS.items():
            bare = name.lstrip('/')
            if topic.lstrip('/') == bare or topic.endswith('/' + bare):
                if info.msg_type != TOPIC_TYPES[key]:
                    raise InputError(f'{path}: topic {topic} holds {info.msg_type or "?"}, '
                                     f'not {TOPIC_TYPES[key]}')
                role[topic] = key
    return role


def load_recorded_run(path, motor_joint=None, load_joint=None) -> RecordedRun:
    """
    Read a bag into a :class:`RecordedRun` (see the module docstring).

    The time column ``t`` runs from the bag's first measurement pair [s]; the record's
    ``configuration`` keeps that pair's absolute stamp (:data:`TIME_ORIGIN`, [ns]) and the
    bag's clock (:data:`CLOCK`, :func:`clock_of`). The plant's event times are plant time:
    on sim time that is the stamps' clock, so they move with the axis; on a wall clock the
    plant's time starts with its first sample, so they are kept.

    Parameters
    ----------
    path : str or Path
        ``.mcap`` file or bag folder.
    motor_joint, load_joint : str, optional
        Joint names to pick from the state messages (default: the first joint of each).

    Raises
    ------
    InputError
        If ``path`` is missing, not an MCAP bag, holds a package topic with another type or
        damaged messages, or has no motor/load measurement pairs.

    """
    reader = BagReader(path)           # InputError naming the file if it is no bag
    # recorded names are absolute ('/motor/joint_state', or under a namespace)
    role = _roles(reader, path)
    decode = {topic: _deserializer(path, topic, reader.topics[topic].msg_type)
              for topic in role}
    motor, load, command, estimates, truth = {}, {}, {}, {}, {}
    setpoints = []                       # (log_time_ns, value)
    estimate_names = ()
    diagnostics = {}
    configurations = {'controller_configuration': [], 'plant_configuration': []}

    def pick(msg, joint):
        names = list(msg.name)
        i = names.index(joint) if joint in names else 0
        return float(msg.position[i]) if len(msg.position) > i else math.nan

    topic = 'the bag'                    # where a damaged message is reported
    try:
        for m in reader.messages(topics=set(role)):
            topic = m.topic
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
    except InputError:                   # a damaged chunk or message: names the file
        raise
    except ValueError as error:          # a configuration that is not a JSON object
        raise InputError(f'{path}: {topic}: {one_line(error)}') from None
    stamps = np.array(sorted(set(motor) & set(load)), dtype=np.int64)
    if stamps.size == 0:
        raise InputError(f'{path}: no motor/load measurement pairs with matching stamps')
    origin = int(stamps[0])
    clock = clock_of(origin)
    t = (stamps - origin) / 1e9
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
        rows = [estimates.get(int(s), np.full(width, np.nan)) for s in stamps]
        if any(row.shape != (width,) for row in rows):
            raise InputError(f'{path}: {topics.ESTIMATES}: messages with different numbers '
                             'of estimates')
        est = np.array(rows)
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
    try:
        about = describe_run(controllers[0] if controllers else None,
                             plants[0] if plants else None, diagnostics, estimate_names, t,
                             columns['tau_load'] if has_truth else None,
                             plant_time_offset=origin / 1e9 if clock == SIM_TIME else 0.0,
                             estimates=est)
    except InputError as error:
        raise InputError(f'{path}: {error}') from None
    return RunRecord(label=about['variant'] or 'unknown controller', mode=about['mode'],
                     columns=columns, rate=about['rate'], variant=about['variant'],
                     estimate_names=tuple(estimate_names), estimates=est,
                     model=about['model'], has_truth=has_truth, events=about['events'],
                     source=str(path),
                     configuration={'topics': {k: v.count for k, v in reader.topics.items()},
                                    'controller': controllers, 'plant': plants,
                                    'described_by': about['source'],
                                    'controller_config': about['config'],
                                    TIME_ORIGIN: origin, CLOCK: clock},
                     clean_torque=noise_free_twin_torque(
                         plants[0] if plants else None,
                         controllers[0] if controllers else None, about['config'],
                         columns['setpoint']))


# -- bags of the K-form nodes (issue 12) ------------------------------------------------------

MULTI_TOPICS = {
    'joints': topics.JOINT_STATES, 'commands': topics.TORQUE_COMMANDS,
    'setpoints': topics.SETPOINTS, 'estimates': topics.ESTIMATES, 'truth': topics.TRUE_STATE,
    'diagnostics': topics.DIAGNOSTICS,
    'controller_configuration': topics.CONTROLLER_CONFIGURATION,
    'plant_configuration': topics.PLANT_CONFIGURATION,
}
"""The K-form topics :func:`load_multi_bag` reads (docs/ros.md, "Many actuators")."""

MULTI_TOPIC_TYPES = {
    'joints': 'sensor_msgs/msg/JointState', 'commands': 'sensor_msgs/msg/JointState',
    'setpoints': 'std_msgs/msg/Float64MultiArray', 'estimates': 'sensor_msgs/msg/JointState',
    'truth': 'sensor_msgs/msg/JointState', 'diagnostics': 'diagnostic_msgs/msg/DiagnosticArray',
    'controller_configuration': 'std_msgs/msg/String',
    'plant_configuration': 'std_msgs/msg/String',
}
"""The message type each of :data:`MULTI_TOPICS` must hold."""

ACTUATOR = 'actuator'
"""Key of a K bag's loaded record's ``configuration``: the actuator's name."""


def _matches(recorded, name):
    bare = name.lstrip('/')
    return recorded.lstrip('/') == bare or recorded.endswith('/' + bare)


def is_multi_actuator_bag(reader_or_path) -> bool:
    """
    Tell whether a bag was recorded from the K-form nodes (``actuators`` not empty).

    It is when it holds ``joint_states`` or ``torque_commands`` and neither of the single
    form's ``motor/joint_state`` and ``load/joint_state``; a bag of both forms is read as a
    single-actuator bag, as before the K form existed.

    Parameters
    ----------
    reader_or_path : BagReader or str or Path
        An open bag, or the ``.mcap`` file or bag folder to open.

    Raises
    ------
    InputError
        If a path is given that is no MCAP bag (:class:`~sea_adrc_ros.bag.reader.BagReader`).

    """
    reader = reader_or_path if isinstance(reader_or_path, BagReader) \
        else BagReader(reader_or_path)
    recorded = list(reader.topics)

    def has(name):
        return any(_matches(topic, name) for topic in recorded)
    single = has(topics.MOTOR_STATE) or has(topics.LOAD_STATE)
    return not single and (has(topics.JOINT_STATES) or has(topics.TORQUE_COMMANDS))


def _multi_roles(reader, path):
    """Return ``{recorded topic: role}`` of :data:`MULTI_TOPICS`, their types checked."""
    role = {}
    for topic, info in reader.topics.items():
        for key, name in MULTI_TOPICS.items():
            if _matches(topic, name):
                if info.msg_type != MULTI_TOPIC_TYPES[key]:
                    raise InputError(f'{path}: topic {topic} holds {info.msg_type or "?"}, '
                                     f'not {MULTI_TOPIC_TYPES[key]}')
                role[topic] = key
    return role


@functools.lru_cache(maxsize=64)
def _layout(names):
    """
    Return ``{actuator: (names, indices)}`` of a tuple of ``<actuator>.<name>`` names.

    Cached: a node publishes the same names in every message, so each message is split by
    indexing its values once per actuator.
    """
    per = {}
    for i, key in enumerate(names):
        actuator, dot, name = key.partition('.')
        if dot:
            own = per.setdefault(actuator, ([], []))
            own[0].append(name)
            own[1].append(i)
    return {a: (tuple(n), np.array(i, dtype=np.intp)) for a, (n, i) in per.items()}


def _split_names(names, values):
    """Return ``{actuator: (names, values array)}`` of ``<actuator>.<name>`` values."""
    layout = _layout(tuple(names))
    values = np.asarray(values, dtype=float)
    if values.shape != (len(names),):
        return {}                      # names and values that do not pair up: not named
    return {a: (own, values[i]) for a, (own, i) in layout.items()}


def _multi_actuators(path, controller, plant, estimate_actuators):
    """
    Return ``[(actuator, motor joint, load joint, controller entry, plant entry)]``.

    From the first ``controller/configuration`` (its ``actuators`` and each one's
    ``motor_joint``/``load_joint``), else the first ``plant/configuration``, else the
    actuators named on ``controller/estimates`` with the default joints ``<a>_motor``,
    ``<a>_load``.
    """
    from sea_adrc_ros.ros.msgs import actuator_configuration
    source = controller or plant or {}
    names = source.get('actuators') or list(estimate_actuators)
    if not isinstance(names, list) or not names \
            or not all(isinstance(n, str) and n for n in names):
        raise InputError(f'{path}: no actuators: neither {topics.CONTROLLER_CONFIGURATION} '
                         f'nor {topics.PLANT_CONFIGURATION} nor {topics.ESTIMATES} name them')
    out = []
    for name in names:
        entry = controller.get(name) if controller else None
        if controller and not isinstance(entry, dict):
            raise InputError(f'{path}: {topics.CONTROLLER_CONFIGURATION}: no settings for '
                             f'actuator {name!r}')
        try:
            own_plant = actuator_configuration(plant, name) if plant else None
        except KeyError:
            own_plant = None
        joints = entry or own_plant or {}
        out.append((name, str(joints.get('motor_joint', f'{name}_motor')),
                    str(joints.get('load_joint', f'{name}_load')), entry, own_plant))
    return out


def load_multi_bag(path) -> dict:
    """
    Read a bag of the K-form nodes into one :class:`RecordedRun` per actuator.

    Each record is what :func:`load_recorded_run` gives for a single bag, on the same time
    axis (from the bag's first sample whose measurements hold any actuator's joints): the
    actuator's motor and load joints from ``joint_states``; its torque from
    ``torque_commands`` (the entry of its motor joint, the first answer per stamp: a stop's
    zero command reuses the last stamp); its setpoint from ``<a>.setpoint`` of
    ``controller/estimates``, else ``setpoints`` (its index in ``actuators``, held from the
    message's log time); its estimates ``<a>.<name>`` and truth ``<a>.<name>`` from
    ``controller/estimates`` and ``plant/true_state``. Mode, variant, rate and model are the
    actuator's entry of the first ``controller/configuration``; the events its part of
    ``plant/configuration`` (the fallbacks of :func:`describe_run` without them).

    Parameters
    ----------
    path : str or Path
        ``.mcap`` file or bag folder.

    Returns
    -------
    dict of str -> RecordedRun
        Per actuator, in ``actuators`` order; labelled ``<actuator>/<variant>``, with
        ``configuration[ACTUATOR]``, :data:`TIME_ORIGIN` and :data:`CLOCK`.

    Raises
    ------
    InputError
        One line naming the file: no MCAP bag, a K-form topic with another type, damaged
        messages, no actuators named, or an actuator without motor/load measurement pairs.

    """
    reader = BagReader(path)
    role = _multi_roles(reader, path)
    decode = {topic: _deserializer(path, topic, reader.topics[topic].msg_type)
              for topic in role}
    joints, commands, estimates, truth = {}, {}, {}, {}   # stamp -> per message content
    setpoints = []                                        # (log_time_ns, values)
    configurations = {'controller_configuration': [], 'plant_configuration': []}
    diagnostics = {}                                      # actuator -> {mode, controller}
    topic = 'the bag'
    try:
        for m in reader.messages(topics=set(role)):
            topic = m.topic
            msg = decode[m.topic](m.data)
            kind = role[m.topic]
            if kind == 'joints':
                joints.setdefault(_stamp_ns(msg), {}).update(zip(msg.name, msg.position))
            elif kind == 'commands':
                answered = commands.setdefault(_stamp_ns(msg), {})
                for joint, effort in zip(msg.name, msg.effort):
                    answered.setdefault(joint, float(effort))
            elif kind == 'setpoints':
                setpoints.append((m.log_time, [float(v) for v in msg.data]))
            elif kind == 'estimates':
                estimates[_stamp_ns(msg)] = _split_names(msg.name, msg.position)
            elif kind == 'truth':
                truth[_stamp_ns(msg)] = _split_names(msg.name, msg.position)
            elif kind in configurations:
                configurations[kind].append(configuration_from_message(msg))
            elif kind == 'diagnostics':
                for status in msg.status:
                    values = {kv.key: kv.value for kv in status.values}
                    if 'actuator' in values:
                        own = diagnostics.setdefault(values['actuator'], {})
                        own.update({k: values[k] for k in ('mode', 'controller')
                                    if k in values})
    except InputError:
        raise
    except ValueError as error:          # a configuration that is not a JSON object
        raise InputError(f'{path}: {topic}: {one_line(error)}') from None
    controllers = configurations['controller_configuration']
    plants = configurations['plant_configuration']
    named = dict.fromkeys(a for row in estimates.values() for a in row)   # in their order
    actuators = _multi_actuators(path, controllers[0] if controllers else None,
                                 plants[0] if plants else None, list(named))
    order = [a[0] for a in actuators]
    all_stamps = sorted(joints)
    if not all_stamps:
        raise InputError(f'{path}: no {topics.JOINT_STATES} measurements')
    origin = int(all_stamps[0])
    clock = clock_of(origin)
    records = {}
    for name, motor_joint, load_joint, entry, plant_entry in actuators:
        stamps = np.array([s for s in all_stamps
                           if motor_joint in joints[s] and load_joint in joints[s]],
                          dtype=np.int64)
        if stamps.size == 0:
            raise InputError(f'{path}: actuator {name}: no {motor_joint}/{load_joint} '
                             f'measurement pairs on {topics.JOINT_STATES}')
        t = (stamps - origin) / 1e9
        columns = empty_columns(stamps.size)
        columns.update({
            't': t,
            'theta_m_meas': np.array([joints[s][motor_joint] for s in stamps], float),
            'theta_l_meas': np.array([joints[s][load_joint] for s in stamps], float),
            'tau_m': np.array([commands.get(int(s), {}).get(motor_joint, math.nan)
                               for s in stamps], float),
        })
        estimate_names, est = (), None
        own = [(i, estimates[s][name]) for i, s in enumerate(stamps.tolist())
               if name in estimates.get(s, {})]
        if own:
            estimate_names = own[0][1][0]
            if any(n != estimate_names for _, (n, _) in own):
                raise InputError(f'{path}: {topics.ESTIMATES}: actuator {name}: messages '
                                 'with different estimates')
            est = np.full((stamps.size, len(estimate_names)), math.nan)
            for i, (_, values) in own:
                est[i] = values
        if est is not None and 'setpoint' in estimate_names:
            columns['setpoint'] = est[:, estimate_names.index('setpoint')]
        elif setpoints:
            index = order.index(name)
            log_times = np.array([lt for lt, _ in setpoints])
            values = np.array([v[index] if len(v) > index else math.nan
                               for _, v in setpoints])
            idx = np.searchsorted(log_times, stamps, side='right') - 1
            columns['setpoint'] = np.where(idx >= 0, values[np.clip(idx, 0, None)], math.nan)
        own_truth = [(i, truth[s][name]) for i, s in enumerate(stamps.tolist())
                     if name in truth.get(s, {})]
        has_truth = bool(own_truth)
        for i, (names, values) in own_truth:
            for key, column in TRUTH_COLUMNS.items():
                if key in names:
                    columns[column][i] = values[names.index(key)]
        settings = None
        if entry is not None:
            settings = {k: v for k, v in entry.items() if k not in ('motor_joint', 'load_joint')}
        try:
            about = describe_run(settings, plant_entry, diagnostics.get(name, {}),
                                 estimate_names, t,
                                 columns['tau_load'] if has_truth else None,
                                 plant_time_offset=origin / 1e9 if clock == SIM_TIME else 0.0,
                                 estimates=est)
        except InputError as error:
            raise InputError(f'{path}: actuator {name}: {error}') from None
        variant = about['variant']
        records[name] = RunRecord(
            label=actuator_label(name, variant or 'unknown controller'), mode=about['mode'],
            columns=columns, rate=about['rate'], variant=variant,
            estimate_names=estimate_names, estimates=est, model=about['model'],
            has_truth=has_truth, events=about['events'], source=str(path),
            configuration={ACTUATOR: name, 'motor_joint': motor_joint,
                           'load_joint': load_joint,
                           'topics': {k: v.count for k, v in reader.topics.items()},
                           'controller': controllers, 'plant': plants,
                           'described_by': about['source'],
                           'controller_config': about['config'],
                           TIME_ORIGIN: origin, CLOCK: clock})
    return records
