"""
The controller node's health reports: one DiagnosticStatus per actuator, publisher counts.

The report of each actuator comes from its :class:`~sea_adrc_ros.core.health.HealthWindow`;
the node's state (lifecycle, emergency stop, fault hold, a second publisher) overrides its
level and message. Which keys a status has, in which order, and its name are the topic
binding's (:mod:`sea_adrc_ros.nodes.controller_topics`): the single-actuator status keeps
its keys and name, the K form has one status per actuator.
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from sea_adrc_ros.core.health import ERROR, WARN

__all__ = ['actuator_statuses', 'count_publishers']


def count_publishers(node, watched: dict):
    """Count the publishers of ``watched`` ({key: topic}); WARN when one gets a second."""
    for key, topic in watched.items():
        n = node.count_publishers(node.resolve_topic_name(topic))
        if n > 1 and n != node.publisher_counts[key]:
            node.get_logger().warn(f'{n} publishers on {topic}: a second driver, plant or '
                                   'replay on this graph? (one is expected)')
        node.publisher_counts[key] = n


def actuator_statuses(node) -> list:
    """Return one DiagnosticStatus per actuator of the controller ``node``."""
    now = time.monotonic()
    statuses = []
    extra = [node.resolve_topic_name(topic)
             for key, topic in node.binding.WATCHED_TOPICS.items()
             if node.publisher_counts[key] > 1]
    for a in node.actuators:
        c = node.bank.controllers[a.index] if node.bank is not None else None
        r = a.health.report(now, a.counters(), stale=a.safety.stale,
                            started=a.safety.last_step is not None,
                            output_faults=a.output_faults, has_setpoint=node.has_setpoint,
                            timeout=a.safety.timeout)
        level, message = r.level, r.message
        if node.zeroed():
            level, message = ERROR, 'emergency stop: zero torque'
        elif node.lifecycle_state != 'active':
            message = f'{node.lifecycle_state}: zero torque'
        elif node.fault_hold and a.index not in node.fault_hold:
            level = max(level, WARN)
            message = 'zero torque: another actuator faulted (stop_all_on_fault)'
        if extra:
            level = max(level, WARN)
            message = f'{message}; more than one publisher on {", ".join(extra)}'
        values = {
            'actuator': a.name, 'mode': a.mode,
            'controller': c.config.variant if c else '',
            'lifecycle_state': node.lifecycle_state, 'trigger': node.trigger,
            'emergency_stop': str(node.zeroed()).lower(),
            'emergency_stop_events': str(node.estop_events),
            'stop_all_on_fault': str(node.stop_all_on_fault).lower(),
            'time_resets': str(a.safety.time_resets),
            'command_rate_hz': f'{r.command_rate:.1f}',
            'motor_rate_hz': f'{r.rates["motor"]:.1f}',
            'load_rate_hz': f'{r.rates["load"]:.1f}',
            'setpoint_rate_hz': f'{r.rates.get("setpoint", 0.0):.1f}',
            'steps': str(a.steps), 'stale': str(a.safety.stale),
            'stale_zero_commands': str(a.stale_commands),
            'saturated_fraction': f'{r.saturated_fraction:.4f}' if r.steps else '0',
            'output_faults': str(a.output_faults),
            'last_torque_nm': repr(node.binding.reported_torque(a, c)),
            'setpoint': repr(a.setpoint),
            'torque_limit_nm': repr(c.config.torque_limit if c else math.nan),
        }
        values = {key: values[key] for key in node.binding.STATUS_KEYS}
        values.update(node.binding.status_tail(a))
        for role, counts in a.rejected.items():
            for reason, n in counts.items():
                values[f'rejected.{role}.{reason}'] = str(n)
        statuses.append(DiagnosticStatus(
            level=bytes([level]), name=node.binding.status_name(a), message=message,
            hardware_id=f'{a.motor_joint}+{a.load_joint}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
    return statuses
