"""Core (no ROS): the controller's windowed health report, with hand-computed windows."""
import pytest
from sea_adrc_ros.core.health import Counters, ERROR, HealthWindow, OK, WARN

RUNNING = {'stale': False, 'started': True, 'output_faults': 0, 'has_setpoint': True,
           'timeout': 0.05}


def _counters(steps=0, saturated=0, rejected=0, motor=0, load=0, setpoint=0):
    return Counters(steps, saturated, rejected,
                    {'motor': motor, 'load': load, 'setpoint': setpoint})


def test_rates_and_counts_are_per_window():
    window = HealthWindow(10.0, _counters())
    r = window.report(12.0, _counters(steps=2000, motor=2000, load=1998, setpoint=4),
                      **RUNNING)
    assert (r.level, r.message) == (OK, 'running')
    assert r.span == 2.0 and r.steps == 2000 and r.command_rate == 1000.0
    assert r.rates == {'motor': 1000.0, 'load': 999.0, 'setpoint': 2.0}
    # the next window starts where this one ended
    r = window.report(12.5, _counters(steps=2400, saturated=100, motor=2400, load=2398,
                                      setpoint=4), **RUNNING)
    assert r.span == 0.5 and r.steps == 400 and r.command_rate == 800.0
    assert r.rates['setpoint'] == 0.0 and r.saturated == 100
    assert r.saturated_fraction == 0.25
    assert (r.level, r.message) == (WARN, 'torque saturated in 100 step(s)')


def test_levels_in_order_of_severity():
    def level(steps=10, rejected=0, **changes):
        window = HealthWindow(0.0, _counters())
        return window.report(1.0, _counters(steps=steps, rejected=rejected),
                             **dict(RUNNING, **changes))
    assert level(stale=True).level == ERROR
    assert 'stale (> 0.05 s)' in level(stale=True).message
    assert level(stale=True, started=False).level == ERROR        # stale wins
    assert level(started=False).message == 'waiting for motor and load measurements'
    assert level(output_faults=3, steps=0).level == ERROR
    assert level(output_faults=3).level == OK                      # steps ran: recovered
    assert level(rejected=2).message == '2 input message(s) rejected'
    assert level(has_setpoint=False).message == 'no setpoint received (using 0)'


def test_a_zero_length_window_does_not_divide_by_zero():
    window = HealthWindow(5.0, _counters())
    r = window.report(5.0, _counters(steps=1), **RUNNING)
    assert r.command_rate == pytest.approx(1e9)
    assert HealthWindow(0.0).report(1.0, _counters(), **RUNNING).saturated_fraction == 0.0


# -- windows that start from non-zero counters ----------------------------------------------------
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
