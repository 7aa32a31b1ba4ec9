"""
Named QoS profiles of the topic contract (docs/ros.md, Topics), each with its reason.

A publisher and a subscription connect only if the publisher offers at least what the
subscription requests: a best-effort publisher never reaches a reliable subscription. Nodes
and drivers should use these constants (or compatible ones) on both ends.
"""
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

__all__ = ['SENSOR_QOS', 'SETPOINT_QOS', 'COMMAND_QOS', 'CLOCK_QOS', 'ANALYSIS_QOS',
           'DIAGNOSTICS_QOS', 'CONFIGURATION_QOS', 'EMERGENCY_STOP_QOS']

# Joint states: best effort, keep last 5. A late sample is worthless to a controller, and a
# RELIABLE sensor stream can block the publisher (the driver) on a slow subscriber. Depth 5
# (not 1) so that the motor and load samples of one instant survive a short executor stall.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                        reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=DurabilityPolicy.VOLATILE)

# Setpoint: reliable and transient local, keep last 1, so a controller started after the
# setpoint source still receives the current setpoint, and a setpoint change is never lost.
SETPOINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)

# Torque command: reliable, keep last 5, volatile. The lockstep plant waits for the command
# answering each sample, so a lost command would stall it; an old command must not be
# replayed to a late joiner (volatile). Compatible with a best-effort subscription too.
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)

# /clock: what rclpy's TimeSource subscribes with (best effort, depth 1, volatile); a
# reliable publisher also matches it, but best effort keeps the time source from blocking.
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                       reliability=ReliabilityPolicy.BEST_EFFORT,
                       durability=DurabilityPolicy.VOLATILE)

# Estimates and true state (analysis only): best effort, keep last 10; a recorder may drop
# one without harm, and they must never slow down the control loop.
ANALYSIS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                          reliability=ReliabilityPolicy.BEST_EFFORT,
                          durability=DurabilityPolicy.VOLATILE)

# /diagnostics: reliable keep last 10 at about 1 Hz, like diagnostic_updater, so monitors
# (rqt_robot_monitor, the aggregator) receive every status report.
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)

# Configuration (controller/configuration, plant/configuration): reliable, transient local,
# keep last 1, like the setpoint: a recorder or monitor started later still receives the
# configuration in force, so every bag says which controller, rate and model produced it.
CONFIGURATION_QOS = SETPOINT_QOS

# Emergency stop: reliable, transient local, keep last 1. A stop must never be lost, and a
# controller that starts (or restarts) while a stop is in force must see it at once.
EMERGENCY_STOP_QOS = SETPOINT_QOS
