"""
Offline closed-loop runner: plant + controller stepped in lockstep, no ROS.

A scenario with measurement noise is run twice, the second time without noise (its twin),
so the record knows ``RMS(u - u_clean)``, the control noise
(:func:`~sea_adrc_ros.core.record.control_noise_rms`).

One closed loop (:func:`closed_loop`) runs K >= 1 plants: one actuator on its controller's
own step (:func:`run_scenario`, the K = 1 case), K on one
:class:`~sea_adrc_ros.core.bank.ControllerBank` (:func:`run_multi_scenario`); each
actuator's record is what :func:`run_scenario` gives for that actuator alone (to 1e-12, the
bank's rounding).
"""
from dataclasses import replace
import time
from typing import Dict, List, Sequence

import numpy as np

from .bank import ControllerBank
from .controllers import SeaController
from .plant import SeaPlant
from .profiles import profile_from_spec
from .record import COLUMN_NAMES, RunRecord
from .scenario import check_run_size, MAX_STEPS, MultiScenario, Scenario

__all__ = ['RunResult', 'run_scenario', 'closed_loop', 'run_closed_loop', 'CSV_COLUMNS',
           'scenario_record', 'metrics_of', 'has_noise', 'noise_free_torque',
           'run_multi_scenario', 'actuator_label']

CSV_COLUMNS = COLUMN_NAMES
"""Per-step columns (:data:`sea_adrc_ros.core.record.COLUMNS` has their units)."""

RunResult = RunRecord
"""An offline run is a :class:`~sea_adrc_ros.core.record.RunRecord` like any other."""


def closed_loop(plants: Sequence[SeaPlant], controllers: Sequence[SeaController], setpoints,
                steps, progress=None) -> List[tuple]:
    """
    Run K >= 1 plants and their controllers for ``steps`` periods: the one closed loop.

    Per step ``k`` (time ``t_k = k dt``), what the ROS lockstep does too: every plant's
    ``y_k = plant.measure()`` and ``r_k = setpoint(t_k)``, the K torques
    ``u_k = step(y_k, r_k)``, record, every ``plant.step(u_k)``. One actuator is stepped by
    its controller's own :meth:`SeaController.step`, K > 1 by one
    :class:`~sea_adrc_ros.core.bank.ControllerBank` (the same numbers to its rounding). A
    plant that diverges (non-finite or beyond 1e9) leaves NaN rows from that step on; the
    others go on (the bank is rebuilt without it, each controller keeping its state).

    Parameters
    ----------
    plants : sequence of SeaPlant
        One per actuator, all with the same ``dt`` [s].
    controllers : sequence of SeaController
        One per actuator, in the same order.
    setpoints : sequence of profile specs
        One per actuator (N m in force mode, rad in position mode).
    steps : int
        Control periods.
    progress : callable(k, steps), optional
        Called every 1000 steps.

    Returns
    -------
    list of (columns, estimates)
        Per actuator: a dict of :data:`CSV_COLUMNS` arrays (steps,) and its controller's
        estimates (steps, n_estimates).

    Raises
    ------
    InputError
        If ``steps`` exceeds :data:`~sea_adrc_ros.core.scenario.MAX_STEPS` (checked before
        anything is allocated; the message gives the memory it would take).
    ValueError
        If the counts differ or the plants do not share one ``dt``.

    """
    plants, controllers = list(plants), list(controllers)
    profiles = [profile_from_spec(spec) for spec in setpoints]
    if not len(plants) == len(controllers) == len(profiles) or not plants:
        raise ValueError(f'need as many plants, controllers and setpoints (at least one), '
                         f'got {len(plants)}, {len(controllers)} and {len(profiles)}')
    if len({plant.dt for plant in plants}) != 1:
        raise ValueError('the plants of one run must share one period dt')
    if steps > MAX_STEPS:
        check_run_size(steps * plants[0].dt, 1.0 / plants[0].dt)
    data = [np.full((steps, len(CSV_COLUMNS)), np.nan) for _ in plants]
    estimates = [np.full((steps, len(c.estimate_names)), np.nan) for c in controllers]
    live = list(range(len(plants)))                  # the actuators not diverged
    step = _stepper(controllers, live)
    for k in range(steps):
        samples = []                                 # (actuator, t_k, x_k, y_k, r_k)
        diverged = False
        for j in live:
            plant = plants[j]
            t = plant.t
            y = plant.measure()
            x = plant.x
            if _diverged(x):
                diverged = True
            samples.append((j, t, x, y, profiles[j].value(t)))
        if diverged:                                 # NaN rows from here on
            samples = [s for s in samples if not _diverged(s[2])]
            live = [s[0] for s in samples]
            if not live:
                break
            step = _stepper(controllers, live)
        for (j, t, x, y, r), u in zip(samples, step(samples)):
            data[j][k] = _sample_row(plants[j], t, x, y, u, r)
            estimates[j][k] = controllers[j].estimates()
            plants[j].step(u)
        if progress is not None and k % 1000 == 0:
            progress(k, steps)
    return [({name: d[:, i] for i, name in enumerate(CSV_COLUMNS)}, e)
            for d, e in zip(data, estimates)]


def _stepper(controllers, live):
    """Return ``step(samples) -> torques`` of the ``live`` controllers (one, or a bank)."""
    if len(live) == 1:
        one = controllers[live[0]].step
        return lambda samples: (one(*samples[0][3:]),)
    bank = ControllerBank([controllers[j] for j in live])
    return lambda samples: bank.step([s[3] for s in samples],
                                     [s[4] for s in samples]).tolist()


def run_closed_loop(plant: SeaPlant, controller: SeaController, setpoint, steps,
                    progress=None):
    """
    Run one plant and its controller: :func:`closed_loop`'s K = 1 case.

    Returns
    -------
    (columns, estimates) : dict of arrays, ndarray (steps, n_estimates)

    Raises
    ------
    InputError
        If ``steps`` exceeds :data:`~sea_adrc_ros.core.scenario.MAX_STEPS`.

    """
    return closed_loop([plant], [controller], [setpoint], steps, progress)[0]


def _sample_row(plant: SeaPlant, t, x, y, u, r):
    """Return one row of :data:`CSV_COLUMNS` at sample time ``t`` [s] (true state ``x``)."""
    p = plant.params
    truth_l = plant.external_load_torque(t)
    return (t, x[0], x[1], u, r, p.k * (x[0] / p.N - x[1]), truth_l, y[0], y[1],
            x[2], x[3], plant.external_motor_torque(t) / p.I_M, truth_l / p.I_L)


def _diverged(x) -> bool:
    """Return whether a plant state ``x`` left the finite range the runner records."""
    return not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e9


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


def _run_columns(runs: Sequence[tuple], steps, seed=None) -> List[tuple]:
    """
    Build the controller and plant of each ``(scenario, variant)`` and run them together.

    Returns ``[(columns, estimates, estimate_names)]`` in the order of ``runs``; ``seed``
    [int] replaces every scenario's noise seed.
    """
    controllers, plants = [], []
    for scenario, variant in runs:
        controller = SeaController(scenario.controller_config(variant))
        options = scenario.plant_options()     # torques, noise, initial state, friction, delay
        if seed is not None:
            options['seed'] = seed
        controllers.append(controller)
        plants.append(SeaPlant(scenario.plant, controller.dt, **options))
    results = closed_loop(plants, controllers, [scenario.setpoint for scenario, _ in runs],
                          steps)
    return [(columns, estimates, controller.estimate_names)
            for (columns, estimates), controller in zip(results, controllers)]


def _quiet(scenario: Scenario) -> Scenario:
    """Return ``scenario`` without measurement noise (its noise-free twin)."""
    return replace(scenario, noise_std_deg=(0.0,) * len(scenario.noise_std_deg))


def noise_free_torque(scenario: Scenario, variant: str):
    """
    Return the motor torque [N m] per step of ``scenario``'s ``variant`` without any noise.

    The twin of a noisy run (the same plant, disturbances, setpoint and controller with
    ``noise_std_deg = (0, 0)``); any producer of a record of that run (the ROS run logger
    too) passes it as ``clean_torque`` to get ``control_noise_rms``.
    """
    clean = _quiet(scenario)
    return _run_columns([(clean, variant)], clean.steps)[0][0]['tau_m']


def _run_records(runs: Sequence[tuple], steps, seed=None, clean_twin=None) -> List[RunRecord]:
    """
    Run every ``(scenario, variant)`` of ``runs`` together; return a record each.

    The runs whose scenario has noise (every run with ``clean_twin`` True, none with False)
    run once more together without it, for ``control_noise_rms``; ``wall_time`` is the
    noisy run's [s].
    """
    start = time.perf_counter()
    results = _run_columns(runs, steps, seed)
    wall = time.perf_counter() - start
    twins = [i for i, (scenario, _) in enumerate(runs)
             if (has_noise(scenario) if clean_twin is None else clean_twin)]
    clean = {}
    if twins:
        quiet = [(_quiet(runs[i][0]), runs[i][1]) for i in twins]
        for i, (columns, _, _) in zip(twins, _run_columns(quiet, steps)):
            clean[i] = columns['tau_m']
    return [scenario_record(scenario, variant, columns, names, estimates, wall_time=wall,
                            clean_torque=clean.get(i))
            for i, ((scenario, variant), (columns, estimates, names))
            in enumerate(zip(runs, results))]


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
    return _run_records([(scenario, variant)], scenario.steps, seed, clean_twin)[0]


def metrics_of(result: RunRecord, scenario: Scenario) -> dict:
    """Return the metrics of ``result`` with ``scenario``'s disturbance events as its window."""
    result.events = scenario.disturbance_events()
    return result.compute_metrics()


def actuator_label(actuator: str, variant: str) -> str:
    """Return the record label of an actuator's run: ``'<actuator>/<variant>'``."""
    return f'{actuator}/{variant}'


def run_multi_scenario(multi: MultiScenario, clean_twin=None) -> Dict[str, RunRecord]:
    """
    Run a K-actuator scenario offline: one controller bank, K plants; a record per actuator.

    Parameters
    ----------
    multi : MultiScenario
        The actuators (each a single-actuator scenario and its variant), duration and rate.
    clean_twin : bool, optional
        Also run the noisy actuators without measurement noise (together, one bank) and
        record their control noise ``RMS(u - u_clean)`` [N m]. Default: for every actuator
        with noise, as :func:`run_scenario` does.

    Returns
    -------
    dict of str -> RunRecord
        Per actuator name, in actuator order: ``scenario_record(case.scenario, case.variant,
        ...)`` labelled :func:`actuator_label` (``hip/model_eso``). Its columns and estimates
        equal ``run_scenario(case.scenario, case.variant)``'s to 1e-12; ``wall_time`` is the
        whole K-actuator run's [s].

    """
    check_run_size(multi.duration, multi.rate)       # before the plants' arrays exist
    cases = list(multi.actuators)
    records = _run_records([(c.scenario, c.variant) for c in cases], multi.steps,
                           clean_twin=clean_twin)
    for case, record in zip(cases, records):
        record.label = actuator_label(case.name, case.variant)
    return {case.name: record for case, record in zip(cases, records)}
