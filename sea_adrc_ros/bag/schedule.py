"""
Replay timing: bag log times -> steady-clock deadlines, and waiting for them (no ROS).

A message logged at ``log_ns`` is due at::

    anchor_ns + (log_ns - origin_ns) / rate

where ``origin_ns`` is the log time of the first played message (bag start plus the start
offset) and ``anchor_ns`` the steady time at which playback (or the current loop) began.
Deadlines are absolute, so waiting errors never accumulate into drift.

Nothing here reads a clock: :class:`Pacer` and :func:`play_passes` take the clock, the sleep
and the poll as callables (the replay node passes ``time.monotonic_ns`` and its executor; the
tests pass a fake clock and check the deadlines exactly).
"""
import itertools

__all__ = ['Pacer', 'ReplaySchedule', 'parse_remaps', 'play_passes']

MIN_MARGIN_NS = 500_000     # [ns] busy-wait at least this long before a deadline
MAX_MARGIN_NS = 5_000_000   # [ns] ... and at most this long (adaptive in between)


class ReplaySchedule:
    """
    Absolute deadlines for replaying log times at a rate factor.

    Parameters
    ----------
    origin_ns : int
        Log time [ns] that maps to the anchor (first played message).
    rate : float > 0
        Playback speed factor (2.0 plays twice as fast: half the duration).
    lead_in_ns : int >= 0
        Steady time [ns] between :meth:`start` and the first deadline.

    """

    def __init__(self, origin_ns, rate=1.0, lead_in_ns=0):
        rate = float(rate)
        if not rate > 0.0 or rate == float('inf'):
            raise ValueError(f'rate must be a finite number > 0, got {rate}')
        if int(lead_in_ns) < 0:
            raise ValueError(f'lead_in_ns must be >= 0, got {lead_in_ns}')
        self.origin_ns = int(origin_ns)
        self.rate = rate
        self.lead_in_ns = int(lead_in_ns)
        self.anchor_ns = None

    def start(self, now_ns):
        """Anchor the schedule: the origin is due ``lead_in_ns`` after ``now_ns`` [ns]."""
        self.anchor_ns = int(now_ns) + self.lead_in_ns

    def due_ns(self, log_ns):
        """
        Steady time [ns] at which the message logged at ``log_ns`` [ns] is due.

        Raises
        ------
        RuntimeError
            If :meth:`start` was not called.

        """
        if self.anchor_ns is None:
            raise RuntimeError('ReplaySchedule.start() was not called')
        return self.anchor_ns + round((log_ns - self.origin_ns) / self.rate)

    def restart(self, end_log_ns):
        """
        Re-anchor for the next loop: it starts where the bag's last message was due.

        Parameters
        ----------
        end_log_ns : int
            Log time [ns] of the last message of the finished pass.

        """
        self.anchor_ns = self.due_ns(end_log_ns)


class Pacer:
    """
    Wait for absolute deadlines on an injected steady clock.

    The wait sleeps until a margin before the deadline, then polls until the clock reaches
    it. The margin adapts to how late ``sleep`` wakes up (a loaded machine wakes a sleeping
    thread milliseconds late): it follows 1.5x the worst recent overshoot, decaying by 2 % a
    wait, within ``[min_margin_ns, max_margin_ns]``.

    Parameters
    ----------
    clock_ns : callable () -> int
        Steady time [ns] (``time.monotonic_ns`` in the node).
    sleep : callable (float) -> None
        Block for about this many seconds; may wake early or late (``time.sleep``, or
        ``executor.spin_once(timeout_sec=...)`` which also serves callbacks).
    poll : callable () -> None, optional
        Called between clock reads while busy-waiting the margin (e.g.
        ``executor.spin_once(timeout_sec=0.0)``, so nodes in the same executor keep working).
    min_margin_ns, max_margin_ns : int >= 0
        Bounds of the busy-wait margin [ns].

    """

    def __init__(self, clock_ns, sleep, poll=None, min_margin_ns=MIN_MARGIN_NS,
                 max_margin_ns=MAX_MARGIN_NS):
        if not 0 <= min_margin_ns <= max_margin_ns:
            raise ValueError('need 0 <= min_margin_ns <= max_margin_ns, got '
                             f'{min_margin_ns}, {max_margin_ns}')
        self.clock_ns = clock_ns
        self._sleep = sleep
        self._poll = poll
        self.min_margin_ns = int(min_margin_ns)
        self.max_margin_ns = int(max_margin_ns)
        self.margin_ns = min(2 * self.min_margin_ns, self.max_margin_ns)

    def adapt(self, overshoot_ns):
        """
        Update the margin after a sleep that woke ``overshoot_ns`` [ns] after its target.

        Returns
        -------
        int
            The new margin [ns].

        """
        margin = max(0.98 * self.margin_ns, 1.5 * overshoot_ns)
        self.margin_ns = int(min(max(margin, self.min_margin_ns), self.max_margin_ns))
        return self.margin_ns

    def wait_until(self, due_ns, running=None):
        """
        Block until the clock reads ``due_ns`` [ns] or later (or ``running()`` is false).

        Returns
        -------
        int
            Lateness [ns]: the clock after the wait minus ``due_ns`` (>= 0 unless stopped).

        """
        while running is None or running():
            now = self.clock_ns()
            remaining = due_ns - now
            if remaining <= 0:
                return -remaining
            if remaining <= self.margin_ns:
                if self._poll is not None:
                    self._poll()
                continue
            target = remaining - self.margin_ns
            self._sleep(target / 1e9)
            self.adapt(self.clock_ns() - now - target)
        return self.clock_ns() - due_ns


def play_passes(open_pass, schedule, pacer, publish, passes=1, running=None):
    """
    Publish every item of one or more passes at its deadline (the replay loop).

    The schedule is anchored (:meth:`ReplaySchedule.start`) once, after the first item of the
    first pass was read (so reading a chunk does not delay the first deadline); each later
    pass starts where the previous pass's last item was due (rosbag2's loop).

    Parameters
    ----------
    open_pass : callable () -> iterable of (int, object)
        A fresh iterator of ``(log_ns, item)`` for one pass, in log-time order.
    schedule : ReplaySchedule
        Deadlines (not yet started).
    pacer : Pacer
        Waits; its ``clock_ns`` also anchors the schedule.
    publish : callable (object, int, int) -> None
        Called as ``publish(item, log_ns, late_ns)`` at the item's deadline.
    passes : int or None
        Number of passes (None: until ``running()`` is false).
    running : callable () -> bool, optional
        Stop as soon as this returns false (checked before each wait and publication).

    Returns
    -------
    int
        Passes finished (a pass interrupted by ``running()`` counts).

    """
    def ok():
        return running is None or running()

    done = 0
    started = False
    while ok() and (passes is None or done < passes):
        items = iter(open_pass())
        first = next(items, None)
        if not started:
            schedule.start(pacer.clock_ns())
            started = True
        last_log = None
        for log_ns, item in itertools.chain([] if first is None else [first], items):
            if not ok():
                break
            due = schedule.due_ns(log_ns)
            late = pacer.wait_until(due, running)
            if not ok():
                break
            publish(item, log_ns, late)
            last_log = log_ns
        done += 1
        if last_log is None:
            break  # nothing to play
        schedule.restart(last_log)
    return done


def parse_remaps(items):
    """
    Parse ``old:=new`` strings into a dict of fully qualified topic names.

    Parameters
    ----------
    items : iterable of str or dict
        ``['/a:=/b', 'c:=d']`` (names without a leading ``/`` get one) or ``{'/a': '/b'}``.

    Raises
    ------
    ValueError
        For an item without ``:=`` or with an empty side.

    """
    def fq(name):
        name = name.strip()
        return name if name.startswith('/') else '/' + name

    if isinstance(items, dict):
        pairs = items.items()
    else:
        pairs = []
        for item in items or ():
            if ':=' not in item:
                raise ValueError(f'remap must be old:=new, got {item!r}')
            old, new = item.split(':=', 1)
            pairs.append((old, new))
    out = {}
    for old, new in pairs:
        if not old.strip() or not new.strip():
            raise ValueError(f'empty topic in remap {old!r}:={new!r}')
        out[fq(old)] = fq(new)
    return out
