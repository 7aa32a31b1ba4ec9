"""
Core (no ROS): time that can restart (issue 8, item 4) in the controller's safety monitor.

Each case feeds :class:`SafetyMonitor` the stamps a node would see and plays the node's part:
classify a sample, store it unless it is old, answer the pair. Control has resumed when a pair
from the new timeline is answered; the resume delay is counted in samples and in seconds of
the new timeline.
"""
from pathlib import Path

import numpy as np
import pytest
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.safety import (DEFAULT_JUMP_THRESHOLD, SafetyMonitor, Sample,
                                      stamp_is_time_reset)
from sea_adrc_ros.core.scenario import load_scenario

MS = 1_000_000
SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
SECOND = 1_000_000_000
YEAR_2033 = 1_988_150_400 * SECOND        # 2033-01-01T00:00:00Z [ns]


class NodeDouble:
    """
    The node's use of the monitor: classify, store unless old, answer each pair once.

    Not a mock of ROS: the same three calls the controller node makes per sample, so the
    monitor's decisions are what is tested.
    """

    def __init__(self, monitor):
        self.monitor = monitor
        self.answered = []               # stamps of the answered pairs [ns]
        self.rejected_old = 0
        self.resets = []                 # stamps [ns] that were classified 'reset'
        self.now = 0.0                   # arrival clock [s]

    def sample(self, joint, stamp_ns, position=0.0):
        self.now += 0.0005
        verdict = self.monitor.classify(stamp_ns)
        if verdict == 'old':
            self.rejected_old += 1
            return verdict
        if verdict == 'reset':
            self.resets.append(stamp_ns)
        setattr(self.monitor, joint, Sample(stamp_ns, position, self.now))
        pair = (self.monitor.measurement_pair() if self.monitor.trigger == 'measurement'
                else self.monitor.timer_pair(self.now))
        if pair is not None:
            self.monitor.answered(pair[0], self.now)
            self.answered.append(pair[0])
        return verdict

    def pair(self, stamp_ns):
        return self.sample('motor', stamp_ns), self.sample('load', stamp_ns)

    def run(self, stamps_ns):
        for stamp in stamps_ns:
            self.pair(stamp)


def timeline(start_s, seconds, rate=1000.0):
    """Stamps [ns] of ``seconds`` of samples at ``rate`` [Hz] from ``start_s`` [s]."""
    period = int(round(SECOND / rate))
    start = int(round(start_s * SECOND))
    return [start + k * period for k in range(int(round(seconds * rate)))]


def resume_delay(node, first_stamp_of_new_timeline):
    """Seconds of the new timeline until its first answered pair."""
    later = [s for s in node.answered if s >= first_stamp_of_new_timeline
             and s < first_stamp_of_new_timeline + 10 * SECOND]
    assert later, 'control never resumed'
    return (min(later) - first_stamp_of_new_timeline) / SECOND


def test_one_pair_stamped_in_2033_does_not_lock_out_later_samples():
    node = NodeDouble(SafetyMonitor('measurement', 0.05))
    node.run(timeline(10.0, 1.0))
    node.pair(YEAR_2033)                                 # answered: the high-water mark
    assert node.answered[-1] == YEAR_2033
    normal = timeline(11.0, 1.0)
    node.run(normal)
    assert node.resets == [normal[0]]                     # the way back is one reset
    assert node.monitor.time_resets == 1
    assert node.monitor.last_reset == (YEAR_2033, normal[0])
    assert resume_delay(node, normal[0]) == 0.0           # the first normal pair is answered
    assert node.answered[-1000:] == normal                # and every one after it
    assert node.rejected_old == 0


def test_one_sample_stamped_in_2033_alone_is_never_paired_and_changes_nothing():
    node = NodeDouble(SafetyMonitor('measurement', 0.05))
    node.run(timeline(10.0, 0.1))
    node.sample('motor', YEAR_2033)                       # stored, no load sample pairs it
    node.run(timeline(10.1, 0.1))
    assert node.monitor.time_resets == 0
    assert len(node.answered) == 200


def test_a_driver_restarting_its_clock_at_zero_resumes_at_once():
    node = NodeDouble(SafetyMonitor('measurement', 0.05))
    node.run(timeline(5.0, 2.0))
    restarted = timeline(0.0, 1.0)
    node.run(restarted)
    assert node.monitor.time_resets == 1
    assert resume_delay(node, 0) == 0.0
    assert node.answered[-1000:] == restarted


def test_a_looping_replay_is_answered_in_every_loop():
    node = NodeDouble(SafetyMonitor('measurement', 0.05))
    loop = timeline(0.0, 0.5)
    for _ in range(4):
        node.run(loop)
    assert node.monitor.time_resets == 3
    assert node.answered == loop * 4                      # every sample of every loop
    assert node.rejected_old == 0


def test_small_reorderings_are_still_rejected_as_old():
    mon = SafetyMonitor('measurement', 0.05)              # default threshold 0.1 s
    assert DEFAULT_JUMP_THRESHOLD == 0.1
    mon.answered(5 * SECOND, now=1.0)
    assert mon.classify(5 * SECOND) == 'old'              # the answered stamp again
    assert mon.classify(5 * SECOND - 50 * MS) == 'old'    # 50 ms back: a late sample
    assert mon.classify(5 * SECOND - 100 * MS) == 'old'   # exactly the threshold: still old
    assert mon.time_resets == 0 and mon.last_stamp_ns == 5 * SECOND
    mon.motor = Sample(5 * SECOND, 0.1, 1.0)
    assert mon.classify(5 * SECOND - 100 * MS - 1) == 'reset'   # 1 ns beyond it
    assert mon.motor is None and mon.load is None and mon.last_stamp_ns == -1
    assert mon.time_resets == 1
    assert mon.classify(0) == 'new'                       # nothing answered after the reset


def test_the_first_sample_is_never_a_reset():
    assert not stamp_is_time_reset(0, -1, 0)
    assert stamp_is_time_reset(0, 1, 0)
    assert not stamp_is_time_reset(0, 1, 1)
    mon = SafetyMonitor('measurement', 0.05, jump_threshold=0.0)
    assert mon.classify(0) == 'new'
    mon.answered(10, now=0.0)
    assert mon.classify(10) == 'old' and mon.classify(9) == 'reset'


def test_timer_trigger_detects_a_reset_from_the_held_samples():
    node = NodeDouble(SafetyMonitor('timer', 0.05))
    node.run(timeline(3.0, 0.2))
    assert node.monitor.classify(3150 * MS) == 'new'      # 49 ms back: the timer holds it
    node.monitor.motor = Sample(YEAR_2033, 0.0, node.now)   # held, not answered yet
    restarted = timeline(0.0, 0.2)
    node.run(restarted)
    assert node.resets == [0]
    assert node.monitor.time_resets == 1
    after = node.answered[node.answered.index(0):]        # the timer answers what it holds
    assert sorted(set(after)) == restarted


@pytest.mark.parametrize('threshold', [-0.1, float('nan'), float('inf')])
def test_jump_threshold_must_be_finite_and_not_negative(threshold):
    with pytest.raises(ValueError, match='jump threshold'):
        SafetyMonitor('measurement', 0.05, jump_threshold=threshold)


def _force_nominal_with_a_driver_restart(variant, restart, outage=0.2, t_restart=3.5,
                                         ramp_time=0.75):
    """
    Close ``force_nominal``'s loop through the monitor; the driver restarts at ``t_restart``.

    The driver is down for ``outage`` [s] (its own watchdog holds zero torque), then comes
    back with its clock at 0. The node's part: classify each sample, re-engage the
    controller on a reset (soft engage over ``ramp_time`` [s]), answer each pair.

    Returns
    -------
    (error, torque, answered, monitor)
        Spring-torque error [N m] and torque [N m] per period, whether each period's pair
        was answered, and the monitor.

    """
    scenario = load_scenario(SCENARIOS / 'force_nominal.yaml')
    controller = make_controller(scenario.controller_config(variant))
    plant = SeaPlant(scenario.plant, controller.dt, load_torque=scenario.load_torque)
    setpoint = profile_from_spec(scenario.setpoint)
    node = NodeDouble(SafetyMonitor('measurement', 0.05))
    down = int(round(t_restart * scenario.rate))
    back = int(round((t_restart + outage) * scenario.rate))
    error, torque = np.zeros(scenario.steps), np.zeros(scenario.steps)
    answered = np.zeros(scenario.steps, dtype=bool)
    p = scenario.plant
    for k in range(scenario.steps):
        y, r = plant.measure(), setpoint.value(plant.t)
        if not (restart and down <= k < back):
            stamp = (k - (back if restart and k >= back else 0)) * MS
            resets, count = len(node.resets), len(node.answered)
            node.sample('motor', stamp, y[0])
            node.sample('load', stamp, y[1])
            if len(node.resets) > resets:
                controller.engage(y, ramp_time=ramp_time, setpoint=r)
            answered[k] = len(node.answered) > count
            torque[k] = controller.step(y, r)
        error[k] = p.k * (plant.x[0] / p.N - plant.x[1]) - r
        plant.step(torque[k])
    return error, torque, answered, node.monitor


@pytest.mark.parametrize('variant', ['model_eso', 'tdc'])
def test_a_driver_restart_in_closed_loop_resumes_at_once_with_a_soft_engage(variant):
    """
    0.2 s outage at 3.5 s of force_nominal, then stamps from 0: resumed at the first pair.

    The torque ramps in over 0.75 s (the proposed engage_ramp_time); 1.5 s after the
    driver came back the spring-torque error is that of the uninterrupted run (2.4e-3 N m
    apart for model_eso, 2.6e-3 for TDC), against 1.8 N m in the first 0.25 s.
    """
    error, torque, answered, monitor = _force_nominal_with_a_driver_restart(variant, True)
    reference, _, _, _ = _force_nominal_with_a_driver_restart(variant, False)
    back = 3700
    assert monitor.time_resets == 1
    assert answered[back:].all() and torque[back] != 0.0  # the first pair after the restart
    assert np.max(np.abs(torque[back:back + 250])) < 0.05     # soft: 0.017 N m seen
    late = slice(back + 1500, None)
    assert np.max(np.abs(error[late] - reference[late])) < 5e-3
