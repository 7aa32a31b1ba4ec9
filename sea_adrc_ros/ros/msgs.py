"""
Pure conversions between ROS messages and plain numbers, with input validation.

No node, no clock, no publisher here: every function takes a message or numbers and returns
numbers or a message, so the nodes stay thin and this layer is tested without DDS.

Conventions (docs/ros.md, Topics): angles [rad], velocities [rad/s], torques [N m]; a time
stamp is handled as an integer number of nanoseconds, so matching a command to the measurement
it answers is an exact integer comparison.
"""
import json
import math
from typing import Dict, Iterable, Mapping, Optional, Sequence, Tuple

from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, MultiArrayDimension, String

__all__ = ['MessageRejected', 'REJECT_REASONS', 'stamp_to_ns', 'checked_stamp_ns',
           'ns_to_stamp', 'ns_to_sec', 'set_stamp',
           'sec_to_ns', 'pick_joint', 'joint_state', 'named_values', 'named_values_to_dict',
           'torque_command', 'torque_from_command', 'forward_command', 'setpoint_value',
           'configuration_message', 'configuration_from_message', 'joints_of',
           'torque_commands', 'setpoints_values', 'torques_from_commands', 'efforts_from_array',
           'actuator_configuration']

#: Rejection categories, used as counter keys in diagnostics.
REJECT_REASONS = ('empty', 'size_mismatch', 'unknown_joint', 'duplicate_joint', 'non_finite',
                  'malformed_stamp')

_NS = 1_000_000_000


class MessageRejected(ValueError):
    """
    An input message that must not reach the controller.

    Attributes
    ----------
    category : str
        One of :data:`REJECT_REASONS` (a short key for counting).

    """

    def __init__(self, category: str, reason: str):
        super().__init__(reason)
        self.category = category
        self.reason = reason


# -- time stamps ---------------------------------------------------------------------------
def stamp_to_ns(stamp: Time) -> int:
    """
    ``builtin_interfaces/Time`` -> integer nanoseconds, unchecked.

    For stamps this package wrote (bags, its own commands). A stamp from another publisher
    goes through :func:`checked_stamp_ns`: an unnormalised ``nanosec`` would be read here as
    up to 4.29 s more.
    """
    return int(stamp.sec) * _NS + int(stamp.nanosec)


def checked_stamp_ns(stamp: Time) -> int:
    """
    ``builtin_interfaces/Time`` -> integer nanoseconds, rejecting a malformed stamp.

    Raises
    ------
    MessageRejected
        Category ``'malformed_stamp'`` if ``nanosec`` is not in ``[0, 10**9)`` (a stamp is
        normalised: ``nanosec = 4294967295`` is not 4.29 s) or ``sec`` is negative (a ROS
        time is >= 0).

    """
    sec, nanosec = int(stamp.sec), int(stamp.nanosec)
    if not 0 <= nanosec < _NS:
        raise MessageRejected('malformed_stamp', f'stamp nanosec {nanosec} is not in '
                                                 '[0, 10**9)')
    if sec < 0:
        raise MessageRejected('malformed_stamp', f'stamp sec {sec} is negative')
    return sec * _NS + nanosec


def ns_to_stamp(ns: int) -> Time:
    """Integer nanoseconds (>= 0) -> ``builtin_interfaces/Time``."""
    ns = int(ns)
    if ns < 0:
        raise ValueError(f'a ROS time stamp cannot be negative, got {ns} ns')
    return Time(sec=ns // _NS, nanosec=ns % _NS)


def set_stamp(stamp: Time, ns: int) -> Time:
    """Write ``ns`` [ns] into an existing ``builtin_interfaces/Time`` (reused messages)."""
    stamp.sec, stamp.nanosec = divmod(int(ns), _NS)
    return stamp


def ns_to_sec(ns: int) -> float:
    """Integer nanoseconds -> seconds [s] (float)."""
    return ns / _NS


def sec_to_ns(t: float) -> int:
    """Seconds [s] -> integer nanoseconds, rounded to the nearest nanosecond."""
    t = float(t)
    if not math.isfinite(t):
        raise ValueError(f'time must be finite, got {t!r} s')
    return int(round(t * _NS))


# -- joint states --------------------------------------------------------------------------
def pick_joint(msg: JointState, joint: str) -> Tuple[float, Optional[float]]:
    """
    Position and velocity of one joint of a ``JointState``, picked by name.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        A joint state with ``len(position) == len(name)``; ``velocity`` may be empty; its
        header stamp must be well formed (:func:`checked_stamp_ns`).
    joint : str
        The joint's name.

    Returns
    -------
    position : float
        [rad]
    velocity : float or None
        [rad/s]; ``None`` if the message has no (finite) velocity for the joint.

    Raises
    ------
    MessageRejected
        Empty names or positions, arrays whose lengths differ from ``name``, a joint name
        missing or given twice, a non-finite position, or a malformed header stamp;
        ``category`` says which.

    """
    checked_stamp_ns(msg.header.stamp)
    names = list(msg.name)
    n_pos = len(msg.position)
    if not names or n_pos == 0:
        raise MessageRejected('empty', f'JointState has {len(names)} name(s) and {n_pos} '
                                       'position(s); both must be non-empty')
    if n_pos != len(names):
        raise MessageRejected('size_mismatch', f'JointState has {len(names)} name(s) but '
                                               f'{n_pos} position(s)')
    n_vel = len(msg.velocity)
    if n_vel not in (0, len(names)):
        raise MessageRejected('size_mismatch', f'JointState has {len(names)} name(s) but '
                                               f'{n_vel} velocities')
    count = names.count(joint)
    if count == 0:
        raise MessageRejected('unknown_joint', f'joint {joint!r} not in JointState names '
                                               f'{names}')
    if count > 1:
        raise MessageRejected('duplicate_joint', f'joint {joint!r} appears {count} times')
    i = names.index(joint)
    position = float(msg.position[i])
    if not math.isfinite(position):
        raise MessageRejected('non_finite', f'joint {joint!r} position is {position!r}')
    velocity = float(msg.velocity[i]) if n_vel else None
    if velocity is not None and not math.isfinite(velocity):
        velocity = None
    return position, velocity


def _refuse_repeated_joints(names):
    """Raise ``MessageRejected('duplicate_joint')`` naming every joint that appears twice."""
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise MessageRejected('duplicate_joint', f'joints {twice} appear more than once')


def joints_of(msg: JointState) -> Tuple[int, Dict[str, Tuple[float, Optional[float]]]]:
    """
    Stamp [ns] and every joint of a multi-joint ``JointState`` (the K form's ``joint_states``).

    Returns
    -------
    stamp_ns : int
    joints : dict
        ``{name: (position [rad], velocity [rad/s] or None)}``; a position may be non-finite
        (the caller rejects that joint only); a non-finite velocity is ``None``.

    Raises
    ------
    MessageRejected
        For what spoils the whole message: no names or positions, arrays whose lengths differ
        from ``name``, a joint given twice, a malformed header stamp.

    """
    stamp_ns = checked_stamp_ns(msg.header.stamp)
    names = list(msg.name)
    n_pos, n_vel = len(msg.position), len(msg.velocity)
    if not names or n_pos == 0:
        raise MessageRejected('empty', f'JointState has {len(names)} name(s) and {n_pos} '
                                       'position(s); both must be non-empty')
    if n_pos != len(names) or n_vel not in (0, len(names)):
        raise MessageRejected('size_mismatch', f'JointState has {len(names)} name(s), {n_pos} '
                                               f'position(s) and {n_vel} velocities')
    _refuse_repeated_joints(names)
    joints = {}
    for i, name in enumerate(names):
        velocity = float(msg.velocity[i]) if n_vel else None
        if velocity is not None and not math.isfinite(velocity):
            velocity = None
        joints[name] = (float(msg.position[i]), velocity)
    return stamp_ns, joints


def torque_commands(stamp_ns: int, joints: Sequence[str], torques: Sequence[float]
                    ) -> JointState:
    """Torque commands of several motors, one stamp: ``name=joints``, ``effort`` [N m]."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = list(joints)
    msg.effort = [float(t) for t in torques]
    return msg


def setpoints_values(msg: Float64MultiArray, count: int) -> Tuple[float, ...]:
    """
    Return the ``count`` setpoints of a ``setpoints`` message (actuator order), validated.

    Raises
    ------
    MessageRejected
        ``size_mismatch`` if it does not hold exactly ``count`` values, ``non_finite`` for
        NaN or inf.

    """
    values = tuple(float(v) for v in msg.data)
    if len(values) != count:
        raise MessageRejected('size_mismatch', f'setpoints holds {len(values)} value(s), '
                                               f'expected one per actuator ({count})')
    if not all(math.isfinite(v) for v in values):
        raise MessageRejected('non_finite', f'setpoints {list(values)} are not all finite')
    return values


def joint_state(stamp_ns: int, name: str, position: float,
                velocity: Optional[float] = None) -> JointState:
    """Build a one-joint ``JointState`` (position [rad], optional velocity [rad/s])."""
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = [name]
    msg.position = [float(position)]
    if velocity is not None:
        msg.velocity = [float(velocity)]
    return msg


def named_values(stamp_ns: int, values: Mapping[str, float] = None, *,
                 names: Sequence[str] = None, data: Iterable[float] = None,
                 frame_id: str = '') -> JointState:
    """
    Build a self-describing vector as a ``JointState``: ``name[i]`` labels ``position[i]``.

    Used for ``controller/estimates`` and ``plant/true_state`` (units per name, see
    docs/ros.md). Give either a mapping, or ``names`` and ``data`` of equal length.
    """
    if values is not None:
        names, data = list(values.keys()), list(values.values())
    names = [str(n) for n in names]
    data = [float(v) for v in data]
    if len(names) != len(data):
        raise ValueError(f'{len(names)} names for {len(data)} values')
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.header.frame_id = frame_id
    msg.name = names
    msg.position = data
    return msg


def named_values_to_dict(msg: JointState) -> Dict[str, float]:
    """Inverse of :func:`named_values`: ``{name[i]: position[i]}``."""
    if len(msg.name) != len(msg.position):
        raise MessageRejected('size_mismatch', f'{len(msg.name)} names for '
                                               f'{len(msg.position)} values')
    return {n: float(v) for n, v in zip(msg.name, msg.position)}


# -- commands ------------------------------------------------------------------------------
def torque_command(stamp_ns: int, joint: str, torque: float) -> JointState:
    """
    Motor torque command: ``name=[joint]``, ``effort=[torque]`` [N m].

    ``stamp_ns`` is the stamp of the measurement this command answers, so the latency and the
    answered sample are known from a bag and a lockstep plant can match it exactly.
    """
    msg = JointState()
    msg.header.stamp = ns_to_stamp(stamp_ns)
    msg.name = [joint]
    msg.effort = [float(torque)]
    return msg


def torque_from_command(msg: JointState, joint: str) -> Tuple[int, float]:
    """
    Stamp [ns] and effort [N m] of ``joint`` in a torque command; validated.

    Raises
    ------
    MessageRejected
        If the joint is absent, the arrays are inconsistent, the effort is not finite, or
        the stamp is malformed (:func:`checked_stamp_ns`).

    """
    names = list(msg.name)
    if not names or len(msg.effort) == 0:
        raise MessageRejected('empty', 'torque command has no name or no effort')
    if len(msg.effort) != len(names):
        raise MessageRejected('size_mismatch', f'{len(names)} name(s) but {len(msg.effort)} '
                                               'effort(s) in torque command')
    if joint not in names:
        raise MessageRejected('unknown_joint', f'joint {joint!r} not in command {names}')
    torque = float(msg.effort[names.index(joint)])
    if not math.isfinite(torque):
        raise MessageRejected('non_finite', f'commanded torque is {torque!r}')
    return checked_stamp_ns(msg.header.stamp), torque


def torques_from_commands(msg: JointState,
                          joint_index: Mapping[str, int]) -> Tuple[int, Dict[int, float]]:
    """
    Stamp [ns] and torques of a K-form ``torque_commands`` message, validated whole.

    Parameters
    ----------
    msg : sensor_msgs.msg.JointState
        ``name`` = motor joints (any subset of the actuators), ``effort`` = torques [N m].
    joint_index : mapping
        ``{motor joint: actuator index}``.

    Returns
    -------
    stamp_ns : int
        The answered sample's stamp [ns].
    torques : dict
        ``{actuator index: torque [N m]}``.

    Raises
    ------
    MessageRejected
        No names or efforts, ``effort`` not as long as ``name``, a joint that is not a motor
        joint of this plant or is given twice, a non-finite torque, a malformed stamp.

    """
    names = list(msg.name)
    if not names or len(msg.effort) == 0:
        raise MessageRejected('empty', 'torque_commands has no name or no effort')
    if len(msg.effort) != len(names):
        raise MessageRejected('size_mismatch', f'torque_commands has {len(names)} name(s) but '
                                               f'{len(msg.effort)} effort(s)')
    unknown = [n for n in names if n not in joint_index]
    if unknown:
        raise MessageRejected('unknown_joint', f'joints {unknown} are not motor joints of '
                                               f'this plant {sorted(joint_index)}')
    _refuse_repeated_joints(names)
    torques = {}
    for name, effort in zip(names, msg.effort):
        torque = float(effort)
        if not math.isfinite(torque):
            raise MessageRejected('non_finite', f'commanded torque of {name!r} is {torque!r}')
        torques[joint_index[name]] = torque
    return checked_stamp_ns(msg.header.stamp), torques


def efforts_from_array(msg: Float64MultiArray, count: int) -> Tuple[float, ...]:
    """
    Torques [N m] of an ``effort_commands`` message, one per actuator in order; validated.

    Raises
    ------
    MessageRejected
        ``size_mismatch`` unless it holds exactly ``count`` values, ``non_finite`` for NaN
        or inf.

    """
    torques = tuple(float(v) for v in msg.data)
    if len(torques) != count:
        raise MessageRejected('size_mismatch', f'effort_commands holds {len(torques)} '
                                               f'value(s), expected one per actuator ({count})')
    if not all(math.isfinite(t) for t in torques):
        raise MessageRejected('non_finite', f'effort_commands {list(torques)} are not all '
                                            'finite')
    return torques


def forward_command(torques: Sequence[float], label: str = 'joints') -> Float64MultiArray:
    """
    Build a ros2_control forward-command-controller command (``std_msgs/Float64MultiArray``).

    ``data`` holds one effort [N m] per joint of the forward controller, in its joint order.
    """
    msg = Float64MultiArray()
    data = [float(t) for t in torques]
    msg.layout.dim = [MultiArrayDimension(label=label, size=len(data), stride=len(data))]
    msg.data = data
    return msg


def setpoint_value(msg: Float64) -> float:
    """Setpoint value (N m in force mode, rad in position mode); rejects NaN and inf."""
    value = float(msg.data)
    if not math.isfinite(value):
        raise MessageRejected('non_finite', f'setpoint is {value!r}')
    return value


# -- self-description ----------------------------------------------------------------------
def configuration_message(values: Mapping) -> String:
    """
    Encode a node's configuration as ``std_msgs/String`` holding one JSON object.

    ``inf`` is written as the JSON extension ``Infinity`` (Python reads it back); keys are
    the parameter names of the one table (``core.settings``) plus the node's own.
    """
    return String(data=json.dumps(dict(values), sort_keys=True))


def configuration_from_message(msg: String) -> dict:
    """
    Decode :func:`configuration_message`.

    Raises
    ------
    MessageRejected
        If the text is not a JSON object.

    """
    try:
        values = json.loads(msg.data)
    except ValueError as exc:
        raise MessageRejected('non_finite', f'configuration is not JSON: {exc}') from None
    if not isinstance(values, dict):
        raise MessageRejected('size_mismatch', 'configuration must be a JSON object')
    return values


def actuator_configuration(configuration: Mapping, actuator: str) -> dict:
    """
    One actuator's part of a K-form ``plant/configuration``, keyed like a single plant's.

    ``configuration`` (decoded by :func:`configuration_from_message`) holds
    ``<actuator>.<key>`` for each actuator; the node's own keys (``timing``, ``rate``,
    ``duration``, ``node``) are copied.

    Raises
    ------
    KeyError
        No key of ``actuator`` in ``configuration``.

    """
    prefix = actuator + '.'
    own = {key[len(prefix):]: value for key, value in configuration.items()
           if key.startswith(prefix)}
    if not own:
        raise KeyError(f'no actuator {actuator!r} in the configuration (actuators: '
                       f'{configuration.get("actuators")})')
    shared = {key: configuration[key] for key in ('timing', 'rate', 'duration', 'node')
              if key in configuration}
    return {**shared, **own}
