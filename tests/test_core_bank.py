"""
The batched core (issue 12 item 6): K controllers stepped as one computation per group.

The oracle is K independent :class:`SeaController` s stepped one by one on the same inputs,
each in its own closed loop with its own plant: the bank must give the same torques (to
1e-12 N m) through engages, stops, limits, rate limits and a variant swap, whatever the mix
of modes and variants.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.bank import ControllerBank
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.settings import VARIANTS

MIX = [(mode, variant) for mode in ('force', 'position') for variant in VARIANTS[mode]]


def _config(mode, variant, k):
    """Return a different configuration per actuator (limits and rate limits vary)."""
    changes = {'variant': variant}
    if k % 3 == 1:
        changes['torque_limit'] = 0.3
    if k % 3 == 2:
        changes['torque_rate_limit'] = 50.0
    return ControllerConfig.default(mode, **changes)


def _plant(config, k):
    params = SeaParameters.from_mapping({'I_L': SeaParameters().I_L * (1.0 + 0.2 * k)})
    load = {'type': 'sine', 'amplitude': 0.5 + 0.1 * k, 'frequency': 3.0}
    return SeaPlant(params, config.dt, load_torque=load)


def _setpoint(mode, t):
    return (0.5 if mode == 'force' else 0.3) * (t >= 0.05) + 0.1 * math.sin(5.0 * t)


def test_the_bank_steps_every_variant_like_its_own_controller():
    configs = [_config(mode, variant, k) for k, (mode, variant) in enumerate(MIX)]
    modes = [c.mode for c in configs]
    alone = [make_controller(c) for c in configs]
    banked = [make_controller(c) for c in configs]
    bank = ControllerBank(banked)
    assert len({c.linear.A_z.shape for c in banked}) >= 2     # mixed state sizes
    plants_alone = [_plant(c, k) for k, c in enumerate(configs)]
    plants_bank = [_plant(c, k) for k, c in enumerate(configs)]
    worst = 0.0
    for step in range(1500):
        t = step * configs[0].dt
        if step == 300:                             # a soft engage of some actuators
            for k in (0, 3, 6):
                for c, p in ((alone[k], plants_alone[k]), (banked[k], plants_bank[k])):
                    c.engage(p.measure(), ramp_time=0.05, setpoint=_setpoint(modes[k], t))
        if step == 700:                             # a stop ramp of others
            for k in (1, 5):
                alone[k].disengage(0.03)
                banked[k].disengage(0.03)
        setpoints = [_setpoint(m, t) for m in modes]
        expected = np.array([c.step(p.measure(), r) for c, p, r in
                             zip(alone, plants_alone, setpoints)])
        got = bank.step([p.measure() for p in plants_bank], setpoints)
        worst = max(worst, float(np.max(np.abs(got - expected))))
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=f'{step}')
        np.testing.assert_array_equal(bank.saturated, [c.saturated for c in alone])
        for p, tau in zip(plants_alone, expected):
            p.step(tau)
        for p, tau in zip(plants_bank, got):
            p.step(tau)
    for k in range(len(MIX)):                       # estimates come from the same numbers
        np.testing.assert_allclose(bank.estimates(k), alone[k].estimates(), rtol=1e-9,
                                   atol=1e-12)
    assert banked[1].engaged is False and alone[1].engaged is False
    assert worst < 1e-12


def _run_against_alone(configs, steps, at_step=None):
    """Step a bank and the same controllers alone, each in its own closed loop; compare."""
    alone = [make_controller(c) for c in configs]
    bank = ControllerBank([make_controller(c) for c in configs])
    plants = [[_plant(c, k) for k, c in enumerate(configs)] for _ in range(2)]
    for step in range(steps):
        if at_step is not None:
            at_step(step, alone, bank)
        setpoints = [_setpoint(c.mode, step * configs[0].dt) for c in configs]
        expected = np.array([c.step(p.measure(), r)
                             for c, p, r in zip(alone, plants[0], setpoints)])
        got = bank.step([p.measure() for p in plants[1]], setpoints)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=f'{step}')
        for group, taus in zip(plants, (expected, got)):
            for p, tau in zip(group, taus):
                p.step(tau)
    return expected


def test_a_variant_swap_in_the_bank_is_the_controllers_own_swap():
    configs = [ControllerConfig.default('position', variant='model_eso'),
               ControllerConfig.default('force', variant='ladrc'),
               ControllerConfig.default('position', variant='eladrc')]

    def swap(step, alone, bank):
        if step == 250:                             # model_eso -> eladrc on actuator 0
            new_alone = make_controller(configs[0].replace(variant='eladrc'))
            new_alone.transfer_state_from(alone[0])
            alone[0] = new_alone
            bank.replace(0, make_controller(configs[0].replace(variant='eladrc')))
    _run_against_alone(configs, 600, swap)


def test_bad_input_changes_nothing():
    bank = ControllerBank([make_controller(), make_controller(variant='model_eso')])
    before = [c.state.copy() for c in bank.controllers]
    with pytest.raises(ValueError, match='finite'):
        bank.step([[0.0, math.nan], [0.0, 0.0]], [0.0, 0.0])
    with pytest.raises(ValueError, match=r'\(2, 2\)'):
        bank.step([[0.0, 0.0]], [0.0])
    for c, state in zip(bank.controllers, before):
        np.testing.assert_array_equal(c.state, state)
    with pytest.raises(ValueError, match='at least one'):
        ControllerBank([])


def test_an_immediate_stop_of_one_controller_zeroes_only_its_torque_in_the_bank():
    """disengage(0) leaves no ramp in progress, only a scale of 0: the bank must see it."""
    controllers = [make_controller(ControllerConfig.default('force', variant='model_eso'))
                   for _ in range(3)]
    bank = ControllerBank(controllers)
    y, r = np.zeros((3, 2)), np.array([0.5, 0.5, 0.5])
    for _ in range(5):
        bank.step(y, r)
    controllers[1].disengage(0.0)
    for _ in range(5):
        torques = bank.step(y, r)
        assert torques[1] == 0.0 and torques[0] != 0.0 and torques[2] != 0.0
        assert controllers[1].last_torque == 0.0
    assert not controllers[1].engaged
    controllers[1].engage((0.0, 0.0), ramp_time=0.0, setpoint=0.5)
    assert bank.step(y, r)[1] != 0.0


def test_a_refused_input_leaves_the_last_measurement_a_swap_starts_from():
    """
    Keep the inputs a bumpless swap starts from when a step is refused.

    A swap matches the torque from the last step's inputs: a refused step (NaN) must not
    have written its measurement into them.
    """
    y, r = np.array([[0.01, 0.02], [0.0, 0.03]]), np.array([0.2, 0.1])
    torques = []
    for refuse in (False, True):
        bank = ControllerBank([make_controller(ControllerConfig.default('position', variant=v))
                               for v in ('model_eso', 'gpio')])
        for _ in range(50):
            bank.step(y, r)
        if refuse:
            with pytest.raises(ValueError, match='finite'):
                bank.step(np.array([[math.nan, 0.0], [math.inf, 0.0]]), r)
        eladrc = ControllerConfig.default('position', variant='eladrc')
        bank.replace(0, make_controller(eladrc))
        torques.append(bank.step(y, r))
    np.testing.assert_array_equal(torques[0], torques[1])
    assert np.all(np.isfinite(torques[1]))


def test_a_controller_with_torque_excitation_is_stepped_on_its_own_every_period():
    excitation = {'type': 'sine', 'amplitude': 0.05, 'frequency': 7.0}
    configs = [ControllerConfig.default('force', variant='model_eso',
                                        torque_excitation=excitation),
               ControllerConfig.default('position', variant='gpio')]
    last = _run_against_alone(configs, 300)
    assert np.all(last != 0.0)
