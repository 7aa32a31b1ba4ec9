"""
Core (no ROS): what the mutation run's expensive end found unpinned outside identification.

The scenario reader's messages for a folder, an unreadable path and invalid YAML
(docs/errors.md: the message names the file and what is wrong), written out in full; a
transfer into every position variant at a static equilibrium; the controller's storage
message.
"""
import re

import numpy as np
import pytest
from sea_adrc_ros.core.bank import ControllerBank
from sea_adrc_ros.core.config import ControllerConfig, excitation_profile
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.engage import TorqueRamp
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import Multisine
from sea_adrc_ros.core.runner import run_closed_loop
from sea_adrc_ros.core.scenario import load_scenario, MAX_STEPS, read_scenario_yaml
from sea_adrc_ros.core.settings import CONTROLLER_SETTINGS, SettingError, VARIANTS


def test_reading_a_folder_as_a_scenario_names_it(tmp_path):
    expected = f'{tmp_path}: is a folder, not a scenario file'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(tmp_path)


def test_reading_below_a_file_names_the_path_and_the_reason(tmp_path):
    # a path through a regular file: NotADirectoryError, an OSError other than "not found"
    plain = tmp_path / 'plain.yaml'
    plain.write_text('a: 1\n')
    expected = f'{plain / "x.yaml"}: cannot read: Not a directory'
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        read_scenario_yaml(plain / 'x.yaml')


@pytest.mark.parametrize('text, where', [
    ('a: 1\n  b: 2\n', 'at line 2, column 4: mapping values are not allowed here'),
    ('a: 1\nb: [1, 2\n', "at line 3, column 1: expected ',' or ']', but got '<stream end>'"),
    ('a:\n\tb: 1\n', "at line 2, column 1: found character '\\t' that cannot start any token"
                     ' (YAML does not allow tabs for indentation)'),
])
def test_invalid_yaml_is_named_with_its_line_column_and_problem(tmp_path, text, where):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    with pytest.raises(InputError) as caught:
        read_scenario_yaml(path)
    assert str(caught.value) == f'{path}: not valid YAML {where}'


@pytest.mark.parametrize('variant', VARIANTS['position'])
def test_a_transfer_at_an_equilibrium_continues_with_the_holding_torque(variant):
    """
    A transfer from a settled model_eso into ``variant`` (torque not matched) holds the load.

    Position mode, the load at 0.5 rad without load torque: the spring carries the load
    spring, ``k (theta_M/N - theta_L) = K_L theta_L``, and the motor holds it with
    ``K_L theta_L / N`` (Table 1: 0.16 * 0.5 / 20 = 0.004 N m). Every estimate taken over
    from model_eso's physical state (the ELADRC total disturbance includes the held torque
    with coefficient 0) must give that torque again.
    """
    p = SeaParameters()
    theta_l = 0.5
    x = [p.N * theta_l * (p.k + p.K_L) / p.k, theta_l, 0.0, 0.0]
    holding = p.K_L * theta_l / p.N
    source = make_controller(ControllerConfig.default('position', variant='model_eso'))
    plant = SeaPlant(p, source.dt, x0=x)
    source.engage(plant.measure())
    for _ in range(2000):
        plant.step(source.step(plant.measure(), theta_l))
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    target = make_controller(ControllerConfig.default('position', variant=variant))
    target.transfer_state_from(source, match_torque=False)
    assert target.step(plant.measure(), theta_l) == pytest.approx(holding, rel=1e-9)


def test_binding_storage_of_the_wrong_shapes_names_both():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    n_z, n_e = controller._n_z, controller._n_e
    expected = (f'storage must have shapes ({n_z + 4},) and ({n_e + n_z},), '
                'got (3,) and (2, 2)')
    with pytest.raises(ValueError, match=f'^{re.escape(expected)}$'):
        controller.bind_storage(np.zeros(3), np.zeros((2, 2)))


MINIMAL = ('name: pinned\nmode: force\nduration: 0.01\nrate: 1000.0\n'
           'setpoint: {type: step, time: 0.0, initial: 0.0, final: 1.0}\n')


@pytest.mark.parametrize('extra, message', [
    ('controller: {eso_form: 3}', 'controller eso_form must be a string, got 3'),
    ('controller: {observer_bandwidth: fast}',
     "controller observer_bandwidth must be a number, got 'fast'"),
    ('noise_std_deg: [0.1, x]',
     'noise_std_deg must be a list of 2 finite numbers [motor, load] in deg, '
     "got [0.1, 'x']"),
    ('seed: 2147483648', 'scenario seed must be an integer in [0, 2147483648), '
                         'got 2147483648'),
    ('plant_coulomb_friction: -0.1', 'scenario plant_coulomb_friction must be a finite '
                                     'number >= 0 N m, got -0.1'),
    ('controller_model: {k: -1}', 'controller_model: SEA parameter k must be > 0, got -1'),
    ("seed: '-3'", "scenario seed must be an integer in [0, 2147483648), got '-3'"),
])
def test_a_scenario_value_of_the_wrong_kind_is_named(tmp_path, extra, message):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + extra + '\n')
    with pytest.raises(InputError) as caught:
        load_scenario(path)
    assert str(caught.value) == f'{path}: {message}'


def test_a_string_controller_setting_is_taken(tmp_path):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + 'controller: {eso_form: predictor}\n')
    assert load_scenario(path).controller['eso_form'] == 'predictor'


@pytest.mark.parametrize('name', ['coulomb_friction', 'command_delay'])
def test_a_negative_plant_friction_or_delay_is_named(name):
    expected = f'plant {name} must be a finite number >= 0, got -0.5'
    with pytest.raises(ValueError, match=f'^{re.escape(expected)}$'):
        SeaPlant(SeaParameters(), 1e-3, **{name: -0.5})


def test_a_closed_loop_run_over_the_step_limit_is_refused_before_it_allocates():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    plant = SeaPlant(SeaParameters(), controller.dt)
    expected = ('20000 s at 1000 Hz is 2e+07 steps, more than the limit of 1e+07 steps per '
                'run (it would need about 5.36 GiB of memory); lower the rate or the duration')
    with pytest.raises(InputError, match=f'^{re.escape(expected)}$'):
        run_closed_loop(plant, controller, 0.0, 2 * MAX_STEPS)


def test_a_seed_written_as_a_signed_string_is_taken(tmp_path):
    path = tmp_path / 'pinned.yaml'
    path.write_text(MINIMAL + "seed: ' +7 '\n")
    assert load_scenario(path).seed == 7


@pytest.mark.parametrize('spec', [None, '', '  ', 'none', ' None '])
def test_no_torque_excitation_is_none(spec):
    assert excitation_profile(spec) is None


def test_a_one_period_ramp_starts_at_its_start_value():
    ramp = TorqueRamp()
    ramp.start(0.25, 1.0, 1)
    assert ramp.active and ramp.scale == 0.25
    assert ramp.advance() == 1.0 and not ramp.active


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


def test_a_setting_checked_without_a_mode_is_checked_for_force_mode():
    controller = next(s for s in CONTROLLER_SETTINGS if s.name == 'controller')
    controller.check('ladrc')
    controller.check('eladrc', 'position')
    expected = "controller must be one of ['ladrc', 'model_eso', 'split_eso', 'dob', 'tdc'], " \
               "got 'eladrc'"
    with pytest.raises(SettingError, match=f'^{re.escape(expected)}$'):
        controller.check('eladrc')


@pytest.mark.parametrize('lines', [4, 30, 200])
def test_a_multisine_up_to_the_1000th_harmonic_keeps_its_peak_within_the_grid_bound(lines):
    """
    The peak is scaled on a grid of at least 16 samples per period of the highest harmonic.

    A sine's peak between grid points is at most ``1/cos(pi/16)`` (1.96 %) above the grid's;
    the 1000th harmonic (100 Hz in a 10 s period) needs a grid of 16384, four times the
    4096 minimum. Measured here on 128 samples per 100 Hz period (at most 0.03 % low).
    """
    profile = Multisine(amplitude=0.5, f_min=1.0, f_max=100.0, lines=lines, period=10.0)
    peak = float(np.max(np.abs(profile.sample(np.arange(0.0, 10.0, 1.0 / 12800.0)))))
    assert 0.5 * (1.0 - 3e-4) <= peak <= 0.5 / np.cos(np.pi / 16)
