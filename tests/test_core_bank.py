"""
The batched core (issue 12 item 6): K controllers stepped as one computation per group.

The oracle is K independent :class:`SeaController` s stepped one by one on the same inputs,
each in its own closed loop with its own plant: the bank must give the same torques (to
1e-12 N m) through engages, stops, limits, rate limits and a variant swap, whatever the mix
of modes and variants.
"""
import math
import re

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


# -- the cases the batched step treats specially, against K lone controllers ----------------------
# The oracle of every test below: the same configurations as K lone SeaControllers, each stepped
# with SeaController.step in its own plant; the bank must return their torques, and its saturated
# and unsaturated_torque must be their flags and torques. The cases: only excitation controllers
# (never batchable), a swap in a bank of one, every actuator stopped, a ramp copied into a banked
# controller, a bank of open_loop controllers (no states at all), the input types and the
# messages of ControllerBank.step.
EXCITATION = {'type': 'sine', 'amplitude': 0.2, 'frequency': 7.0}


def _lockstep_setpoint(mode, t):
    return (0.5 if mode == 'force' else 0.3) * (t >= 0.02) + 0.1 * math.sin(5.0 * t)


def _lockstep(configs, steps, at_step=None, inputs=None):
    """
    Step a bank and the same configurations alone, each in its own plant; compare them.

    ``at_step(step, alone, bank)`` may change either side before a step; ``inputs(step, y,
    r)`` may change the types of the bank's inputs (same values). Returns the bank's torques
    and saturation flags of every step.
    """
    alone = [make_controller(c) for c in configs]
    bank = ControllerBank([make_controller(c) for c in configs])
    plants = [[SeaPlant(c.model, c.dt, load_torque={'type': 'sine', 'amplitude': 0.4,
                                                    'frequency': 3.0})
               for c in configs] for _ in range(2)]
    torques, flags = [], []
    for step in range(steps):
        if at_step is not None:
            at_step(step, alone, bank)
        r = [_lockstep_setpoint(c.mode, step * c.dt) for c in configs]
        expected = np.array([c.step(p.measure(), s) for c, p, s in zip(alone, plants[0], r)])
        y = [p.measure() for p in plants[1]]
        if inputs is not None:
            y, r = inputs(step, y, r)
        got = bank.step(y, r)
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-12, err_msg=f'{step}')
        np.testing.assert_array_equal(bank.saturated, [c.saturated for c in alone],
                                      err_msg=f'{step}')
        np.testing.assert_allclose(bank.unsaturated_torque,
                                   [c.unsaturated_torque for c in alone],
                                   rtol=1e-12, atol=1e-12, err_msg=f'{step}')
        torques.append(got.copy())
        flags.append(bank.saturated.copy())
        for group, taus in zip(plants, (expected, got)):
            for p, tau in zip(group, taus):
                p.step(tau)
    return np.array(torques), np.array(flags)


# -- controllers the batched step cannot take --------------------------------------------------
def test_a_bank_of_excitation_controllers_only_adds_the_excitation_every_period():
    # a torque_excitation makes a controller unbatchable: with no batchable controller at
    # all the bank must still step each on its own, every period (not only the first), and
    # report each one's flags and unsaturated torque; the torque limit 0.25 N m of the first
    # is reached by setpoint + excitation, so its saturation flag is True on some steps
    configs = [ControllerConfig.default('force', variant='model_eso', torque_limit=0.25,
                                        torque_excitation=EXCITATION),
               ControllerConfig.default('force', variant='ladrc',
                                        torque_excitation=EXCITATION)]
    torques, flags = _lockstep(configs, 120)
    assert flags[:, 0].any() and not flags[:, 0].all()
    assert np.all(np.abs(torques[:, 0]) <= 0.25)


def test_a_swap_in_a_bank_of_one_matches_the_torque_like_the_controller_alone():
    # after a variant swap the only controller has a torque match pending (not batchable):
    # the bank must take its own step once, as the lone controller's transfer does
    config = ControllerConfig.default('position', variant='model_eso')
    swapped = config.replace(variant='eladrc')

    def swap(step, alone, bank):
        if step == 60:
            new = make_controller(swapped)
            new.transfer_state_from(alone[0])
            assert not new.batchable                 # the case under test: a match pending
            alone[0] = new
            bank.replace(0, make_controller(swapped))
    _lockstep([config], 100, swap)


# -- the input types and the stopped actuators -------------------------------------------------
def test_lists_and_arrays_in_any_combination_give_the_same_torques():
    # lists of tuples (what the multi node passes), arrays, and one of each, alternating
    # step by step on one bank: each is converted or used as it is, never refused
    def mix(step, y, r):
        kind = step % 4
        y = np.array(y) if kind in (1, 3) else [tuple(m) for m in y]
        r = np.array(r) if kind in (2, 3) else list(r)
        return y, r
    configs = [ControllerConfig.default('force', variant='model_eso'),
               ControllerConfig.default('position', variant='gpio')]
    _lockstep(configs, 16, inputs=mix)


def test_every_actuator_stopped_gives_exactly_zero_torques():
    # both actuators stop, one at once and one over a ramp of 0.01 s: once every ramp is
    # idle at scale 0 (none at 1) the bank must still scale, and give exactly 0.0 as the
    # lone controllers do; before the stop the torques are not zero
    configs = [ControllerConfig.default('force', variant='model_eso'),
               ControllerConfig.default('force', variant='dob')]

    seen = []

    def stop(step, alone, bank):
        seen[:] = alone + bank.controllers
        if step == 30:
            for c in (alone[0], bank.controllers[0]):
                c.disengage(0.0)
            for c in (alone[1], bank.controllers[1]):
                c.disengage(0.01)
    torques, _ = _lockstep(configs, 80, stop)
    assert np.all(torques[25:30] != 0.0)
    assert np.all(torques[30:, 0] == 0.0)
    assert np.all(torques[41:] == 0.0)               # 10 periods of ramp at 1 kHz, then 0
    assert not any(c.engaged for c in seen)          # alone and banked: disengaged


def test_a_ramp_copied_into_a_banked_controller_is_seen_by_the_bank():
    # transfer_state_from between two controllers of the same design copies the ramp too:
    # a stopped controller's scale 0 taken over by actuator 0 must zero its torque at the
    # bank's next step (the bank looks at its ramps again because copy_from counts)
    config = ControllerConfig.default('force', variant='model_eso')
    stopped = [make_controller(config), make_controller(config)]
    for c in stopped:
        c.disengage(0.0)                             # before the bank's steps below

    def copy(step, alone, bank):
        if step == 20:
            alone[0].transfer_state_from(stopped[0])
            bank.controllers[0].transfer_state_from(stopped[1])
    torques, _ = _lockstep([config, config], 30, copy)
    assert np.all(torques[1:20] != 0.0)              # step 0: setpoint 0, torque 0
    assert np.all(torques[20:, 0] == 0.0) and np.all(torques[20:, 1] != 0.0)


def test_a_bank_of_open_loop_controllers_applies_the_setpoints():
    # open_loop has no observer or filter state and no estimate (n_z = n_e = 0): the bank's
    # state is the four input columns alone. The torque is the setpoint, limited by each
    # actuator's torque_limit (hand values), flagged where the limit acted
    bank = ControllerBank([
        make_controller(ControllerConfig.default('force', variant='open_loop')),
        make_controller(ControllerConfig.default('position', variant='open_loop')),
        make_controller(ControllerConfig.default('force', variant='open_loop',
                                                 torque_limit=0.3))])
    for r in ([0.3, -0.2, 0.5], [0.0, 0.1, -0.4]):
        torques = bank.step(np.zeros((3, 2)), r)
        np.testing.assert_array_equal(bank.unsaturated_torque, r)
        np.testing.assert_array_equal(torques, [r[0], r[1], math.copysign(0.3, r[2])])
        np.testing.assert_array_equal(bank.saturated, [False, False, True])
    np.testing.assert_array_equal(bank.last_torques, [0.0, 0.1, -0.3])


def test_the_saturation_flags_are_a_boolean_mask():
    # documented as ndarray of bool: usable as an index of the torques (a float array of
    # 0.0/1.0 is not a mask), before the first step and after a batched one
    bank = ControllerBank([make_controller(variant='open_loop'),
                           make_controller(variant='open_loop', torque_limit=0.1)])
    assert bank.saturated.dtype == np.bool_
    torques = bank.step(np.zeros((2, 2)), [0.05, 0.5])
    assert bank.saturated.dtype == np.bool_
    np.testing.assert_array_equal(torques[bank.saturated], [0.1])
    np.testing.assert_array_equal(torques[~bank.saturated], [0.05])


# -- the messages ------------------------------------------------------------------------------
def _two():
    return ControllerBank([make_controller(),
                           make_controller(ControllerConfig.default('position',
                                                                    variant='gpio'))])


SHAPE = 'need measurements (2, 2) and setpoints (2,), got {} and {}'


@pytest.mark.parametrize('y, r, shapes', [
    ([[0.0, 0.0]], [0.0], ('(1, 2)', '(1,)')),                    # both wrong
    (np.zeros((2, 2)), [0.0, 0.0, 0.0], ('(2, 2)', '(3,)')),       # setpoints alone wrong
    (np.zeros((2, 3)), np.zeros(2), ('(2, 3)', '(2,)')),           # measurements alone
    (np.zeros(4), np.zeros(2), ('(4,)', '(2,)')),                  # flat measurements
    ([['a', 'b']], ['x'], ('(1, 2)', '(1,)')),                     # not numbers either
    ([[0.0, 0.0], [0.0, 0.0]], ['x'], ('(2, 2)', '(1,)')),
])
def test_a_wrong_shape_is_refused_with_both_shapes_named(y, r, shapes):
    bank = _two()
    before = [c.state.copy() for c in bank.controllers]
    with pytest.raises(ValueError) as info:
        bank.step(y, r)
    assert str(info.value) == SHAPE.format(*shapes)
    for c, state in zip(bank.controllers, before):          # nothing was written
        np.testing.assert_array_equal(c.state, state)
    np.testing.assert_array_equal(bank.last_torques, [0.0, 0.0])


@pytest.mark.parametrize('y, r', [
    ([[math.nan, 0.0], [0.0, 0.0]], [0.0, 0.0]),
    ([[0.0, 0.0], [0.0, 0.0]], [0.0, -math.inf]),
    ([[None, 0.0], [0.0, 0.0]], [0.0, 0.0]),        # a missing value is NaN: refused alike
    ([[0.0, 0.0], [0.0, 0.0]], [None, 0.0]),
])
def test_a_non_finite_or_missing_input_is_refused_with_one_message(y, r):
    bank = _two()
    with pytest.raises(ValueError) as info:
        bank.step(y, r)
    assert str(info.value) == 'controller input must be finite'


def test_an_empty_bank_is_refused_by_name():
    with pytest.raises(ValueError) as info:
        ControllerBank([])
    assert str(info.value) == 'a ControllerBank needs at least one controller'


# -- a bank's storage and a reset inside it -------------------------------------------------------
def test_binding_storage_of_the_wrong_shapes_names_both():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    n_z, n_e = controller._n_z, controller._n_e
    expected = (f'storage must have shapes ({n_z + 4},) and ({n_e + n_z},), '
                'got (3,) and (2, 2)')
    with pytest.raises(ValueError, match=f'^{re.escape(expected)}$'):
        controller.bind_storage(np.zeros(3), np.zeros((2, 2)))


def test_a_controller_reset_inside_a_bank_keeps_stepping_with_the_bank():
    # reset() zeroes the state in place: a banked controller keeps the bank's storage, so
    # after it the bank's batched step equals a fresh controller next to the other one
    config = ControllerConfig.default('force', variant='model_eso')
    banked = [make_controller(config), make_controller(config)]
    alone = [make_controller(config), make_controller(config)]
    bank = ControllerBank(banked)
    pairs = [(0.02, 0.001), (-0.01, 0.003)]
    for k in range(5):
        bank.step(pairs, [0.1, 0.2])
        for c, y, r in zip(alone, pairs, (0.1, 0.2)):
            c.step(y, r)
    banked[0].reset()
    alone[0] = make_controller(config)
    for k in range(3):
        u = bank.step(pairs, [0.1, 0.2])
        expected = [c.step(y, r) for c, y, r in zip(alone, pairs, (0.1, 0.2))]
        np.testing.assert_allclose(u, expected, rtol=1e-12, atol=1e-15)
