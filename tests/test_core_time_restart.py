"""
Core (no ROS): time that can restart (issue 8, item 4) in the controller's safety monitor.

Each case feeds :class:`SafetyMonitor` the stamps a node would see and plays the node's part:
classify a sample, store it unless it is old, answer the pair. Control has resumed when a pair
from the new timeline is answered; the resume delay is counted in samples and in seconds of
the new timeline.
"""
import pytest
from sea_adrc_ros.core.safety import (DEFAULT_JUMP_THRESHOLD, SafetyMonitor, Sample,
                                      stamp_is_time_reset)

MS = 1_000_000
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
