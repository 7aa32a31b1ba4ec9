"""
Core (no ROS): the offline runner's refusals, its diverged runs and what a run records.

A run larger than ``MAX_STEPS`` is refused before it allocates, its memory written in binary
units (1 KiB = 1024 B, three significant digits, by hand); ``closed_loop`` refuses
counts that differ and plants of different periods, and a plant diverged before the first step
still gives a record of NaN rows; ``run_multi_scenario``'s wall time and its noise-free twin
(the same actuators with no noise at all); ``run_scenario``'s seed draws the noise, and its
record carries the run's configuration.
"""
import re
import time

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller, SeaController
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import closed_loop, run_closed_loop, run_multi_scenario, run_scenario
from sea_adrc_ros.core.scenario import (_size_text, check_run_size, MAX_STEPS,
                                        multi_scenario_from_dict, scenario_from_dict)


# -- the size of a refused run, in binary units ---------------------------------------------------
KIB = 1024
"""One binary kilobyte, by hand (the unit step of every size)."""


@pytest.mark.parametrize('n_bytes, text', [
    (0, '0 B'),
    (512, '512 B'),
    # the last size in bytes (three significant digits: 1023 is written 1.02e+03)
    (1023, '1.02e+03 B'),
    # exactly 1024 of a unit is 1 of the next one (not 1.02e+03 of the smaller)
    (KIB, '1 KiB'),
    (3 * KIB // 2, '1.5 KiB'),
    (KIB ** 2, '1 MiB'),
    (5 * KIB ** 2 // 2, '2.5 MiB'),
    (KIB ** 3, '1 GiB'),
    (KIB ** 4, '1 TiB'),
    (KIB ** 5, '1 PiB'),
    # PiB is the largest unit: 1024 PiB stays in PiB (there is no EiB)
    (KIB ** 6, '1.02e+03 PiB'),
    (3 * KIB ** 6, '3.07e+03 PiB'),
])
def test_a_size_is_written_in_the_largest_binary_unit_below_1024(n_bytes, text):
    """Pin each unit's spelling (B, KiB, MiB, GiB, TiB, PiB) and the boundary at 1024."""
    assert _size_text(n_bytes) == text


def test_a_refused_run_beyond_1024_pib_stays_in_pib():
    """The public path: 1e16 steps x 288 B = 2.88e18 B = 2557.95 PiB (2.88e18 / 2**50)."""
    with pytest.raises(InputError) as error:
        check_run_size(1e12, 1e4)
    assert str(error.value) == (
        '1e+12 s at 10000 Hz is 1e+16 steps, more than the limit of 1e+07 steps per run (it '
        'would need about 2.56e+03 PiB of memory); lower the rate or the duration')


# -- run_closed_loop and closed_loop: what they refuse, a diverged plant ----------------
def test_a_closed_loop_run_over_the_step_limit_is_refused_before_it_allocates():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    plant = SeaPlant(SeaParameters(), controller.dt)
    expected = ('20000 s at 1000 Hz is 2e+07 steps, more than the limit of 1e+07 steps per '
                'run (it would need about 5.36 GiB of memory); lower the rate or the duration')
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        run_closed_loop(plant, controller, 0.0, 2 * MAX_STEPS)


# -- closed_loop ------------------------------------------------------------------
def _scenario():
    return scenario_from_dict({'name': 'pin', 'mode': 'force', 'duration': 0.01,
                               'setpoint': 0.5})


def _pair(dt_factor=1.0, x0=None):
    sc = _scenario()
    controller = SeaController(sc.controller_config(sc.controllers[0]))
    plant = SeaPlant(sc.plant, controller.dt * dt_factor, x0=x0)
    return plant, controller


def test_closed_loop_refuses_counts_that_differ_or_are_zero():
    (p1, c1), (p2, _) = _pair(), _pair()
    with pytest.raises(ValueError, match=r'need as many plants, controllers and setpoints '
                                         r'\(at least one\), got 2, 1 and 2'):
        closed_loop([p1, p2], [c1], [0.5, 0.5], 3)
    with pytest.raises(ValueError, match=r'\(at least one\), got 0, 0 and 0'):
        closed_loop([], [], [], 3)


def test_closed_loop_refuses_plants_of_different_periods():
    (p1, c1), (p2, c2) = _pair(), _pair(dt_factor=2.0)
    with pytest.raises(ValueError, match='^the plants of one run must share one period dt$'):
        closed_loop([p1, p2], [c1, c2], [0.5, 0.5], 3)


def test_closed_loop_refuses_too_many_steps_before_allocating():
    # 2e13 steps at the controller's 1 kHz: 2e10 s, refused by its duration and rate
    plant, controller = _pair()
    assert plant.dt == 1e-3
    steps = 2 * 10 ** 13
    assert steps > MAX_STEPS
    with pytest.raises(InputError, match=r'^2e\+10 s at 1000 Hz is 2e\+13 steps, more than'):
        closed_loop([plant], [controller], [0.5], steps)


def test_closed_loop_whose_only_plant_diverged_returns_nan_rows():
    # a state beyond 1e9 counts as diverged at the first step: nothing is run, NaN recorded
    plant, controller = _pair(x0=[2e9, 0.0, 0.0, 0.0])
    runs = closed_loop([plant], [controller], [0.5], 4)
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


# -- the record of a scenario run -----------------------------------------------------------------
def test_scenario_record_carries_the_run_configuration():
    from sea_adrc_ros.core.runner import run_scenario
    from sea_adrc_ros.core.scenario import scenario_from_dict
    sc = scenario_from_dict({'name': 'rec', 'mode': 'force', 'duration': 0.02,
                             'controllers': ['ladrc'], 'controller_model': {'I_L': 0.03},
                             'load_torque': {'type': 'step', 'time': 0.01, 'final': 0.1},
                             'motor_torque': {'type': 'step', 'time': 0.015, 'final': 1e-4}})
    record = run_scenario(sc, 'ladrc', rate=500.0)
    assert (record.label, record.variant, record.mode, record.scenario) == ('ladrc', 'ladrc',
                                                                            'force', 'rec')
    assert record.rate == 500.0 and record.model.I_L == 0.03
    assert record.source == 'offline' and record.has_truth is True
    assert record.estimate_names == ('theta_m', 'omega_m', 'f')
    assert record.estimates.shape == (10, 3) and np.all(np.isfinite(record.estimates))
    assert tuple(record.events) == (0.01, 0.015)             # load and motor events
    assert record.configuration['controller'].rate == 500.0
    assert record.configuration['controller'].variant == 'ladrc'
    assert record.configuration['plant'] == sc.plant
    assert sc.disturbance_events() == (0.01, 0.015)
