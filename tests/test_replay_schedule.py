"""
Replay timing on a fake clock (no ROS): every deadline is checked exactly.

:mod:`sea_adrc_ros.bag.schedule` never reads a clock, so these tests drive it with
:class:`FakeClock`, whose sleeps can wake late by scripted amounts (a loaded machine) and whose
poll advances 1 us. All log times are on a 1 us grid, so a message published on time is
published at exactly its deadline.
"""
import math

import pytest

from sea_adrc_ros.bag.schedule import Pacer, play_passes, ReplaySchedule

MS = 1_000_000                  # [ns]
START = 5_000_000_000           # [ns] fake steady time when playback starts
T0 = 1_700_000_000_000_000_000  # [ns] log time of the first message
LEAD_IN = 20 * MS               # [ns]
# /a every 10 ms, /b 3 ms after every second /a (log-time order)
LOG = sorted([(T0 + i * 10 * MS, 'a', i) for i in range(20)]
             + [(T0 + i * 10 * MS + 3 * MS, 'b', i) for i in range(0, 20, 2)])


class FakeClock:
    """
    A steady clock that only moves when the code under test sleeps or polls.

    Parameters
    ----------
    start_ns : int
        Initial time [ns].
    late_ns : callable (int) -> int, optional
        Extra time [ns] the n-th sleep (n = 0, 1, ...) takes beyond what was asked.
    poll_ns : int
        Time [ns] one busy-wait poll takes.

    """

    def __init__(self, start_ns=START, late_ns=None, poll_ns=1_000):
        self.now = start_ns
        self.late_ns = late_ns or (lambda n: 0)
        self.poll_ns = poll_ns
        self.sleeps = 0

    def clock_ns(self):
        """Return the current fake time [ns]."""
        return self.now

    def sleep(self, seconds):
        """Advance by ``seconds`` plus the scripted lateness of this sleep."""
        assert seconds > 0
        self.now += round(seconds * 1e9) + self.late_ns(self.sleeps)
        self.sleeps += 1

    def poll(self):
        """Advance by one poll."""
        self.now += self.poll_ns


def play(clock, log=LOG, rate=1.0, passes=1, running=None, read_ns=0, **margins):
    """Play ``log`` on ``clock``; return [(log_ns, name, index, t_published, late_ns)]."""
    pacer = Pacer(clock.clock_ns, clock.sleep, clock.poll, **margins)
    schedule = ReplaySchedule(T0, rate, lead_in_ns=LEAD_IN)
    out = []

    def open_pass():
        clock.now += read_ns     # reading the first chunk takes time
        for log_ns, name, i in log:
            yield log_ns, (name, i)

    def publish(item, log_ns, late_ns):
        out.append((log_ns, *item, clock.now, late_ns))

    done = play_passes(open_pass, schedule, pacer, publish, passes=passes, running=running)
    return out, done, pacer


@pytest.mark.parametrize('rate', [0.5, 1.0, 2.0, 4.0])
def test_every_message_is_published_exactly_at_its_absolute_deadline(rate):
    clock = FakeClock()
    out, done, _ = play(clock, rate=rate)
    assert done == 1
    assert [(n, i) for _, n, i, _, _ in out] == [(n, i) for _, n, i in LOG]  # log order
    want = [START + LEAD_IN + round((log_ns - T0) / rate) for log_ns, _, _ in LOG]
    assert [t for *_, t, _ in out] == want
    assert all(late == 0 for *_, late in out)


def test_the_schedule_starts_after_the_first_chunk_is_read():
    clock = FakeClock()
    out, _, _ = play(clock, read_ns=30 * MS)
    assert out[0][3] == START + 30 * MS + LEAD_IN
    assert out[-1][3] == START + 30 * MS + LEAD_IN + (LOG[-1][0] - T0)


def test_a_stall_delays_only_the_messages_due_during_it():
    """One sleep wakes 55 ms late: a catch-up burst, then the original deadlines again."""
    stall_at, stall = 6, 55 * MS
    clock = FakeClock(late_ns=lambda n: stall if n == stall_at else 0)
    out, _, _ = play(clock)
    due = [START + LEAD_IN + (log_ns - T0) for log_ns, _, _ in LOG]
    published = [t for *_, t, _ in out]
    late = [t - d for t, d in zip(published, due)]
    assert [lt for *_, lt in out] == late          # the reported lateness is the true one
    stalled = [k for k, lt in enumerate(late) if lt > 0]
    assert stalled, 'the stall made nothing late'
    wake = published[stalled[0]]
    # everything due before the wake-up goes out at once, at the wake-up ...
    assert stalled == [k for k, d in enumerate(due) if due[stalled[0]] <= d < wake]
    assert all(published[k] == wake for k in stalled)
    # ... and the rest keeps the absolute deadlines: no shift by the stall (relative waits)
    assert published[stalled[-1] + 1:] == due[stalled[-1] + 1:]


def test_the_busy_wait_margin_follows_late_wakeups_within_its_bounds():
    # every sleep wakes 3 ms late: only the first message (margin 1 ms) is late, by 2 ms
    clock = FakeClock(late_ns=lambda n: 3 * MS)
    out, _, pacer = play(clock)
    assert [lt for *_, lt in out] == [2 * MS] + [0] * (len(LOG) - 1)
    assert pacer.margin_ns == 4_500_000        # 1.5 x the overshoot
    # 10 ms late each time: the margin stops at 5 ms, so a sleep 10 ms before a deadline
    # makes that message 5 ms late (and the next one, 5 ms away, is busy-waited on time)
    clock = FakeClock(late_ns=lambda n: 10 * MS)
    out, _, pacer = play(clock, log=[e for e in LOG if e[1] == 'a'])
    assert pacer.margin_ns == 5 * MS
    assert [lt for *_, lt in out][1:] == [0, 5 * MS] * 9 + [0]
    # on time again: the margin decays by 2 % a wait down to its floor (0.5 ms)
    for _ in range(200):
        pacer.adapt(0)
    assert pacer.margin_ns == 500_000
    assert Pacer(clock.clock_ns, clock.sleep, min_margin_ns=0, max_margin_ns=0).margin_ns == 0


def test_loops_start_where_the_previous_pass_ended():
    clock = FakeClock()
    out, done, _ = play(clock, rate=2.0, passes=3)
    assert done == 3 and len(out) == 3 * len(LOG)
    span = round((LOG[-1][0] - T0) / 2.0)   # one pass [ns]
    for p in range(3):
        chunk = out[p * len(LOG):(p + 1) * len(LOG)]
        assert [t for *_, t, _ in chunk] == [
            START + LEAD_IN + p * span + round((log_ns - T0) / 2.0) for log_ns, _, _ in LOG]
    # no pause and no overlap: the next pass's first message goes with the last one
    assert out[len(LOG)][3] == out[len(LOG) - 1][3]


def test_running_false_stops_between_messages():
    """A stop requested after 5 publications (passes=None: until stopped) ends the play."""
    seen = []
    clock = FakeClock()
    pacer = Pacer(clock.clock_ns, clock.sleep, clock.poll)
    done = play_passes(lambda: ((t, n) for t, n, _ in LOG), ReplaySchedule(T0), pacer,
                       lambda item, log_ns, late: seen.append(item), passes=None,
                       running=lambda: len(seen) < 5)
    assert seen == [n for _, n, _ in LOG[:5]] and done == 1
    assert clock.now == START + LOG[4][0] - T0   # stopped at once, no wait for the 6th
    # a stop during a wait (e.g. node.stop() from a callback the sleep served): nothing more
    stop = []
    clock = FakeClock()
    sleep = clock.sleep
    clock.sleep = lambda s: (sleep(s), stop.append(clock.now > START + LEAD_IN + 5 * MS))
    out, done, _ = play(clock, running=lambda: not any(stop))
    assert len(out) == 2 and done == 1


def test_an_empty_bag_plays_nothing():
    clock = FakeClock()
    out, done, _ = play(clock, log=[], passes=None)
    assert out == [] and done == 1 and clock.now == START


def test_schedule_rounding_and_arguments():
    schedule = ReplaySchedule(T0, rate=3.0, lead_in_ns=7)
    with pytest.raises(RuntimeError):
        schedule.due_ns(T0)
    schedule.start(100)
    assert schedule.due_ns(T0) == 107
    assert schedule.due_ns(T0 + 10 * MS) == 107 + 3_333_333     # nearest ns
    assert schedule.due_ns(T0 + 20 * MS) == 107 + 6_666_667
    schedule.restart(T0 + 20 * MS)
    assert schedule.due_ns(T0) == 107 + 6_666_667
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError):
            ReplaySchedule(T0, rate=bad)
    with pytest.raises(ValueError):
        ReplaySchedule(T0, lead_in_ns=-1)
    with pytest.raises(ValueError):
        Pacer(int, None, min_margin_ns=2, max_margin_ns=1)
