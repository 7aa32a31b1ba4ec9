"""
Core (no ROS): a fresh safety monitor's state, by hand values.

Written against the mutation run's survivors in ``core/safety.py`` (docs/testing.md): before
any sample the monitor holds nothing, is not stale and has seen no time reset.
"""
from sea_adrc_ros.core.safety import SafetyMonitor


def test_a_fresh_monitor_holds_nothing_and_has_seen_no_reset():
    monitor = SafetyMonitor('timer', timeout=0.1)
    assert (monitor.motor, monitor.load, monitor.last_step) == (None, None, None)
    assert monitor.last_stamp_ns == -1
    assert monitor.stale is False
    assert monitor.time_resets == 0 and monitor.last_reset is None
