"""
Real-time options of a node process: SCHED_FIFO, memory locking, CPU affinity, GC control.

Every option is refused with a WARN, never an exception, when the OS does not allow it; the
DDS threads stay at SCHED_OTHER (a real-time policy on every thread of a process livelocked
the events executor here).
"""
import os
import threading

__all__ = ['apply_realtime', 'parse_cpu_list', 'real_time_threads', 'GcControl']


def parse_cpu_list(value) -> set:
    """
    Parse a CPU list into a set of CPU numbers; empty -> empty set (any CPU).

    ``value`` is a number (``1``), a list of numbers (``[0, 2]``) or a string (``'0,2-3'``):
    what ``-p cpu_affinity:=...`` gives with each spelling.
    """
    if isinstance(value, bool):
        raise ValueError(f'cpu_affinity must be CPU numbers, got {value!r}')
    if isinstance(value, int):
        value = str(value)
    elif isinstance(value, (list, tuple)):
        value = ','.join(str(v) for v in value)
    text = str(value)
    cpus = set()
    for part in filter(None, (p.strip() for p in text.split(','))):
        lo, _, hi = part.partition('-')
        try:
            first, last = int(lo), int(hi or lo)
        except ValueError:
            raise ValueError(f"cpu_affinity must be CPU numbers like '1' or '0,2-3', "
                             f'got {text!r}') from None
        if first < 0 or last < first:
            raise ValueError(f'cpu_affinity: bad CPU range {part!r}')
        cpus.update(range(first, last + 1))
    return cpus


def real_time_threads() -> int:
    """
    Count the other threads of this process that run at SCHED_FIFO or SCHED_RR.

    :func:`apply_realtime` raises only the calling thread; threads at a real-time policy
    before it were started so (inherited from a parent under ``chrt -f``, for instance).
    0 where ``/proc`` cannot tell.
    """
    own = threading.get_native_id()
    try:
        threads = [int(tid) for tid in os.listdir('/proc/self/task')]
    except OSError:
        return 0
    count = 0
    for tid in threads:
        try:
            if tid != own and os.sched_getscheduler(tid) in (os.SCHED_FIFO, os.SCHED_RR):
                count += 1
        except OSError:
            pass                                 # the thread ended meanwhile
    return count


def apply_realtime(logger, priority: int = 0, lock_memory: bool = False,
                   cpu_affinity='') -> dict:
    """
    Apply the real-time options to this process; a refusal by the OS is a WARN, not an error.

    Parameters
    ----------
    logger : rclpy logger
        Where the WARN lines go.
    priority : int
        SCHED_FIFO priority 1-99 (0: leave the scheduler alone).
    lock_memory : bool
        ``mlockall(MCL_CURRENT | MCL_FUTURE)`` through libc.
    cpu_affinity : str, int or list of int
        CPU list (:func:`parse_cpu_list`); empty: leave it.

    Returns
    -------
    dict
        ``{option: 'on' | 'off' | 'refused: REASON'}`` for the configuration and diagnostics.

    """
    applied = {'realtime_priority': 'off', 'lock_memory': 'off', 'cpu_affinity': 'off'}
    cpus = parse_cpu_list(cpu_affinity)
    if cpus:
        try:
            os.sched_setaffinity(0, cpus)
            applied['cpu_affinity'] = ','.join(map(str, sorted(cpus)))
        except OSError as exc:
            applied['cpu_affinity'] = f'refused: {exc.strerror or exc}'
            logger.warn(f'cpu_affinity {cpu_affinity!r} refused by the OS: {exc}')
    if lock_memory:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
        mcl_current, mcl_future = 1, 2           # <sys/mman.h> on Linux
        if libc.mlockall(mcl_current | mcl_future) == 0:
            applied['lock_memory'] = 'on'
        else:
            reason = os.strerror(ctypes.get_errno())
            applied['lock_memory'] = f'refused: {reason}'
            logger.warn(f'lock_memory: mlockall refused by the OS ({reason}); raise the '
                        'memlock limit (ulimit -l) or run with CAP_IPC_LOCK')
    inherited = real_time_threads()
    if inherited:
        logger.warn(f'{inherited} other thread(s) of this process already run at a real-time '
                    'policy (started under chrt -f?): with the DDS threads at real-time priority '
                    'a busy-waiting executor can starve them under load; start the node at '
                    'SCHED_OTHER and set realtime_priority instead')
    if priority:
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(int(priority)))
            applied['realtime_priority'] = f'SCHED_FIFO {int(priority)}'
        except (OSError, AttributeError) as exc:
            applied['realtime_priority'] = f'refused: {getattr(exc, "strerror", None) or exc}'
            logger.warn(f'realtime_priority {priority}: SCHED_FIFO refused by the OS ({exc}); '
                        'set an rtprio limit (/etc/security/limits.conf) or CAP_SYS_NICE')
    return applied


class GcControl:
    """
    Keep Python's garbage collector out of the hot callbacks.

    :meth:`start` (after the node is built) moves every object built so far out of the
    collector's reach (``gc.freeze``) and disables automatic collection; the node calls
    :meth:`collect` at a safe point (its diagnostics tick), which runs the young generations.
    :meth:`stop` gives automatic collection back, and the frozen objects with it
    (``gc.unfreeze``), once the last node of the process that started it stops: several nodes
    in one process (a bringup, the tests) share the one collector.
    """

    _users = 0    # started, not yet stopped, in this process

    def __init__(self, enabled: bool = True):
        self.enabled = bool(enabled)
        self.collections = 0
        self._started = False

    def start(self):
        """Freeze what exists and disable automatic collection (no-op when disabled)."""
        if self.enabled and not self._started:
            import gc
            gc.collect()
            gc.freeze()
            gc.disable()
            self._started = True
            GcControl._users += 1

    def collect(self):
        """Collect the young generations now (a safe point)."""
        if self.enabled:
            import gc
            gc.collect(1)
            self.collections += 1

    @classmethod
    def release_all(cls):
        """Give automatic collection and the frozen objects back now, whoever started it."""
        import gc
        cls._users = 0
        gc.unfreeze()
        gc.enable()

    def stop(self):
        """Give automatic collection (and the frozen objects) back after the last user."""
        if self._started:
            self._started = False
            GcControl._users -= 1
            if GcControl._users <= 0:
                GcControl._users = 0
                import gc
                gc.unfreeze()   # frozen objects are never collected: a node would live on
                gc.enable()
