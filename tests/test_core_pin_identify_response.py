"""
Core (no ROS): identify's plain-recursion simulation and the K-actuator runner's edges pinned.

Written against the mutation run's survivors (docs/testing.md) in functions unchanged since
9740f83. ``simulate_angles`` of an undamped, unloaded plant (a double eigenvalue at 0, whose
eigenvectors are defective, so the modal form is refused and the plain recursion runs) against
scipy's own ZOH discretisation and ``dlsim``. ``run_multi_closed_loop``: its refusals (counts,
periods, the run size: a ValueError/InputError whose message names what is wrong), a run
whose only plant has diverged before the first step (NaN rows, still a record).
``run_multi_scenario``: its wall time and its noise-free twin (the same actuators with no
noise at all). ``run_scenario``'s seed draws the noise.
"""
import time

import numpy as np
import pytest
from scipy import signal
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.identify import simulate_angles
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.multi import multi_scenario_from_dict
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_multi_closed_loop, run_multi_scenario, run_scenario
from sea_adrc_ros.core.scenario import MAX_STEPS, scenario_from_dict

# undamped, no load spring: eigenvalues 0, 0 (a Jordan block: defective) and +-j sqrt(3)
FREE = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.0, C_L=0.0, K_L=0.0, k=3.0, N=2.0)


# -- simulate_angles on the plain recursion -------------------------------------------------
def test_simulate_angles_of_a_defective_plant_against_dlsim():
    dt = 0.01
    m = state_space(FREE)
    assert np.linalg.cond(np.linalg.eig(m.A)[1]) > 1e10      # the modal form is refused
    Phi, Gamma, C, D, _ = signal.cont2discrete((m.A, m.B_u, m.C, np.zeros((2, 1))), dt,
                                               method='zoh')
    t = np.arange(300) * dt
    torque = 0.2 + np.sin(5.0 * t) * np.cos(1.3 * t)          # no zero sample in a row
    x0 = np.array([0.1, -0.2, 0.5, 0.3])
    _, expected, _ = signal.dlsim((Phi, Gamma, C, D, dt), torque, x0=x0)
    y = simulate_angles(FREE, dt, torque, x0)
    assert y.shape == (300, 2) and np.all(np.isfinite(y))
    np.testing.assert_allclose(y, expected, rtol=1e-10, atol=1e-12)
    # and from rest: the rigid-body drift of a mean torque grows like t^2 (0.2 N m)
    _, rest, _ = signal.dlsim((Phi, Gamma, C, D, dt), torque)
    np.testing.assert_allclose(simulate_angles(FREE, dt, torque), rest, rtol=1e-10,
                               atol=1e-12)


# -- run_multi_closed_loop ------------------------------------------------------------------
def _scenario():
    return scenario_from_dict({'name': 'pin', 'mode': 'force', 'duration': 0.01,
                               'setpoint': 0.5})


def _pair(dt_factor=1.0, x0=None):
    sc = _scenario()
    controller = SeaController(sc.controller_config(sc.controllers[0]))
    plant = SeaPlant(sc.plant, controller.dt * dt_factor, x0=x0)
    return plant, controller


def test_run_multi_closed_loop_refuses_counts_that_differ_or_are_zero():
    (p1, c1), (p2, _) = _pair(), _pair()
    with pytest.raises(ValueError, match=r'need as many plants, controllers and setpoints '
                                         r'\(at least one\), got 2, 1 and 2'):
        run_multi_closed_loop([p1, p2], [c1], [0.5, 0.5], 3)
    with pytest.raises(ValueError, match=r'\(at least one\), got 0, 0 and 0'):
        run_multi_closed_loop([], [], [], 3)


def test_run_multi_closed_loop_refuses_plants_of_different_periods():
    (p1, c1), (p2, c2) = _pair(), _pair(dt_factor=2.0)
    with pytest.raises(ValueError, match='^the plants of one run must share one period dt$'):
        run_multi_closed_loop([p1, p2], [c1, c2], [0.5, 0.5], 3)


def test_run_multi_closed_loop_refuses_too_many_steps_before_allocating():
    # 2e13 steps at the controller's 1 kHz: 2e10 s, refused by its duration and rate
    plant, controller = _pair()
    assert plant.dt == 1e-3
    steps = 2 * 10 ** 13
    assert steps > MAX_STEPS
    with pytest.raises(InputError, match=r'^2e\+10 s at 1000 Hz is 2e\+13 steps, more than'):
        run_multi_closed_loop([plant], [controller], [0.5], steps)


def test_run_multi_closed_loop_whose_only_plant_diverged_returns_nan_rows():
    # a state beyond 1e9 counts as diverged at the first step: nothing is run, NaN recorded
    plant, controller = _pair(x0=[2e9, 0.0, 0.0, 0.0])
    runs = run_multi_closed_loop([plant], [controller], [0.5], 4)
    assert isinstance(runs, list) and len(runs) == 1
    columns, estimates = runs[0]
    assert columns['tau_m'].shape == (4,) and np.all(np.isnan(columns['tau_m']))
    assert np.all(np.isnan(columns['t'])) and np.all(np.isnan(estimates))
    assert estimates.shape == (4, len(controller.estimate_names))


# -- run_multi_scenario ---------------------------------------------------------------------
def _multi(noise):
    return multi_scenario_from_dict({
        'name': 'pin_multi', 'duration': 0.2, 'rate': 1000.0, 'actuators': [
            {'name': 'a', 'mode': 'force', 'variant': 'model_eso', 'noise_std_deg': noise,
             'seed': 7, 'setpoint': {'type': 'step', 'time': 0.05, 'final': 0.5}}]})


def test_run_multi_scenario_wall_time_is_the_runs_own():
    before = time.perf_counter()
    record = run_multi_scenario(_multi([0.0, 0.0]))['a']
    elapsed = time.perf_counter() - before
    assert isinstance(record.wall_time, float)
    assert 0.0 < record.wall_time <= elapsed


def test_run_multi_scenario_clean_twin_has_no_noise_at_all():
    # load-encoder noise only: the twin is the same actuator with noise (0, 0), not
    # (anything, 0); its torque is that of a run of the noise-free actuator
    record = run_multi_scenario(_multi([0.0, 0.3]))['a']
    quiet = run_multi_scenario(_multi([0.0, 0.0]), clean_twin=False)['a']
    assert quiet.clean_torque is None
    assert record.clean_torque is not None
    np.testing.assert_array_equal(record.clean_torque, quiet.columns['tau_m'])
    assert np.max(np.abs(record.columns['tau_m'] - quiet.columns['tau_m'])) > 1e-6


# -- run_scenario's seed --------------------------------------------------------------------
def test_run_scenario_seed_draws_the_noise():
    sc = scenario_from_dict({'name': 'pin_seed', 'mode': 'force', 'duration': 0.05,
                             'noise_std_deg': [0.2, 0.2],
                             'setpoint': {'type': 'step', 'time': 0.01, 'final': 0.5}})
    variant = sc.controllers[0]

    def noise(seed):
        columns = run_scenario(sc, variant, seed=seed).columns
        return columns['theta_l_meas'] - columns['theta_l']

    first, again, other = noise(5), noise(5), noise(6)
    assert np.std(first) > 0
    np.testing.assert_array_equal(first, again)               # the same seed, the same noise
    assert not np.allclose(first, other)
