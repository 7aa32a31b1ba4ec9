"""Core (no ROS): open_loop, torque_excitation and the plant's friction and delay (issue 10)."""
import math

import numpy as np
import pytest
from scipy.linalg import expm
from sea_adrc_ros.core.config import ControllerConfig, excitation_profile
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import profile_from_spec
from sea_adrc_ros.core.scenario import scenario_from_dict

SINE = '{type: sine, amplitude: 0.02, frequency: 60.0}'


@pytest.mark.parametrize('mode', ['force', 'position'])
def test_open_loop_sends_the_setpoint_through_the_limits_and_ramps(mode):
    config = ControllerConfig.default(mode, variant='open_loop', torque_limit=0.5,
                                      torque_rate_limit=100.0)
    controller = SeaController(config)
    assert controller.estimate_names == ()
    assert controller.step((3.0, -1.0), 0.05) == pytest.approx(0.05)   # angles ignored
    assert controller.step((0.0, 0.0), 2.0) == pytest.approx(0.15)     # rate: 0.1 per step
    for _ in range(20):
        u = controller.step((0.0, 0.0), 2.0)
    assert u == 0.5 and controller.saturated                          # torque limit
    controller.disengage(ramp_time=0.002)
    assert [controller.step((0.0, 0.0), 0.3) for _ in range(3)][-1] == 0.0


def test_torque_excitation_is_added_to_any_controllers_torque_on_steps_times_dt():
    profile = profile_from_spec({'type': 'sine', 'amplitude': 0.02, 'frequency': 60.0})
    for mode, variant in (('force', 'model_eso'), ('force', 'tdc'), ('position', 'gpio'),
                          ('force', 'open_loop')):
        plain = SeaController(ControllerConfig.default(mode, variant=variant))
        excited = SeaController(ControllerConfig.default(mode, variant=variant,
                                                         torque_excitation=SINE))
        rng = np.random.default_rng(1)
        for k in range(50):
            y, r, applied = rng.normal(0, 0.01, 2), 0.01, float(rng.normal(0, 0.1))
            difference = excited.step(y, r, applied=applied) - plain.step(y, r, applied=applied)
            assert difference == pytest.approx(profile.value(k * 1e-3), abs=1e-12), variant
        assert not excited.batchable and plain.batchable


def test_a_bad_torque_excitation_is_refused_by_name():
    with pytest.raises(DesignError, match='torque_excitation'):
        ControllerConfig.default('force', torque_excitation='{type: warble}').validate()
    with pytest.raises(DesignError, match='torque_excitation'):
        SeaController(ControllerConfig.default('force', torque_excitation='[unclosed'))


def test_scenarios_take_open_loop_a_yaml_excitation_and_the_plant_options():
    scenario = scenario_from_dict({
        'name': 'x', 'mode': 'position', 'duration': 1.0, 'controllers': ['open_loop', 'gpio'],
        'controller': {'torque_excitation': {'type': 'prbs', 'amplitude': 0.01,
                                             'clock_period': 0.005, 'order': 7}},
        'plant_coulomb_friction': 1e-3, 'plant_command_delay': 3e-4})
    config = scenario.controller_config('gpio')
    assert SeaController(config).excitation.amplitude == 0.01
    options = scenario.plant_options()
    assert options['coulomb_friction'] == 1e-3 and options['command_delay'] == 3e-4
    SeaPlant(scenario.plant, 1e-3, **options).step(0.1)


def _expm_oracle(params, x, segments):
    """Advance ``x`` through ``[(duration, torque)]`` with one matrix exponential each."""
    m = state_space(params)
    for h, u in segments:
        block = np.zeros((5, 5))
        block[:4, :4], block[:4, 4] = m.A, m.B_u[:, 0]
        M = expm(block * h)
        x = M[:4, :4] @ x + M[:4, 4] * u
    return x


def test_a_command_delay_shifts_the_torque_exactly_also_by_a_fraction_of_a_period():
    p, dt = SeaParameters(), 1e-3
    torques = [0.1, -0.05, 0.2, 0.0, 0.07]
    whole = SeaPlant(p, dt, command_delay=2 * dt)
    plain = SeaPlant(p, dt)
    for u in torques:
        whole.step(u)
    for u in [0.0, 0.0] + torques[:3]:
        plain.step(u)
    assert np.allclose(whole.x, plain.x, rtol=1e-12, atol=1e-15)
    fraction = SeaPlant(p, dt, command_delay=0.3e-3)
    x = np.zeros(4)
    previous = 0.0
    for u in torques:
        fraction.step(u)
        x = _expm_oracle(p, x, [(0.3e-3, previous), (0.7e-3, u)])
        previous = u
    assert np.allclose(fraction.x, x, rtol=1e-10, atol=1e-15)


def test_coulomb_friction_holds_a_weak_torque_and_brakes_a_strong_one():
    p, dt = SeaParameters(K_L=0.16), 1e-3
    stuck = SeaPlant(p, dt, coulomb_friction=0.01)
    for _ in range(200):
        stuck.step(0.005)                    # below the friction: the motor never moves
    assert abs(stuck.x[2]) < 1e-12 and abs(stuck.x[0]) < 1e-12
    free, braked = SeaPlant(p, dt), SeaPlant(p, dt, coulomb_friction=0.01)
    for _ in range(50):
        free.step(0.05)
        braked.step(0.05)
    # while moving forward, friction acts as -0.01 N m: the motor sees 0.04 N m
    ref = SeaPlant(p, dt)
    for _ in range(50):
        ref.step(0.04)
    assert braked.x[2] > 0 and braked.x == pytest.approx(ref.x, rel=0.02)
    assert braked.x[2] < free.x[2]


@pytest.mark.parametrize('name', ['coulomb_friction', 'command_delay'])
def test_plant_options_must_be_finite_and_non_negative(name):
    for bad in (-1.0, math.inf, True):
        with pytest.raises(ValueError, match=name):
            SeaPlant(SeaParameters(), 1e-3, **{name: bad})


@pytest.mark.parametrize('spec', [None, '', '  ', 'none', ' None '])
def test_no_torque_excitation_is_none(spec):
    assert excitation_profile(spec) is None
