"""Offline closed-loop runner: plant + controller stepped in lockstep, no ROS."""
from dataclasses import dataclass, field
import time
from typing import Dict

import numpy as np

from .controllers import SeaController
from .metrics import compute_metrics, step_time
from .plant import SeaPlant
from .profiles import profile_from_spec
from .scenario import Scenario

__all__ = ['RunResult', 'run_scenario', 'run_closed_loop', 'CSV_COLUMNS']

CSV_COLUMNS = ('t', 'theta_m', 'theta_l', 'tau_m', 'setpoint', 'tau_spring', 'tau_load',
               'theta_m_meas', 'theta_l_meas', 'omega_m', 'omega_l', 'f1_true', 'f2_true')
"""Per-step columns: time [s]; true angles [rad]; applied torque [N m]; setpoint; spring and
external load torques [N m]; measured angles [rad]; true velocities [rad/s]; true
disturbances as accelerations [rad/s^2]."""


@dataclass
class RunResult:
    """One closed-loop run: per-step arrays (``columns``), estimates, metrics."""

    scenario: str
    controller: str
    mode: str
    columns: Dict[str, np.ndarray]
    estimate_names: tuple
    estimates: np.ndarray
    metrics: dict = field(default_factory=dict)
    wall_time: float = 0.0

    @property
    def output(self):
        """Return the controlled quantity: spring torque (force) or load angle (position)."""
        return self.columns['tau_spring'] if self.mode == 'force' else self.columns['theta_l']

    def estimate(self, name):
        """One estimate's time series."""
        return self.estimates[:, self.estimate_names.index(name)]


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

    """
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


def run_scenario(scenario: Scenario, variant: str, rate=None, seed=None) -> RunResult:
    """Run one controller of ``scenario`` offline and compute its metrics."""
    if rate is not None:
        scenario = scenario.with_rate(rate)
    config = scenario.controller_config(variant)
    controller = SeaController(config)
    plant = SeaPlant(scenario.plant, config.dt, load_torque=scenario.load_torque,
                     motor_torque=scenario.motor_torque, noise_std_deg=scenario.noise_std_deg,
                     seed=scenario.seed if seed is None else seed, x0=scenario.initial_state)
    start = time.perf_counter()
    columns, estimates = run_closed_loop(plant, controller, scenario.setpoint, scenario.steps)
    wall = time.perf_counter() - start
    result = RunResult(scenario.name, variant, scenario.mode, columns,
                       controller.estimate_names, estimates, wall_time=wall)
    result.metrics = metrics_of(result, scenario)
    return result


def metrics_of(result: RunResult, scenario: Scenario) -> dict:
    """Metrics of a run, the overshoot/settling window ending at the next disturbance."""
    c = result.columns
    t_step = step_time(c['setpoint'][np.isfinite(c['setpoint'])], c['t'][np.isfinite(c['t'])])
    events = sorted(set(profile_from_spec(scenario.load_torque).breakpoints())
                    | set(profile_from_spec(scenario.motor_torque).breakpoints()))
    window_end = next((e for e in events if t_step is not None and e > t_step), None)
    return compute_metrics(c['t'], result.output, c['setpoint'], c['tau_m'],
                           window_end=window_end, disturbance_time=window_end)
