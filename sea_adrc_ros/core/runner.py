"""Offline closed-loop runner: plant + controller stepped in lockstep, no ROS."""
import time

import numpy as np

from .controllers import SeaController
from .plant import SeaPlant
from .profiles import profile_from_spec
from .record import COLUMN_NAMES, RunRecord
from .scenario import check_run_size, MAX_STEPS, Scenario

__all__ = ['RunResult', 'run_scenario', 'run_closed_loop', 'CSV_COLUMNS', 'scenario_record',
           'metrics_of']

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


def scenario_record(scenario: Scenario, variant: str, columns, estimate_names=(),
                    estimates=None, source='offline', wall_time=0.0,
                    rate=None) -> RunRecord:
    """
    Wrap one run of ``scenario``'s ``variant`` as a :class:`RunRecord` with its metrics.

    The record knows the controller's configuration (rate, model) and the scenario's
    disturbance events, so every producer (offline, ROS) gets the same metric window.
    """
    config = scenario.controller_config(variant, rate=rate)
    record = RunRecord(label=variant, mode=scenario.mode, columns=columns, rate=config.rate,
                       variant=variant, estimate_names=tuple(estimate_names),
                       estimates=estimates, model=config.model,
                       events=scenario.disturbance_events(), has_truth=True,
                       scenario=scenario.name, source=source, wall_time=wall_time,
                       configuration={'controller': config, 'plant': scenario.plant})
    record.compute_metrics()
    return record


def run_scenario(scenario: Scenario, variant: str, rate=None, seed=None) -> RunRecord:
    """Run one controller of ``scenario`` offline; return its record with metrics."""
    if rate is not None:
        scenario = scenario.with_rate(rate)
    check_run_size(scenario.duration, scenario.rate)   # before the plant's arrays exist
    config = scenario.controller_config(variant)
    controller = SeaController(config)
    plant = SeaPlant(scenario.plant, config.dt, load_torque=scenario.load_torque,
                     motor_torque=scenario.motor_torque, noise_std_deg=scenario.noise_std_deg,
                     seed=scenario.seed if seed is None else seed, x0=scenario.initial_state)
    start = time.perf_counter()
    columns, estimates = run_closed_loop(plant, controller, scenario.setpoint, scenario.steps)
    wall = time.perf_counter() - start
    return scenario_record(scenario, variant, columns, controller.estimate_names, estimates,
                           wall_time=wall)


def metrics_of(result: RunRecord, scenario: Scenario) -> dict:
    """Return the metrics of ``result`` with ``scenario``'s disturbance events as its window."""
    result.events = scenario.disturbance_events()
    return result.compute_metrics()
