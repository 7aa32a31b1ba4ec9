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
* **Time reset**: a stamp more than ``jump_threshold`` below the last answered pair (or, with
  the timer trigger, below the newest held sample) is not an old sample but a clock that
  restarted (a driver restart, a looping replay, or the return to normal time after one pair
  stamped in the future). :meth:`SafetyMonitor.classify` then drops the held samples and the
  high-water mark, counts the reset and stores the sample; the node logs a WARN and
  re-engages the controller (soft engage). Smaller backward steps are still old samples.
* **Consistent tolerances** (:func:`check_tolerances`): ``stamp_tolerance <
  time_jump_threshold`` (a sample that pairs within the tolerance lags the last answered
  stamp by at most the tolerance, so it must never count as a time reset) and
  ``stamp_tolerance < measurement_timeout`` (a pair never joins samples further apart than a
  measurement may age); the timeout is finite and > 0. The controller node refuses a start
  or a parameter change that breaks one, naming the rule.
"""
import math
from typing import NamedTuple, Optional, Tuple

__all__ = ['Sample', 'TRIGGERS', 'WATCHDOG_CHECKS_PER_TIMEOUT', 'WATCHDOG_MIN_PERIOD',
           'DEFAULT_JUMP_THRESHOLD', 'STAMP_CLASSES', 'stamp_is_new', 'stamp_is_time_reset',
           'pair_stamp', 'pair_is_stale', 'watchdog_expired', 'watchdog_period',
           'TOLERANCE_SETTINGS', 'check_tolerances', 'SafetyMonitor']

#: Trigger modes of the controller node.
TRIGGERS = ('measurement', 'timer')
#: The watchdog checks this many times per measurement timeout ...
WATCHDOG_CHECKS_PER_TIMEOUT = 4
#: ... but not more often than every 2 ms [s] (500 Hz).
WATCHDOG_MIN_PERIOD = 0.002
#: A stamp this far [s] below the last answered one is a time reset, not an old sample:
#: 100 control periods at 1 kHz, twice the default measurement timeout, far beyond any
#: transport reordering, and below the 0.5 s within which control must resume.
DEFAULT_JUMP_THRESHOLD = 0.1
#: What :meth:`SafetyMonitor.classify` says about a stamp.
STAMP_CLASSES = ('new', 'old', 'reset')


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


def stamp_is_time_reset(stamp_ns: int, reference_ns: int, threshold_ns: int) -> bool:
    """
    Whether a stamp lies so far behind the reference that the clock must have restarted.

    Parameters
    ----------
    stamp_ns : int
        Stamp of the sample [ns].
    reference_ns : int
        The newest stamp the monitor holds or answered [ns] (-1 before the first: never a
        reset then).
    threshold_ns : int >= 0
        Largest backward step that is still an old sample [ns].

    Returns
    -------
    bool
        ``reference_ns - stamp_ns > threshold_ns`` (and ``reference_ns >= 0``).

    """
    return reference_ns >= 0 and reference_ns - stamp_ns > threshold_ns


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


#: The settings :func:`check_tolerances` relates, in its argument order.
TOLERANCE_SETTINGS = ('stamp_tolerance', 'time_jump_threshold', 'measurement_timeout')


def check_tolerances(stamp_tolerance: float, time_jump_threshold: float,
                     measurement_timeout: float) -> None:
    """
    Refuse stamp and time tolerances that contradict each other.

    Parameters
    ----------
    stamp_tolerance : float >= 0
        Largest stamp difference of a motor/load pair [s].
    time_jump_threshold : float >= 0
        Largest backward stamp step that is still an old sample [s].
    measurement_timeout : float > 0
        Wall time without an answered pair before zero torque [s].

    Raises
    ------
    ValueError
        Naming the rule broken: the timeout must be finite and > 0;
        ``stamp_tolerance < time_jump_threshold`` (else a sample that pairs, lagging the
        last answered stamp by up to the tolerance, is taken for a time reset: control
        re-engages on every pair); ``stamp_tolerance < measurement_timeout`` (else a pair may
        join samples further apart than a measurement may age before zero torque).

    """
    tolerance, threshold = float(stamp_tolerance), float(time_jump_threshold)
    timeout = _check_timeout(measurement_timeout)
    if not tolerance < threshold:
        raise ValueError(
            f'stamp_tolerance ({tolerance:g} s) must be smaller than time_jump_threshold '
            f'({threshold:g} s): a sample that pairs within the tolerance would be taken for '
            'a time reset')
    if not tolerance < timeout:
        raise ValueError(
            f'stamp_tolerance ({tolerance:g} s) must be smaller than measurement_timeout '
            f'({timeout:g} s): a pair would join samples further apart than a measurement '
            'may age')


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
    jump_threshold : float >= 0
        Largest backward stamp step [s] that is still an old sample; a larger one is a time
        reset (:meth:`classify`). Default :data:`DEFAULT_JUMP_THRESHOLD` (0.1 s).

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
    time_resets : int
        Number of time resets detected by :meth:`classify`.
    last_reset : tuple of (int, int) or None
        ``(from_ns, to_ns)`` of the last time reset: the reference stamp it jumped back from
        and the stamp that caused it [ns] (for the node's WARN).

    Raises
    ------
    ValueError
        For an unknown trigger, a timeout that is not finite and > 0, a negative or
        fractional tolerance, or a jump threshold that is not finite and >= 0.

    """

    def __init__(self, trigger: str = 'measurement', timeout: float = 0.05,
                 tolerance_ns: int = 0, jump_threshold: float = DEFAULT_JUMP_THRESHOLD):
        if trigger not in TRIGGERS:
            raise ValueError(f"trigger must be 'measurement' or 'timer', got {trigger!r}")
        self.trigger = trigger
        self.timeout = timeout
        self.tolerance_ns = tolerance_ns
        self.jump_threshold = jump_threshold
        self.motor: Optional[Sample] = None
        self.load: Optional[Sample] = None
        self.last_stamp_ns = -1
        self.last_step: Optional[float] = None
        self.stale = False
        self.time_resets = 0
        self.last_reset: Optional[Tuple[int, int]] = None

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

    @property
    def jump_threshold(self) -> float:
        """Largest backward stamp step [s] that is still an old sample (finite, >= 0)."""
        return self._jump_threshold

    @jump_threshold.setter
    def jump_threshold(self, value: float):
        value = float(value)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f'jump threshold must be finite and >= 0 s, got {value!r}')
        self._jump_threshold = value
        self._jump_threshold_ns = int(round(value * 1e9))

    def accepts(self, stamp_ns: int) -> bool:
        """
        Whether a sample stamped ``stamp_ns`` [ns] is newer than the last answered pair.

        A pure query (timer: always True); it does not detect time resets, so a node uses
        :meth:`classify` instead.
        """
        return self.trigger != 'measurement' or stamp_is_new(stamp_ns, self.last_stamp_ns)

    def reference_stamp_ns(self) -> int:
        """
        Return the stamp [ns] a time reset is measured from (-1 before the first sample).

        The last answered pair's; with the timer trigger also the newest held sample's (it
        answers held samples whatever their stamps).
        """
        if self.trigger == 'measurement':
            return self.last_stamp_ns
        held = [s.stamp_ns for s in (self.motor, self.load) if s is not None]
        return max([self.last_stamp_ns] + held)

    def classify(self, stamp_ns: int) -> str:
        """
        Classify a sample's stamp before storing it; on a time reset, reset the monitor.

        Parameters
        ----------
        stamp_ns : int
            Stamp of the arriving sample [ns].

        Returns
        -------
        str
            ``'reset'`` if the stamp is more than ``jump_threshold`` below
            :meth:`reference_stamp_ns` (:func:`stamp_is_time_reset`): the held samples and
            the last answered stamp are dropped, ``time_resets`` counts it and
            ``last_reset`` says from where to where; store the sample and re-engage.
            Otherwise ``'new'`` (store it) or, with the measurement trigger only, ``'old'``
            (not newer than the last answered pair: reject it as ``old_stamp``).

        """
        reference = self.reference_stamp_ns()
        if stamp_is_time_reset(stamp_ns, reference, self._jump_threshold_ns):
            self.motor = self.load = None
            self.last_stamp_ns = -1
            self.time_resets += 1
            self.last_reset = (reference, int(stamp_ns))
            return 'reset'
        return 'new' if self.accepts(stamp_ns) else 'old'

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
