"""
Analyse runs: the start transient, divergence, the judged metrics, and re-running a bag.

A run is a :class:`~sea_adrc_ros.core.record.RunRecord` whoever produced it: the offline
runner, the ROS run logger or the bag loader (the ROS-side producers,
:mod:`sea_adrc_ros.tools.run_logger` and :mod:`sea_adrc_ros.tools.bag_records`). How a
user's bag is judged (docs/reports.md): the time axis runs from the bag's first measurement
pair (the record's ``configuration[TIME_ORIGIN]`` keeps its absolute
stamp); the bag's clock is sim time or wall clock by :func:`clock_of`; divergence is judged
after the start transient by :func:`divergence_time`, and :func:`run_metrics` applies the
same rule.

:func:`reevaluate` runs any controller variant open loop over the recorded measurements:
its observers are fed the recorded (applied) torque, so their estimates are those the new
tuning would have produced on that data; its own commands are returned for comparison.
"""
import dataclasses
import math
from typing import Optional

import numpy as np

from sea_adrc_ros.bag.reader import clock_kind
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller, SeaController
from sea_adrc_ros.core.metrics import step_time
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.record import RunRecord

__all__ = ['reevaluate', 'run_metrics', 'load_step_events', 'clock_of',
           'start_transient_end', 'divergence_time', 'estimate_unit', 'SIM_TIME',
           'WALL_CLOCK', 'DIVERGENCE_LIMIT', 'TIME_ORIGIN', 'CLOCK', 'ESTIMATE_UNITS',
           'noise_free_twin_torque', 'setpoint_step_time']

SIM_TIME = 'sim time'
WALL_CLOCK = 'wall clock'

TIME_ORIGIN = 'time_origin_ns'
"""Key of a loaded record's ``configuration``: the first sample's absolute stamp [ns]."""

CLOCK = 'clock'
"""Key of a loaded record's ``configuration``: :data:`SIM_TIME` or :data:`WALL_CLOCK`."""

DIVERGENCE_LIMIT = 1e3
"""[N m in force mode, rad in position mode] An output beyond it has diverged."""

ESTIMATE_UNITS = {
    'theta_m': 'rad', 'theta_l': 'rad', 'omega_m': 'rad/s', 'omega_l': 'rad/s',
    'f1': 'rad/s^2', 'f2': 'rad/s^2', "f2'": 'rad/s^3', "f2''": 'rad/s^4',
    "theta_l'": 'rad/s', "theta_l''": 'rad/s^2', "theta_l'''": 'rad/s^3',
    'd_hat': 'N m', 'h_hat': 'N m', 'alpha_m': 'rad/s^2',
    'tau_m': 'N m', 'tau_unsaturated': 'N m', 'tau_load_hat': 'N m',
}
"""Unit of each published estimate; ``f`` and ``setpoint`` depend on the mode."""


def estimate_unit(name, mode):
    """
    Return the unit of the estimate ``name`` in ``mode`` ('' if unknown).

    The total disturbance ``f`` of the linear ADRCs is an acceleration: the motor's
    [rad/s^2] for force-mode ``ladrc``, the load angle's fourth derivative [rad/s^4] for
    position-mode ``eladrc``. ``setpoint`` is [N m] in force mode, [rad] in position mode.
    """
    if name == 'f':
        return 'rad/s^2' if mode == 'force' else 'rad/s^4'
    if name == 'setpoint':
        return 'N m' if mode == 'force' else 'rad'
    return ESTIMATE_UNITS.get(name, '')


def clock_of(first_stamp_ns):
    """
    Return the clock that stamped a bag: :data:`SIM_TIME` or :data:`WALL_CLOCK`.

    The rule of ``sea_bag info`` (:func:`sea_adrc_ros.bag.reader.clock_kind`) applied to the
    first sample's stamp: before 1e9 s after the epoch (2001-09-09) it is sim time (a
    simulator's ``/clock`` starts near 0), from then on a wall clock (a real-time run, a
    driver on hardware).

    Parameters
    ----------
    first_stamp_ns : int
        Stamp of the bag's first sample [ns since the clock's origin].

    """
    return SIM_TIME if clock_kind(first_stamp_ns) == 'sim' else WALL_CLOCK


def start_transient_end(output, torque=None):
    """
    Return the index of the first sample after the start transient (None if no sample).

    The start transient is every sample before the first one whose controlled output and
    motor torque are both finite: before it the loop is not closed (the recorder heard the
    plant before the controller's first command, or before the simulator's true state). A run
    without such a sample starts at its first finite output.

    Parameters
    ----------
    output : array
        Controlled output per sample [N m or rad].
    torque : array, optional
        Motor torque per sample [N m] (NaN where no command was recorded).

    """
    known = np.isfinite(np.asarray(output, float))
    closed = known & np.isfinite(np.asarray(torque, float)) if torque is not None else known
    for mask in (closed, known):
        if mask.any():
            return int(np.argmax(mask))
    return None


def divergence_time(t, output, torque=None, limit=DIVERGENCE_LIMIT):
    """
    Return the time [s] at which a run diverged, or None (the rule of docs/reports.md).

    After the start transient (:func:`start_transient_end`) the run has diverged at the
    first sample whose output is beyond the bound: ``|y| > limit``, infinities included. A NaN
    output there is a missing sample (a dropped best-effort message, the recorder stopping),
    not a divergence; the samples of the start transient are not judged.

    Parameters
    ----------
    t : array
        Sample times [s]; NaN rows (the offline runner's rows after a divergence) allowed.
    output : array
        Controlled output [N m in force mode, rad in position mode].
    torque : array, optional
        Motor torque [N m]; where it is finite the loop is closed.
    limit : float
        The bound [N m or rad] (:data:`DIVERGENCE_LIMIT`).

    """
    t = np.asarray(t, float)
    y = np.asarray(output, float)
    start = start_transient_end(y, torque)
    if start is None:
        return None
    with np.errstate(invalid='ignore'):
        beyond = np.abs(y[start:]) > limit          # NaN compares False: a missing sample
    if not beyond.any():
        return None
    i = start + int(np.argmax(beyond))
    known = np.flatnonzero(np.isfinite(t[:i + 1]))  # the last sample time known at i
    return float(t[known[-1]]) if known.size else 0.0


def load_step_events(t, tau_load):
    """
    Return the times [s] where a recorded true load torque steps (the fallback rule).

    Used when a bag does not say which load profile ran: a step is a sample-to-sample change
    50x larger than the median change, so a sine is not mistaken for one.
    """
    if tau_load is None or not np.any(np.isfinite(tau_load)):
        return ()
    change = np.abs(np.diff(np.nan_to_num(tau_load)))
    if change.size == 0:
        return ()
    threshold = max(50.0 * float(np.median(change)), 1e-9)
    return tuple(float(x) for x in t[np.flatnonzero(change > threshold) + 1])


def noise_free_twin_torque(plant: Optional[dict], controller: Optional[dict], config,
                           setpoint) -> Optional[np.ndarray]:
    """
    Return the motor torque [N m] of a recorded lockstep run's twin without noise, or None.

    The control-noise metric ``RMS(u - u_clean)`` needs the same run without measurement
    noise (docs/analysis.md). A bag of the simulated plant in lockstep (``sea_bringup``, the
    demo) says everything that run needs: the plant's configuration (parameters, load and
    motor torque profiles, initial state, friction, delay), the controller's design
    (``config``) and its start from the zero state (``soft_engage`` false), and the recorded
    setpoint per sample. None for any other bag (a driver's, a real-time or noise-free run).
    """
    if not plant or not controller or config is None:
        return None
    noise = plant.get('noise_std_deg') or (0.0, 0.0)
    if plant.get('timing') != 'lockstep' or not any(float(v) > 0.0 for v in noise) \
            or controller.get('soft_engage', True):
        return None
    try:
        params = SeaParameters.from_mapping({f: float(plant[f'sea.{f}']) for f in SEA_FIELDS})
        twin = SeaPlant(params, 1.0 / config.rate,
                        load_torque=profile_from_spec(plant.get('load_torque')),
                        motor_torque=profile_from_spec(plant.get('motor_torque')),
                        x0=list(plant.get('initial_state') or (0.0, 0.0, 0.0, 0.0)),
                        coulomb_friction=float(plant.get('coulomb_friction') or 0.0),
                        command_delay=float(plant.get('command_delay') or 0.0))
        law = make_controller(config)
    except (KeyError, TypeError, ValueError):
        return None        # a configuration this version cannot rebuild: no metric
    setpoint = np.asarray(setpoint, dtype=float)
    torque = np.full(len(setpoint), np.nan)
    for k, r in enumerate(setpoint):
        if not math.isfinite(r):
            break                              # a missing sample: the twin stops there
        torque[k] = law.step(twin.measure(), r)
        twin.step(torque[k])
    return torque


def run_metrics(run: RunRecord) -> dict:
    """
    Return the closed-loop metrics of a recorded run, judged as docs/reports.md says.

    The record's metrics (:meth:`RunRecord.compute_metrics`) over the samples after the start
    transient whose output is known (:func:`start_transient_end`; a NaN output is a missing
    sample), with ``diverged`` and ``divergence_time`` [s] from :func:`divergence_time`.
    """
    output = run.output
    c = run.columns
    t_div = divergence_time(c['t'], output, c['tau_m'])
    start = start_transient_end(output, c['tau_m'])
    keep = np.zeros(run.steps, bool)
    if start is not None:
        keep[start:] = True
    keep &= ~np.isnan(output)
    if keep.any() and not keep.all():
        judged = dataclasses.replace(run, columns={k: v[keep] for k, v in c.items()},
                                     estimates=run.estimates[keep], metrics={})
        metrics = judged.compute_metrics()
    else:
        metrics = run.compute_metrics()
    metrics['diverged'] = t_div is not None
    metrics['divergence_time'] = t_div
    run.metrics = metrics
    return metrics


def reevaluate(run: RunRecord, config: ControllerConfig) -> dict:
    """
    Run ``config``'s controller open loop over ``run``'s measurements.

    The observers see the recorded torque (what the plant received); steps without a
    recorded command are skipped. The rate is the recorded controller's (its
    ``controller/configuration``); only for a bag without one, the median sample period.

    Returns
    -------
    dict
        ``t``, ``tau_recorded``, ``tau_new`` [N m], ``estimate_names`` and ``estimates``
        ``(steps, n)`` of the new controller, and ``config`` (the one actually used).

    """
    c = run.columns
    if math.isfinite(run.rate):
        config = config.replace(rate=float(run.rate))
    controller = SeaController(config)
    tau_new = np.full(run.steps, math.nan)
    est = np.full((run.steps, len(controller.estimate_names)), math.nan)
    setpoint = np.nan_to_num(c['setpoint'], nan=0.0)
    for k in range(run.steps):
        applied = c['tau_m'][k]
        y = (c['theta_m_meas'][k], c['theta_l_meas'][k])
        if not (math.isfinite(applied) and math.isfinite(y[0]) and math.isfinite(y[1])):
            continue
        tau_new[k] = controller.step(y, setpoint[k], applied=applied)
        est[k] = controller.estimates()
    return {'t': c['t'], 'tau_recorded': c['tau_m'], 'tau_new': tau_new,
            'estimate_names': controller.estimate_names, 'estimates': est, 'config': config}


def setpoint_step_time(run: RunRecord):
    """Time [s] of the largest setpoint jump in the run (None if constant)."""
    c = run.columns
    ok = np.isfinite(c['setpoint'])
    return step_time(c['setpoint'][ok], c['t'][ok])
