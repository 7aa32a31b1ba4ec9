"""Closed-loop metrics of a run (tracking error, overshoot, settling, effort, divergence)."""
import math

import numpy as np

__all__ = ['compute_metrics', 'METRIC_UNITS', 'METRIC_LABELS', 'format_metric', 'step_time']

METRIC_UNITS = {
    'rms_error': 'N m | rad', 'peak_error': 'N m | rad', 'overshoot_pct': '%',
    'settling_time': 's', 'steady_state_error': 'N m | rad', 'effort_rms': 'N m',
    'peak_torque': 'N m', 'torque_noise_rms': 'N m', 'disturbance_peak_error': 'N m | rad',
    'control_noise_rms': 'N m', 'diverged': '',
}


METRIC_LABELS = (
    ('rms_error', 'RMS err'), ('peak_error', 'peak err'), ('overshoot_pct', 'overshoot %'),
    ('settling_time', 'settle s'), ('steady_state_error', 'ss err'),
    ('disturbance_peak_error', 'dist peak'), ('effort_rms', 'effort RMS'),
    ('torque_noise_rms', 'dτ RMS'), ('control_noise_rms', 'u noise RMS'),
    ('diverged', 'diverged'))
"""The metrics tools print, in order, with their short column labels."""


def format_metric(value) -> str:
    """Format one metric for a table: ``yes``/``no``, ``-`` for missing or NaN, else 4 digits."""
    if isinstance(value, bool):
        return 'yes' if value else 'no'
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return '-'
    return f'{value:.4g}'


def step_time(setpoint_values, t):
    """Time [s] of the largest jump of a sampled setpoint, or ``None`` if it never moves."""
    jumps = np.abs(np.diff(setpoint_values))
    if jumps.size == 0 or jumps.max() == 0:
        return None
    return float(t[int(np.argmax(jumps)) + 1])


def compute_metrics(t, output, setpoint, torque, settle_band=0.02, tail=0.1, window_end=None,
                    disturbance_time=None):
    """
    Metrics of one run.

    Parameters
    ----------
    t : array [s]
        Sample times.
    output : array
        The controlled quantity: spring torque [N m] (force mode) or load angle [rad].
    setpoint : array
        Its reference, same units.
    torque : array
        Motor torque applied [N m].
    settle_band : float
        Settling band as a fraction of the setpoint step (2 %).
    tail : float
        Fraction of the run at the end used for the steady-state error.
    window_end : float, optional
        End [s] of the overshoot/settling window (e.g. the next disturbance event).
    disturbance_time : float, optional
        Time [s] of a disturbance event; ``disturbance_peak_error`` is the largest error after.

    Returns
    -------
    dict
        ``rms_error``, ``peak_error``, ``overshoot_pct`` (after the largest setpoint jump),
        ``settling_time`` (since that jump; ``nan`` if never settled), ``steady_state_error``
        (mean error over the tail), ``effort_rms``, ``peak_torque``, ``diverged``.

    """
    t = np.asarray(t, float)
    y = np.asarray(output, float)
    r = np.asarray(setpoint, float)
    u = np.asarray(torque, float)
    finite = np.all(np.isfinite(y)) and np.all(np.isfinite(u))
    diverged = (not finite) or bool(np.nanmax(np.abs(y)) > 1e3)
    e = r - y
    valid = np.isfinite(e)
    if not valid.any():
        return {'rms_error': math.nan, 'peak_error': math.nan, 'effort_rms': math.nan,
                'peak_torque': math.nan, 'torque_noise_rms': math.nan, 'diverged': True,
                'steady_state_error': math.nan, 'overshoot_pct': math.nan,
                'settling_time': math.nan, 'disturbance_peak_error': math.nan}
    metrics = {
        'rms_error': float(np.sqrt(np.nanmean(e ** 2))),
        'peak_error': float(np.nanmax(np.abs(e))),
        'effort_rms': float(np.sqrt(np.nanmean(u ** 2))),
        'peak_torque': float(np.nanmax(np.abs(u))),
        'torque_noise_rms': float(np.sqrt(np.nanmean(np.diff(u) ** 2))) if u.size > 1 else 0.0,
        'diverged': diverged,
    }
    n_tail = max(1, int(len(t) * tail))
    metrics['steady_state_error'] = (float(np.mean(e[-n_tail:])) if not diverged
                                     else math.nan)
    metrics['disturbance_peak_error'] = math.nan
    if disturbance_time is not None and np.any(t >= disturbance_time):
        metrics['disturbance_peak_error'] = float(np.nanmax(np.abs(e[t >= disturbance_time])))
    rows = np.isfinite(r) & np.isfinite(t)   # a diverged run leaves NaN rows at its end
    t_step = step_time(r[rows], t[rows])
    metrics['overshoot_pct'] = math.nan
    metrics['settling_time'] = math.nan
    if t_step is not None:
        after = (t >= t_step) & (t < (window_end if window_end and window_end > t_step
                                      else np.inf))
        i0 = int(np.argmax(after))
        before_value = r[i0 - 1] if i0 > 0 else 0.0
        final = r[i0]
        size = final - before_value
        if size != 0:
            excursion = (y[after] - final) * np.sign(size)
            metrics['overshoot_pct'] = float(max(0.0, np.nanmax(excursion)) / abs(size) * 100)
            outside = np.abs(y[after] - final) > settle_band * abs(size)
            if not diverged:
                idx = np.flatnonzero(outside)
                metrics['settling_time'] = 0.0 if idx.size == 0 else (
                    float(t[after][idx[-1]] - t_step) if idx[-1] < outside.size - 1
                    else math.nan)
    return metrics
