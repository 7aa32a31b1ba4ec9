"""
Replay timing: bag log times -> steady-clock deadlines (pure, no ROS, no clock reads).

A message logged at ``log_ns`` is due at::

    anchor_ns + (log_ns - origin_ns) / rate

where ``origin_ns`` is the log time of the first played message (bag start plus the start
offset) and ``anchor_ns`` the steady time at which playback (or the current loop) began.
Deadlines are absolute, so waiting errors never accumulate into drift.
"""
__all__ = ['ReplaySchedule', 'parse_remaps']


class ReplaySchedule:
    """
    Absolute deadlines for replaying log times at a rate factor.

    Parameters
    ----------
    origin_ns : int
        Log time [ns] that maps to the anchor (first played message).
    rate : float > 0
        Playback speed factor (2.0 plays twice as fast: half the duration).

    """

    def __init__(self, origin_ns, rate=1.0):
        rate = float(rate)
        if not rate > 0.0 or rate == float('inf'):
            raise ValueError(f'rate must be a finite number > 0, got {rate}')
        self.origin_ns = int(origin_ns)
        self.rate = rate
        self.anchor_ns = None

    def start(self, now_ns):
        """Anchor the schedule at steady time ``now_ns`` [ns]."""
        self.anchor_ns = int(now_ns)

    def due_ns(self, log_ns):
        """
        Steady time [ns] at which the message logged at ``log_ns`` is due.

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
