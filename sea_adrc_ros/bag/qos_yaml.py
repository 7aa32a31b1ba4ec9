"""
QoS profiles in rosbag2's YAML form (metadata version 9, ROS 2 Jazzy) and rosbag2's adaptation.

A profile is a plain dict with exactly rosbag2's keys::

    history: keep_last | keep_all | system_default | unknown
    depth: int
    reliability: reliable | best_effort | system_default | best_available | unknown
    durability: volatile | transient_local | system_default | best_available | unknown
    deadline: {sec: int, nsec: int}            # RMW_DURATION_INFINITE = 9223372036 s 854775807 ns
    lifespan: {sec: int, nsec: int}
    liveliness: automatic | manual_by_topic | system_default | best_available | unknown
    liveliness_lease_duration: {sec: int, nsec: int}
    avoid_ros_namespace_conventions: bool

MCAP channels carry a YAML *string* of a list of these (``offered_qos_profiles``); the v9
``metadata.yaml`` carries the list itself. Older bags (v8 and before) used integers for the
policies; :func:`load_profiles` accepts both. The module imports rclpy only inside the two
conversion functions :func:`profile_from_rclpy` and :func:`profile_to_rclpy`.
"""
import yaml

__all__ = ['INFINITE_NS', 'adapt_offer_to_recorded', 'adapt_request_to_offers', 'dump_profiles',
           'load_profiles', 'profile_from_rclpy', 'profile_to_rclpy']

INFINITE_NS = 2 ** 63 - 1  # RMW_DURATION_INFINITE [ns]
_KEYS = ('history', 'depth', 'reliability', 'durability', 'deadline', 'lifespan', 'liveliness',
         'liveliness_lease_duration', 'avoid_ros_namespace_conventions')
_TIME_KEYS = ('deadline', 'lifespan', 'liveliness_lease_duration')
# rmw enum values (integer form of metadata <= v8) -> rosbag2 v9 strings.
_ENUMS = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}
# rosbag2 reads these pre-RMW_DURATION_INFINITE "infinities" of Foxy-era bags as infinite.
_FOXY_INFINITES = {(0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF),
                   divmod(0x7FFFFFFFFFFFFFFF, 10 ** 9)}


def _time(ns):
    sec, nsec = divmod(int(ns), 10 ** 9)
    return {'sec': sec, 'nsec': nsec}


def _time_ns(node):
    sec, nsec = int(node['sec']), int(node['nsec'])
    if (sec, nsec) in _FOXY_INFINITES:
        return INFINITE_NS
    return min(sec * 10 ** 9 + nsec, INFINITE_NS)


def _normalise(profile):
    out = {}
    for key in _KEYS:
        value = profile[key]
        if key in _ENUMS:
            value = _ENUMS[key][value] if isinstance(value, int) else str(value).lower()
            if value not in _ENUMS[key].values():
                raise ValueError(f'{key} {value!r} is not one of '
                                 f'{sorted(_ENUMS[key].values())}')
        elif key in _TIME_KEYS:
            value = _time(_time_ns(value))
        elif key == 'depth':
            value = int(value)
        else:
            value = bool(value)
        out[key] = value
    return out


def dump_profiles(profiles):
    """
    Return the YAML string rosbag2 puts in an MCAP channel's ``offered_qos_profiles``.

    Parameters
    ----------
    profiles : list of dict
        Profiles with the keys listed in the module docstring.

    """
    if not profiles:
        return ''
    return yaml.safe_dump([_normalise(p) for p in profiles], default_flow_style=False,
                          sort_keys=False).rstrip('\n')


def load_profiles(serialized):
    """
    Parse ``offered_qos_profiles`` (YAML string or already-parsed list) into profile dicts.

    Raises
    ------
    ValueError
        If the text is not a list of complete profiles.

    """
    if serialized in ('', None):
        return []
    try:
        items = yaml.safe_load(serialized) if isinstance(serialized, str) else serialized
    except yaml.YAMLError as exc:
        raise ValueError(f'offered_qos_profiles is not YAML: {" ".join(str(exc).split())}') \
            from None
    if not isinstance(items, list):
        raise ValueError(f'offered_qos_profiles is not a list: {serialized!r:.80}')
    try:
        return [_normalise(item) for item in items]
    except (KeyError, TypeError, OverflowError) as exc:
        raise ValueError(f'incomplete QoS profile in offered_qos_profiles: {exc}') from exc


def adapt_request_to_offers(offers, depth):
    """
    Subscription profile that connects to every offering publisher (rosbag2's rule).

    Reliable only if all publishers are reliable, transient-local only if all are; deadline,
    lifespan and liveliness left at their defaults (they never block a match).

    Parameters
    ----------
    offers : list of dict
        The publishers' offered profiles (from the graph).
    depth : int > 0
        Keep-last queue depth [messages] of the recorder's subscription.

    """
    if depth < 1:
        raise ValueError(f'depth must be >= 1, got {depth}')
    reliable = bool(offers) and all(p['reliability'] == 'reliable' for p in offers)
    latched = bool(offers) and all(p['durability'] == 'transient_local' for p in offers)
    return {
        'history': 'keep_last', 'depth': int(depth),
        'reliability': 'reliable' if reliable else 'best_effort',
        'durability': 'transient_local' if latched else 'volatile',
        'deadline': _time(0), 'lifespan': _time(0), 'liveliness': 'system_default',
        'liveliness_lease_duration': _time(0), 'avoid_ros_namespace_conventions': False,
    }


def adapt_offer_to_recorded(recorded, depth):
    """
    Choose the publisher profile for replay from the recorded offers (rosbag2 player's rule).

    If all recorded offers agree on the policies that affect matching (reliability,
    durability, deadline, liveliness and its lease), that profile is offered with keep-last
    ``depth``; otherwise (or with none recorded) the rosbag2 default: reliable, volatile.

    Parameters
    ----------
    recorded : list of dict
        Offered profiles stored in the bag for the topic.
    depth : int > 0
        Keep-last depth [messages] of the replay publisher.

    """
    if depth < 1:
        raise ValueError(f'depth must be >= 1, got {depth}')
    default = {
        'history': 'keep_last', 'depth': int(depth), 'reliability': 'reliable',
        'durability': 'volatile', 'deadline': _time(0), 'lifespan': _time(0),
        'liveliness': 'system_default', 'liveliness_lease_duration': _time(0),
        'avoid_ros_namespace_conventions': False}
    if not recorded:
        return default
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    first = _normalise(recorded[0])
    if any(_normalise(p)[k] != first[k] for p in recorded[1:] for k in keys):
        return default
    out = dict(first)
    out['history'] = 'keep_last'
    out['depth'] = int(depth)
    for key in ('reliability', 'durability', 'liveliness'):
        if out[key] in ('unknown', 'best_available'):
            out[key] = default[key]
    return out


def profile_from_rclpy(qos):
    """Convert an ``rclpy.qos.QoSProfile`` (e.g. from ``TopicEndpointInfo``) to a profile dict."""
    return {
        'history': qos.history.name.lower(), 'depth': int(qos.depth),
        'reliability': qos.reliability.name.lower(), 'durability': qos.durability.name.lower(),
        'deadline': _time(qos.deadline.nanoseconds), 'lifespan': _time(qos.lifespan.nanoseconds),
        'liveliness': qos.liveliness.name.lower(),
        'liveliness_lease_duration': _time(qos.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': bool(qos.avoid_ros_namespace_conventions),
    }


def profile_to_rclpy(profile):
    """
    Convert a profile dict to an ``rclpy.qos.QoSProfile`` usable for a publisher/subscription.

    ``unknown`` history becomes keep-last (an endpoint query reports ``unknown``/0 for remote
    publishers); a depth of 0 becomes 1.
    """
    from rclpy.duration import Duration
    from rclpy.qos import (DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile,
                           ReliabilityPolicy)
    p = _normalise(profile)
    history = HistoryPolicy[p['history'].upper()]
    if history in (HistoryPolicy.UNKNOWN, HistoryPolicy.SYSTEM_DEFAULT):
        history = HistoryPolicy.KEEP_LAST
    return QoSProfile(
        history=history, depth=max(1, p['depth']),
        reliability=ReliabilityPolicy[p['reliability'].upper()],
        durability=DurabilityPolicy[p['durability'].upper()],
        deadline=Duration(nanoseconds=_time_ns(p['deadline'])),
        lifespan=Duration(nanoseconds=_time_ns(p['lifespan'])),
        liveliness=LivelinessPolicy[p['liveliness'].upper()],
        liveliness_lease_duration=Duration(nanoseconds=_time_ns(p['liveliness_lease_duration'])),
        avoid_ros_namespace_conventions=p['avoid_ros_namespace_conventions'])
