"""
Setpoint source: a time profile (constant, step, sine, piecewise, sums) on ``setpoint``.

Time is the node clock: with ``use_sim_time`` it is the simulation time from ``/clock``
(profile times are absolute sim times); on the system clock profile time 0 is the node start.

K form (``actuators`` non-empty, docs/ros.md "Many actuators"): one profile per actuator
(``<actuator>.profile``, default the node-level ``profile``), published together as
``std_msgs/Float64MultiArray`` on ``setpoints`` in ``actuators`` order.
"""
import math

from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import ClockType
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.settings import ACTUATORS_SETTING, SETPOINT_SETTINGS
from sea_adrc_ros.nodes.parameters import (declare_actuator_settings, declare_settings,
                                           guard_parameters, parse_spec)
from sea_adrc_ros.nodes.process import run_main
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import stamp_to_ns
from sea_adrc_ros.ros.qos import CLOCK_QOS, SETPOINT_QOS
from std_msgs.msg import Float64, Float64MultiArray

__all__ = ['SetpointNode', 'main']


class SetpointNode(Node):
    """
    Publish ``profile(t)`` as ``std_msgs/Float64`` on ``setpoint`` (reliable, transient local).

    Parameters (ROS)
    ----------------
    profile : str or number
        Profile spec as YAML/JSON (see :func:`~sea_adrc_ros.core.profiles.profile_from_spec`),
        or a number for a constant. Units: N m (force mode) or rad (position mode).
        Changeable at runtime; an invalid spec is rejected with the reason.
    rate : float, Hz
        Publication rate on the node clock (timer mode).
    sync_to_clock : bool, read only
        Publish on every ``/clock`` message instead of a timer, only when the value changes:
        the deterministic mode used by the lockstep bringup.
    lookahead_steps : int
        With ``sync_to_clock``: on ``/clock`` = t_k publish the value at sample
        ``k + lookahead_steps``, where ``k = round(t_k * rate)`` and the sample time is
        ``k * (1 / rate)``, computed exactly like the plant and the offline runner. The
        lockstep bringup uses 1, so the value for sample k reaches the controller before
        sample k's measurements, whatever order one executor runs the nodes in.
    """

    def __init__(self, **kwargs):
        super().__init__('setpoint_node', **kwargs)
        self.actuators = tuple(declare_settings(self, [ACTUATORS_SETTING])['actuators'])
        declare_settings(self, SETPOINT_SETTINGS)   # the one table (core.settings)
        profile_setting = [s for s in SETPOINT_SETTINGS if s.name == 'profile']
        self._own = {a: declare_actuator_settings(self, a, profile_setting).get('profile')
                     for a in self.actuators}
        self._profile = self._build(self.get_parameter('profile').value)
        self._profiles = self._actuator_profiles(self._profile, self._own)
        self._lookahead = int(self.get_parameter('lookahead_steps').value)
        self._rate = float(self.get_parameter('rate').value)
        self._candidate = {}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        guard_parameters(self)   # last: it runs first (no parameter can be unset)

        self._pub = (self.create_publisher(Float64MultiArray, topics.SETPOINTS, SETPOINT_QOS)
                     if self.actuators else
                     self.create_publisher(Float64, topics.SETPOINT, SETPOINT_QOS))
        self._last_value = None
        self.published = 0
        sim = self.get_clock().clock_type == ClockType.ROS_TIME and \
            self.get_parameter('use_sim_time').value
        self._t_origin_ns = 0 if sim else self.get_clock().now().nanoseconds
        if self.get_parameter('sync_to_clock').value:
            self._clock_sub = self.create_subscription(Clock, '/clock', self._on_clock,
                                                       CLOCK_QOS)
            self._publish(self._values(0.0))  # initial value, before any /clock
        else:
            period = 1.0 / self._rate
            self._timer = self.create_timer(period, self._on_timer)
            self._on_timer()
        pace = 'at every /clock tick' if self.get_parameter('sync_to_clock').value else \
            f'at {self._rate:g} Hz'
        node_profile = self.get_parameter('profile').value
        profiles = node_profile if not self.actuators else ', '.join(
            f'{a}: {node_profile if self._own[a] is None else self._own[a]!r}'
            for a in self.actuators)
        self.get_logger().info(
            f"setpoint profile{'s' if self.actuators else ''} {profiles!r} on "
            f"{self._pub.topic_name} {pace}, {'sim' if sim else 'node-start'} time, "
            f'lookahead {self._lookahead} steps')

    # -- parameters ------------------------------------------------------------------------
    @staticmethod
    def _build(value):
        return profile_from_spec(parse_spec(value))

    def _actuator_profiles(self, node_profile, own):
        """Each actuator's profile: its own ``<actuator>.profile``, else the node-level one."""
        return [node_profile if own[a] is None else self._build(own[a])
                for a in self.actuators]

    def _on_set_parameters(self, params):
        """Validate only: build the candidate profile(s); committed once rclpy accepted."""
        candidate = {}
        self._candidate = {}
        own = dict(self._own)
        for p in params:
            actuator, _, rest = p.name.partition('.')
            try:
                if p.name == 'profile':
                    candidate['profile'] = self._build(p.value)
                elif actuator in own and rest == 'profile':
                    if p.value is not None:
                        self._build(p.value)          # valid, or the change is refused
                    own[actuator] = p.value
                    candidate['own'] = own
            except (ValueError, TypeError) as exc:
                return SetParametersResult(successful=False,
                                           reason=f'invalid {p.name}: {exc}')
            if p.name == 'lookahead_steps':
                candidate['lookahead'] = int(p.value)
        self._candidate = candidate
        return SetParametersResult(successful=True)

    def _on_parameters_set(self, params):
        candidate, self._candidate = self._candidate, {}
        if not candidate:
            return
        self._profile = candidate.get('profile', self._profile)
        self._own = candidate.get('own', self._own)
        self._profiles = self._actuator_profiles(self._profile, self._own)
        self._lookahead = candidate.get('lookahead', self._lookahead)
        self._last_value = None  # publish the new value at the next opportunity

    # -- publishing ------------------------------------------------------------------------
    def _values(self, t: float):
        """Return the value(s) at profile time ``t`` [s]: a float, or a tuple in the K form."""
        if self.actuators:
            return tuple(p.value(t) for p in self._profiles)
        return self._profile.value(t)

    def _publish(self, value):
        if self.actuators:
            if not all(math.isfinite(v) for v in value):
                return
            msg = Float64MultiArray(data=[float(v) for v in value])
        else:
            if not math.isfinite(value):
                return
            msg = Float64(data=float(value))
        self._last_value = value
        self._pub.publish(msg)
        self.published += 1

    def _on_timer(self):
        t = (self.get_clock().now().nanoseconds - self._t_origin_ns) * 1e-9
        self._publish(self._values(t))

    def _on_clock(self, msg: Clock):
        k = round(stamp_to_ns(msg.clock) * self._rate * 1e-9)
        t = (k + self._lookahead) * (1.0 / self._rate)
        value = self._values(t)
        if value != self._last_value:
            self._publish(value)

    def value_at(self, t: float) -> float:
        """Return the profile value at profile time ``t`` [s] (for tests and tools)."""
        return self._profile.value(t)


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros setpoint_node``."""
    return run_main(SetpointNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
