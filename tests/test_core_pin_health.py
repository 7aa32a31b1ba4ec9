"""
Core (no ROS): the health window's differences and messages, by hand values.

Written against the mutation run's survivors in ``core/health.py`` (docs/testing.md): the
window counts are differences of cumulative counters (a window that starts from non-zero
counters), a topic first seen in this window counts from zero, and every field of the report.
"""
from sea_adrc_ros.core.health import Counters, ERROR, HealthWindow, WARN

RUNNING = {'stale': False, 'started': True, 'output_faults': 0, 'has_setpoint': True,
           'timeout': 0.05}


def test_the_second_window_counts_only_its_own_events():
    window = HealthWindow(0.0, Counters(100, 10, 4, {'motor': 100}))
    first = window.report(1.0, Counters(300, 15, 7, {'motor': 300, 'load': 150}), **RUNNING)
    assert (first.steps, first.saturated, first.rejected) == (200, 5, 3)
    # 'load' appears in this window: all of its 150 messages are new
    assert first.rates == {'motor': 200.0, 'load': 150.0}
    assert (first.level, first.message) == (WARN, '3 input message(s) rejected')
    second = window.report(3.0, Counters(500, 19, 7, {'motor': 500, 'load': 350}), **RUNNING)
    assert (second.span, second.steps, second.saturated, second.rejected) == (2.0, 200, 4, 0)
    assert second.rates == {'motor': 100.0, 'load': 100.0}
    assert (second.level, second.message) == (WARN, 'torque saturated in 4 step(s)')
    assert second.saturated_fraction == 0.02


def test_a_window_of_non_finite_output_is_an_error_with_its_message():
    window = HealthWindow(0.0, Counters(50, 0, 0, {}))
    report = window.report(0.5, Counters(50, 0, 0, {}), **dict(RUNNING, output_faults=20))
    assert (report.level, report.message) == (ERROR, 'controller output not finite')
    assert (report.steps, report.saturated, report.rejected, report.rates) == (0, 0, 0, {})
    assert report.command_rate == 0.0 and report.saturated_fraction == 0.0
