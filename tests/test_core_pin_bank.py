"""
Core (no ROS): :class:`ControllerBank` pinned against K independent controllers.

Written against the mutation run's survivors (docs/testing.md) in ``core/bank.py`` and
``TorqueRamp.copy_from`` (``core/engage.py``). The oracle of every closed-loop test is the
same configurations as K lone :class:`SeaController` s, each stepped with
:meth:`SeaController.step` in its own plant: the bank must return the same torques, and its
:attr:`saturated` and :attr:`unsaturated_torque` must be the lone controllers' flags and
torques. The cases here are the ones the batched path treats specially: only excitation
controllers (never batchable), a swap in a bank of one, every actuator stopped, a ramp
copied into a banked controller, a bank of ``open_loop`` controllers (no states at all),
and the input types and error messages of :meth:`ControllerBank.step`.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.bank import ControllerBank
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.engage import TorqueRamp
from sea_adrc_ros.core.plant import SeaPlant

EXCITATION = {'type': 'sine', 'amplitude': 0.2, 'frequency': 7.0}


def _setpoint(mode, t):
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
        r = [_setpoint(c.mode, step * c.dt) for c in configs]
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


def test_copy_from_counts_one_change():
    # TorqueRamp.changes counts the ramps started or copied (the bank watches it): a copy is
    # exactly one more, and it takes the other's scale, activity and remaining periods
    other, ramp = TorqueRamp(), TorqueRamp()
    other.start(1.0, 0.0, 5)
    other.advance()
    before = TorqueRamp.changes
    assert before >= 1
    ramp.copy_from(other)
    assert TorqueRamp.changes == before + 1
    assert ramp.scale == pytest.approx(0.8, abs=1e-15) and ramp.active is True
    assert ramp.remaining == 4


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
