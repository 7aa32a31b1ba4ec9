"""
Offline closed-loop runner: plant + controller stepped in lockstep, no ROS.

A scenario with measurement noise is run twice, the second time without noise (its twin),
so the record knows ``RMS(u - u_clean)``, the control noise
(:func:`~sea_adrc_ros.core.record.control_noise_rms`).
"""
from dataclasses import replace
import time

import numpy as np

from .controllers import SeaController
from .plant import SeaPlant
from .profiles import profile_from_spec
from .record import COLUMN_NAMES, RunRecord
from .scenario import check_run_size, MAX_STEPS, Scenario

__all__ = ['RunResult', 'run_scenario', 'run_closed_loop', 'CSV_COLUMNS', 'scenario_record',
           'metrics_of', 'has_noise', 'noise_free_torque']

CSV_COLUMNS = COLUMN_NAMES
"""Per-step columns (:data:`sea_adrc_ros.core.record.COLUMNS` has their units)."""

RunResult = RunRecord
"""An offline run is a :class:`~sea_adrc_ros.core.record.RunRecord` like any other."""


def run_closed_loop(plant: SeaPlant, controller: SeaController, setpoint, steps,
                    progress=None):
    """
    Run ``steps`` periods: measure, compute, record, then apply the torque for one period.

    The order per step ``k`` (time ``t_k = k dt``) is what the ROS lockstep does too:
    ``y_k = plant.measure()``, ``r_k = setpoint(t_k)``, ``u_k = controller.step(y_k, r_k)``,
    record, ``plant.step(u_k)``.

    Returns
    -------
    (columns, estimates) : dict of arrays, ndarray (steps, n_estimates)

    Raises
    ------
    InputError
        If ``steps`` exceeds :data:`~sea_adrc_ros.core.scenario.MAX_STEPS` (checked before
        anything is allocated; the message gives the memory it would take).

    """
    if steps > MAX_STEPS:
        check_run_size(steps * plant.dt, 1.0 / plant.dt)
    profile = profile_from_spec(setpoint)
    data = np.full((steps, len(CSV_COLUMNS)), np.nan)
    estimates = np.full((steps, len(controller.estimate_names)), np.nan)
    p = plant.params
    for k in range(steps):
        t = plant.t
        y = plant.measure()
        r = profile.value(t)
        x = plant.x
        if not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e9:
            break                                         # diverged: leave NaN rows
        u = controller.step(y, r)
        truth_l = plant.external_load_torque(t)
        data[k] = (t, x[0], x[1], u, r, p.k * (x[0] / p.N - x[1]), truth_l, y[0], y[1],
                   x[2], x[3], plant.external_motor_torque(t) / p.I_M, truth_l / p.I_L)
        estimates[k] = controller.estimates()
        plant.step(u)
        if progress is not None and k % 1000 == 0:
            progress(k, steps)
    return {name: data[:, i] for i, name in enumerate(CSV_COLUMNS)}, estimates


def has_noise(scenario: Scenario) -> bool:
    """Return whether ``scenario`` has measurement noise on either angle."""
    return any(float(s) > 0.0 for s in scenario.noise_std_deg)


def scenario_record(scenario: Scenario, variant: str, columns, estimate_names=(),
                    estimates=None, source='offline', wall_time=0.0,
                    rate=None, clean_torque=None) -> RunRecord:
    """
    Wrap one run of ``scenario``'s ``variant`` as a :class:`RunRecord` with its metrics.

    The record knows the controller's configuration (rate, model) and the scenario's
    disturbance events, so every producer (offline, ROS) gets the same metric window.
    ``clean_torque`` [N m], the torque of the noise-free twin, adds the control-noise
    metric ``RMS(u - u_clean)``.
    """
    config = scenario.controller_config(variant, rate=rate)
    record = RunRecord(label=variant, mode=scenario.mode, columns=columns, rate=config.rate,
                       variant=variant, estimate_names=tuple(estimate_names),
                       estimates=estimates, model=config.model,
                       events=scenario.disturbance_events(), has_truth=True,
                       scenario=scenario.name, source=source, wall_time=wall_time,
                       configuration={'controller': config, 'plant': scenario.plant},
                       clean_torque=None if clean_torque is None
                       else np.asarray(clean_torque, float))
    record.compute_metrics()
    return record


def _run_columns(scenario: Scenario, variant: str, seed):
    config = scenario.controller_config(variant)
    controller = SeaController(config)
    options = scenario.plant_options()         # torques, noise, initial state, friction, delay
    if seed is not None:
        options['seed'] = seed
    plant = SeaPlant(scenario.plant, config.dt, **options)
    columns, estimates = run_closed_loop(plant, controller, scenario.setpoint, scenario.steps)
    return columns, estimates, controller.estimate_names


def noise_free_torque(scenario: Scenario, variant: str):
    """
    Return the motor torque [N m] per step of ``scenario``'s ``variant`` without any noise.

    The twin of a noisy run (the same plant, disturbances, setpoint and controller with
    ``noise_std_deg = (0, 0)``); any producer of a record of that run (the ROS run logger
    too) passes it as ``clean_torque`` to get ``control_noise_rms``.
    """
    clean = replace(scenario, noise_std_deg=(0.0, 0.0))
    return _run_columns(clean, variant, None)[0]['tau_m']


def run_scenario(scenario: Scenario, variant: str, rate=None, seed=None,
                 clean_twin=None) -> RunRecord:
    """
    Run one controller of ``scenario`` offline; return its record with metrics.

    Parameters
    ----------
    scenario : Scenario
        The case: plant, disturbances, setpoint, noise and the controllers' settings.
    variant : str
        Controller variant of the scenario's mode.
    rate : float, optional
        Control rate [Hz] instead of the scenario's.
    seed : int, optional
        Noise seed instead of the scenario's.
    clean_twin : bool, optional
        Also run the scenario without measurement noise and record the control noise
        ``RMS(u - u_clean)`` [N m] (metric ``control_noise_rms``). Default: whenever the
        scenario has noise. The twin doubles the run time; ``wall_time`` is the noisy run's.

    """
    if rate is not None:
        scenario = scenario.with_rate(rate)
    check_run_size(scenario.duration, scenario.rate)   # before the plant's arrays exist
    if clean_twin is None:
        clean_twin = has_noise(scenario)
    start = time.perf_counter()
    columns, estimates, names = _run_columns(scenario, variant, seed)
    wall = time.perf_counter() - start
    clean_torque = noise_free_torque(scenario, variant) if clean_twin else None
    return scenario_record(scenario, variant, columns, names, estimates,
                           wall_time=wall, clean_torque=clean_torque)


def metrics_of(result: RunRecord, scenario: Scenario) -> dict:
    """Return the metrics of ``result`` with ``scenario``'s disturbance events as its window."""
    result.events = scenario.disturbance_events()
    return result.compute_metrics()
