"""
Safety decisions of the controller: accepted stamps, answered pairs, stale measurements.

Pure and clock-free (STYLE 1, 2): every time is an argument. Stamps are integer nanoseconds
(a sample's ``header.stamp``); receive times, step times and ``now`` are seconds [s] on one
monotonic clock chosen by the caller (the controller node passes ``time.monotonic()``, a test
passes numbers). Nothing here imports rclpy or reads a clock.

The rules (docs/ros.md, "Safety"):

* **Stamp acceptance** (``trigger='measurement'``): a sample is stored only if its stamp is
  strictly newer than the stamp of the last answered pair.
* **Pairing**: a motor and a load sample form a pair if their stamps differ by at most the
  stamp tolerance; the pair is stamped with the newer of the two and answered only if that
  stamp is newer than the last answered one.
* **Timer-trigger staleness** (``trigger='timer'``): the held pair is used only while the
  OLDER of its two samples arrived at most ``timeout`` ago; one dead encoder stops control.
* **Watchdog**: no answered pair for more than ``timeout`` -> stale: zero torque (every
  :func:`watchdog_period`) until the next answered pair.
"""
import math
from typing import NamedTuple, Optional, Tuple

__all__ = ['Sample', 'TRIGGERS', 'WATCHDOG_CHECKS_PER_TIMEOUT', 'WATCHDOG_MIN_PERIOD',
           'stamp_is_new', 'pair_stamp', 'pair_is_stale', 'watchdog_expired',
           'watchdog_period', 'SafetyMonitor']

#: Trigger modes of the controller node.
TRIGGERS = ('measurement', 'timer')
#: The watchdog checks this many times per measurement timeout ...
WATCHDOG_CHECKS_PER_TIMEOUT = 4
#: ... but not more often than every 2 ms [s] (500 Hz).
WATCHDOG_MIN_PERIOD = 0.002


class Sample(NamedTuple):
    """One validated joint sample, as the controller holds it."""

    stamp_ns: int      # header stamp [ns]
    position: float    # joint angle [rad]
    received: float    # arrival time [s, the caller's monotonic clock]


def stamp_is_new(stamp_ns: int, last_answered_ns: int) -> bool:
    """
    Whether a sample stamped ``stamp_ns`` is newer than the last answered pair.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the sample [ns].
    last_answered_ns : int
        Stamp of the last answered pair [ns] (-1 before the first).

    Returns
    -------
    bool
        ``stamp_ns > last_answered_ns``: an equal stamp is old (it was answered already).

    """
    return stamp_ns > last_answered_ns


def pair_stamp(motor_stamp_ns: int, load_stamp_ns: int, tolerance_ns: int,
               last_answered_ns: int) -> Optional[int]:
    """
    Stamp of the pair formed by a motor and a load sample, or None if they do not pair.

    Parameters
    ----------
    motor_stamp_ns, load_stamp_ns : int
        Stamps of the two samples [ns].
    tolerance_ns : int >= 0
        Largest accepted stamp difference ``|motor - load|`` [ns] (0: equal stamps only).
    last_answered_ns : int
        Stamp of the last answered pair [ns] (-1 before the first).

    Returns
    -------
    int or None
        ``max(motor, load)`` [ns] if ``|motor - load| <= tolerance_ns`` and that stamp is
        newer than ``last_answered_ns``; else None (no command for this pair).

    """
    if abs(motor_stamp_ns - load_stamp_ns) > tolerance_ns:
        return None
    stamp_ns = max(motor_stamp_ns, load_stamp_ns)
    if not stamp_is_new(stamp_ns, last_answered_ns):
        return None
    return stamp_ns


def pair_is_stale(now: float, motor_received: float, load_received: float,
                  timeout: float) -> bool:
    """
    Timer trigger: whether the held pair is too old to control with.

    The OLDER sample decides: a pair is stale as soon as either encoder has been silent for
    more than ``timeout``, whatever the other one does.

    Parameters
    ----------
    now : float
        Current time [s] (the same monotonic clock as the receive times).
    motor_received, load_received : float
        Arrival times of the held motor and load samples [s].
    timeout : float > 0
        Measurement timeout [s].

    Returns
    -------
    bool
        ``now - min(motor_received, load_received) > timeout``.

    """
    return now - min(motor_received, load_received) > timeout


def watchdog_expired(now: float, last_step: Optional[float], timeout: float) -> bool:
    """
    Whether the watchdog must command zero torque.

    Parameters
    ----------
    now : float
        Current time [s].
    last_step : float or None
        Time [s] of the last answered pair (None: not started, nothing to hold).
    timeout : float > 0
        Measurement timeout [s].

    Returns
    -------
    bool
        ``now - last_step > timeout`` (False before the first answered pair).

    """
    if last_step is None:
        return False
    return now - last_step > timeout


def watchdog_period(timeout: float) -> float:
    """
    Period [s] of the watchdog check for a measurement timeout [s].

    ``timeout / WATCHDOG_CHECKS_PER_TIMEOUT``, at least ``WATCHDOG_MIN_PERIOD``. Zero torque
    is therefore commanded between ``timeout`` and ``timeout + period`` after the last
    answered pair (plus scheduling), then once per period while stale.
    """
    return max(timeout / WATCHDOG_CHECKS_PER_TIMEOUT, WATCHDOG_MIN_PERIOD)


def _check_timeout(timeout: float) -> float:
    timeout = float(timeout)
    if not (math.isfinite(timeout) and timeout > 0.0):
        raise ValueError(f'measurement timeout must be finite and > 0 s, got {timeout!r}')
    return timeout


def _check_tolerance(tolerance_ns: int) -> int:
    if int(tolerance_ns) != tolerance_ns or tolerance_ns < 0:
        raise ValueError(f'stamp tolerance must be an integer >= 0 ns, got {tolerance_ns!r}')
    return int(tolerance_ns)


class SafetyMonitor:
    """
    The controller's safety state: held samples, last answered pair, stale flag.

    The node converts messages to :class:`Sample` s (with its clock's arrival time), asks
    :meth:`accepts` before storing, takes the pair to answer from :meth:`measurement_pair` or
    :meth:`timer_pair`, reports each computed step with :meth:`answered`, and calls
    :meth:`watchdog` periodically (every :func:`watchdog_period`).

    Parameters
    ----------
    trigger : {'measurement', 'timer'}
        What triggers a step (see the node's ``trigger`` parameter).
    timeout : float > 0
        Measurement timeout [s].
    tolerance_ns : int >= 0
        Stamp tolerance of a motor/load pair [ns].

    Attributes
    ----------
    motor, load : Sample or None
        The latest accepted samples.
    last_stamp_ns : int
        Stamp of the last answered pair [ns] (-1 before the first).
    last_step : float or None
        Time [s] of the last answered pair (None before the first).
    stale : bool
        True from the watchdog's firing until the next answered pair.

    Raises
    ------
    ValueError
        For an unknown trigger, a timeout that is not finite and > 0, or a negative or
        fractional tolerance.

    """

    def __init__(self, trigger: str = 'measurement', timeout: float = 0.05,
                 tolerance_ns: int = 0):
        if trigger not in TRIGGERS:
            raise ValueError(f"trigger must be 'measurement' or 'timer', got {trigger!r}")
        self.trigger = trigger
        self.timeout = timeout
        self.tolerance_ns = tolerance_ns
        self.motor: Optional[Sample] = None
        self.load: Optional[Sample] = None
        self.last_stamp_ns = -1
        self.last_step: Optional[float] = None
        self.stale = False

    @property
    def timeout(self) -> float:
        """Measurement timeout [s] (finite, > 0)."""
        return self._timeout

    @timeout.setter
    def timeout(self, value: float):
        self._timeout = _check_timeout(value)

    @property
    def tolerance_ns(self) -> int:
        """Stamp tolerance of a pair [ns] (>= 0)."""
        return self._tolerance_ns

    @tolerance_ns.setter
    def tolerance_ns(self, value: int):
        self._tolerance_ns = _check_tolerance(value)

    def accepts(self, stamp_ns: int) -> bool:
        """Whether a sample stamped ``stamp_ns`` [ns] may be stored (timer: always)."""
        return self.trigger != 'measurement' or stamp_is_new(stamp_ns, self.last_stamp_ns)

    def measurement_pair(self) -> Optional[Tuple[int, float, float]]:
        """
        Measurement trigger: the pair to answer now, or None.

        Returns
        -------
        tuple of (int, float, float) or None
            ``(stamp_ns, theta_m, theta_l)`` of the held samples if they pair
            (:func:`pair_stamp`), else None.

        """
        m, ld = self.motor, self.load
        if m is None or ld is None:
            return None
        stamp_ns = pair_stamp(m.stamp_ns, ld.stamp_ns, self.tolerance_ns, self.last_stamp_ns)
        if stamp_ns is None:
            return None
        return stamp_ns, m.position, ld.position

    def timer_pair(self, now: float) -> Optional[Tuple[int, float, float]]:
        """
        Timer trigger: the held pair to control with at ``now`` [s], or None.

        Returns
        -------
        tuple of (int, float, float) or None
            ``(max(stamps), theta_m, theta_l)``; None before both samples exist or when the
            older one is stale (:func:`pair_is_stale`; the watchdog then commands zero).

        """
        m, ld = self.motor, self.load
        if m is None or ld is None:
            return None
        if pair_is_stale(now, m.received, ld.received, self.timeout):
            return None
        return max(m.stamp_ns, ld.stamp_ns), m.position, ld.position

    def answered(self, stamp_ns: int, now: float) -> bool:
        """
        Record that the pair stamped ``stamp_ns`` [ns] was answered at ``now`` [s].

        Returns
        -------
        bool
            True if this ends a stale period (control resumed).

        """
        self.last_stamp_ns = stamp_ns
        self.last_step = now
        resumed = self.stale
        self.stale = False
        return resumed

    def watchdog(self, now: float) -> bool:
        """
        Watchdog check at ``now`` [s]: True if zero torque must be commanded (sets ``stale``).

        See :func:`watchdog_expired`.
        """
        if not watchdog_expired(now, self.last_step, self.timeout):
            return False
        self.stale = True
        return True
