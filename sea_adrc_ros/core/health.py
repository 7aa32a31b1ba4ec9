"""
The controller's health over a diagnostics window, as a pure class (no ROS, no clock reads).

Each report compares the cumulative counters now with those at the previous report: rates
per second, new rejections, saturated steps, and the one level and message the controller
publishes on ``/diagnostics`` (``diagnostic_msgs/DiagnosticStatus`` levels). The node passes
its monotonic time in.
"""
from dataclasses import dataclass, field
from typing import Dict, Optional

__all__ = ['OK', 'WARN', 'ERROR', 'Counters', 'HealthReport', 'HealthWindow']

OK, WARN, ERROR = 0, 1, 2
"""``DiagnosticStatus`` levels (``OK``, ``WARN``, ``ERROR``)."""


@dataclass
class Counters:
    """Cumulative counters of a controller (since start)."""

    steps: int = 0
    saturated: int = 0
    rejected: int = 0
    received: Dict[str, int] = field(default_factory=dict)


@dataclass
class HealthReport:
    """One window: level, message, and what happened in it."""

    level: int
    message: str
    span: float                      # [s] window length
    steps: int                       # control steps in the window
    saturated: int                   # saturated steps in the window
    rejected: int                    # rejected input messages in the window
    rates: Dict[str, float]          # [1/s] messages received per topic

    @property
    def command_rate(self) -> float:
        """Return the commands per second in the window [Hz]."""
        return self.steps / self.span

    @property
    def saturated_fraction(self) -> float:
        """Return the fraction of the window's steps that saturated."""
        return self.saturated / self.steps if self.steps else 0.0


class HealthWindow:
    """
    Windowed health of one controller.

    Parameters
    ----------
    now : float
        Start of the first window [s] (monotonic).
    counters : Counters
        The counters at that time.

    """

    def __init__(self, now: float, counters: Optional[Counters] = None):
        self._start = float(now)
        self._last = _copy(counters or Counters())

    def report(self, now: float, counters: Counters, *, stale: bool, started: bool,
               output_faults: int, has_setpoint: bool, timeout: float) -> HealthReport:
        """
        Close the window at ``now`` [s] and open the next one.

        The level, most severe first: ERROR if the measurements are stale (zero torque) or
        every step of the window had a non-finite output; WARN while no pair arrived yet, if
        input messages were rejected, without a setpoint, or if the torque saturated.
        """
        span = max(float(now) - self._start, 1e-9)
        last = self._last
        steps = counters.steps - last.steps
        saturated = counters.saturated - last.saturated
        rejected = counters.rejected - last.rejected
        rates = {t: (n - last.received.get(t, 0)) / span for t, n in counters.received.items()}
        self._start, self._last = float(now), _copy(counters)
        level, message = OK, 'running'
        if stale:
            level, message = ERROR, f'measurements stale (> {timeout} s): commanding zero torque'
        elif not started:
            level, message = WARN, 'waiting for motor and load measurements'
        elif output_faults and steps == 0:
            level, message = ERROR, 'controller output not finite'
        elif rejected:
            level, message = WARN, f'{rejected} input message(s) rejected'
        elif not has_setpoint:
            level, message = WARN, 'no setpoint received (using 0)'
        elif saturated:
            level, message = WARN, f'torque saturated in {saturated} step(s)'
        return HealthReport(level, message, span, steps, saturated, rejected, rates)


def _copy(c: Counters) -> Counters:
    return Counters(c.steps, c.saturated, c.rejected, dict(c.received))
