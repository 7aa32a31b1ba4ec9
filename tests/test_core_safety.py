"""
Core (no ROS): the controller's safety decisions, with hand-computed expectations.

Times are chosen exactly representable in binary (multiples of 1/64 s) where a boundary is
tested, so ``now - t == timeout`` holds exactly and a ``>`` / ``>=`` swap is visible.
"""
import pytest
from sea_adrc_ros.core.safety import (pair_is_stale, pair_stamp, SafetyMonitor, Sample,
                                      stamp_is_new, watchdog_expired, watchdog_period)

MS = 1_000_000


# -- stamp acceptance ----------------------------------------------------------------------
def test_a_stamp_must_be_strictly_newer_than_the_last_answered():
    assert stamp_is_new(5 * MS + 1, 5 * MS)
    assert not stamp_is_new(5 * MS, 5 * MS)          # answered already: old
    assert not stamp_is_new(5 * MS - 1, 5 * MS)
    assert stamp_is_new(0, -1)                       # the very first sample, stamp 0


def test_monitor_rejects_old_and_equal_stamps_only_with_the_measurement_trigger():
    mon = SafetyMonitor('measurement', 0.05)
    assert mon.accepts(0)                            # nothing answered yet (last = -1)
    mon.answered(7 * MS, now=1.0)
    assert not mon.accepts(7 * MS)
    assert not mon.accepts(6 * MS)
    assert mon.accepts(7 * MS + 1)
    timer = SafetyMonitor('timer', 0.05)
    timer.answered(7 * MS, now=1.0)
    assert timer.accepts(7 * MS) and timer.accepts(6 * MS)   # the timer holds, never rejects


# -- pairing -------------------------------------------------------------------------------
@pytest.mark.parametrize('motor, load, tolerance, last, expected', [
    (10 * MS, 10 * MS, 0, -1, 10 * MS),              # exact pair
    (10 * MS, 10 * MS + 1, 0, -1, None),             # 1 ns apart, no tolerance
    (10 * MS, 10 * MS + 500, 500, -1, 10 * MS + 500),    # exactly the tolerance: pairs, newer
    (10 * MS + 500, 10 * MS, 500, -1, 10 * MS + 500),    # either order
    (10 * MS, 10 * MS + 501, 500, -1, None),         # 1 ns beyond the tolerance
    (10 * MS + 501, 10 * MS, 500, -1, None),         # beyond, the other way round
    (10 * MS, 10 * MS - 499, 500, -1, 10 * MS),      # within
    (10 * MS, 10 * MS, 0, 10 * MS, None),            # the last answered pair again
    (10 * MS, 10 * MS, 0, 10 * MS - 1, 10 * MS),     # 1 ns newer than the last
    (10 * MS, 9 * MS, MS, 10 * MS, None),            # newer stamp equals the last answered
    (10 * MS, 9 * MS, MS, 9 * MS, 10 * MS),          # older equals the last: the newer decides
])
def test_pair_stamp(motor, load, tolerance, last, expected):
    assert pair_stamp(motor, load, tolerance, last) == expected


def test_monitor_pairs_held_samples_once():
    mon = SafetyMonitor('measurement', 0.05, tolerance_ns=MS)
    assert mon.measurement_pair() is None                    # nothing held
    mon.motor = Sample(20 * MS, 0.5, 1.0)
    assert mon.measurement_pair() is None                    # a motor sample alone
    mon.load = Sample(21 * MS, -0.25, 1.001)
    assert mon.measurement_pair() == (21 * MS, 0.5, -0.25)   # 1 ms apart: within 1 ms
    mon.answered(21 * MS, now=1.001)
    assert mon.measurement_pair() is None                    # answered once only
    mon.load = Sample(22 * MS + 1, -0.125, 1.002)            # 2 ms + 1 ns from the motor
    assert mon.measurement_pair() is None
    mon.motor = Sample(22 * MS, 0.75, 1.002)
    assert mon.measurement_pair() == (22 * MS + 1, 0.75, -0.125)


def test_monitor_tolerance_follows_a_runtime_change():
    mon = SafetyMonitor('measurement', 0.05)
    mon.motor, mon.load = Sample(3 * MS, 1.0, 0.0), Sample(3 * MS + 2, 2.0, 0.0)
    assert mon.measurement_pair() is None
    mon.tolerance_ns = 2
    assert mon.measurement_pair() == (3 * MS + 2, 1.0, 2.0)
    mon.tolerance_ns = 1
    assert mon.measurement_pair() is None


# -- timer-trigger staleness -----------------------------------------------------------------
def test_the_older_sample_decides_staleness():
    # load (the older) arrived 0.25 s before now; the motor just now
    assert pair_is_stale(now=10.5, motor_received=10.5, load_received=10.25, timeout=0.125)
    assert pair_is_stale(now=10.5, motor_received=10.25, load_received=10.5, timeout=0.125)
    # both within the timeout
    assert not pair_is_stale(now=10.5, motor_received=10.5, load_received=10.375,
                             timeout=0.125)
    # exactly the timeout old: not yet stale (strictly more than the timeout is)
    assert not pair_is_stale(now=10.5, motor_received=10.5, load_received=10.25,
                             timeout=0.25)
    assert pair_is_stale(now=10.5 + 2 ** -20, motor_received=10.5, load_received=10.25,
                         timeout=0.25)


def test_timer_pair_stops_when_one_encoder_dies():
    """A dead load encoder: the motor keeps arriving, the held load angle ages out."""
    mon = SafetyMonitor('timer', 0.05)
    assert mon.timer_pair(0.0) is None                       # nothing held
    mon.motor = Sample(1 * MS, 0.5, 0.001)
    assert mon.timer_pair(0.001) is None                     # one of the two only
    mon.load = Sample(1 * MS, 0.25, 0.001)                   # last load sample at 1 ms
    assert mon.timer_pair(0.002) == (1 * MS, 0.5, 0.25)
    for k in range(2, 200):                                  # motor alive at 1 kHz
        mon.motor = Sample(k * MS, 0.5 + k, k * 1e-3)
        pair = mon.timer_pair(k * 1e-3)
        if k * 1e-3 - 0.001 <= 0.05 - 1e-9:
            assert pair == (k * MS, 0.5 + k, 0.25), k        # newer stamp, held load angle
        elif k * 1e-3 - 0.001 > 0.05 + 1e-9:
            assert pair is None, k                           # load silent > 50 ms: stale


def test_timer_pair_follows_a_runtime_timeout_change():
    mon = SafetyMonitor('timer', 0.5)
    mon.motor, mon.load = Sample(0, 1.0, 0.0), Sample(0, 2.0, 0.0)
    assert mon.timer_pair(0.25) == (0, 1.0, 2.0)
    mon.timeout = 0.125
    assert mon.timer_pair(0.25) is None


# -- watchdog ------------------------------------------------------------------------------
def test_watchdog_fires_strictly_after_the_timeout():
    assert not watchdog_expired(5.0, None, 0.05)             # not started: nothing to hold
    assert not watchdog_expired(1e9, None, 0.05)
    assert not watchdog_expired(1.0625, 1.0, 0.0625)         # exactly the timeout: not yet
    assert watchdog_expired(1.0625 + 2 ** -20, 1.0, 0.0625)
    # the default 50 ms: fired at 51 ms, not at 49 ms (a 1 s watchdog would not fire at all)
    assert watchdog_expired(2.051, 2.0, 0.05)
    assert not watchdog_expired(2.049, 2.0, 0.05)
    assert watchdog_expired(2.0 + 0.05 * 1.25, 2.0, 0.05)


def test_watchdog_period_is_a_quarter_timeout_at_most_500_hz():
    assert watchdog_period(0.05) == 0.0125
    assert watchdog_period(0.2) == 0.05
    assert watchdog_period(0.008) == 0.002
    assert watchdog_period(0.004) == 0.002                   # floor: 500 Hz
    assert watchdog_period(0.001) == 0.002


def test_monitor_goes_stale_after_the_timeout_and_resumes_on_the_next_pair():
    mon = SafetyMonitor('measurement', 0.05)
    assert not mon.watchdog(100.0) and not mon.stale         # never started
    assert mon.answered(1 * MS, now=10.0) is False           # not stale: nothing resumed
    assert mon.last_stamp_ns == 1 * MS and mon.last_step == 10.0
    assert not mon.watchdog(10.0125) and not mon.stale       # 12.5 ms
    assert not mon.watchdog(10.0375) and not mon.stale       # 37.5 ms
    assert mon.watchdog(10.0625) and mon.stale               # 62.5 ms > 50 ms: zero torque
    assert mon.watchdog(10.075) and mon.stale                # and again, while stale
    assert mon.answered(2 * MS, now=11.0) is True            # fresh pair: resumed
    assert not mon.stale
    assert not mon.watchdog(11.04)
    assert mon.answered(3 * MS, now=11.05) is False


def test_monitor_watchdog_follows_a_runtime_timeout_change():
    mon = SafetyMonitor('measurement', 1.0)
    mon.answered(0, now=0.0)
    assert not mon.watchdog(0.5)
    mon.timeout = 0.25
    assert mon.watchdog(0.5) and mon.stale


# -- validation ----------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs, match', [
    ({'trigger': 'often'}, 'trigger'),
    ({'timeout': 0.0}, 'timeout'),
    ({'timeout': -0.05}, 'timeout'),
    ({'timeout': float('nan')}, 'timeout'),
    ({'timeout': float('inf')}, 'timeout'),
    ({'tolerance_ns': -1}, 'tolerance'),
    ({'tolerance_ns': 1.5}, 'tolerance'),
])
def test_monitor_refuses_bad_settings(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SafetyMonitor(**kwargs)


def test_monitor_defaults_and_accepted_settings():
    mon = SafetyMonitor()
    assert (mon.trigger, mon.timeout, mon.tolerance_ns) == ('measurement', 0.05, 0)
    assert (mon.motor, mon.load, mon.last_stamp_ns, mon.last_step, mon.stale) == \
        (None, None, -1, None, False)
    mon = SafetyMonitor('timer', 1e-3, 2.0)                  # an integral float tolerance
    assert mon.tolerance_ns == 2 and isinstance(mon.tolerance_ns, int)
    with pytest.raises(ValueError, match='timeout'):
        mon.timeout = 0.0
    assert mon.timeout == 1e-3                               # unchanged after a refusal


# -- a fresh monitor ------------------------------------------------------------------------------
def test_a_fresh_monitor_holds_nothing_and_has_seen_no_reset():
    monitor = SafetyMonitor('timer', timeout=0.1)
    assert (monitor.motor, monitor.load, monitor.last_step) == (None, None, None)
    assert monitor.last_stamp_ns == -1
    assert monitor.stale is False
    assert monitor.time_resets == 0 and monitor.last_reset is None
