"""
Core (no ROS): what each design records for inspection (``Design.info``, the observer blocks).

Written against the mutation run's survivors in ``core/controllers.py`` (docs/testing.md):
``design_summary`` prints only some ``info`` entries; the others (the observer gains ``L``,
``L_motor``/``L_load``, ``u_d_all``, the DOB's ``omega_q``) are the design's record for a
reader, and their names are pinned here with what they hold.
"""
from closed_loop import probe
import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant

INFO_KEYS = {
    ('force', 'ladrc'): {'b', 'k1', 'k2', 'L'},
    ('force', 'model_eso'): {'k1', 'k2', 'L'},
    ('force', 'split_eso'): {'k1', 'k2', 'L_motor', 'L_load'},
    ('force', 'dob'): {'k1', 'k2', 'omega_q'},
    ('force', 'tdc'): {'k1', 'k2', 'tdc_inertia', 'L'},
    ('position', 'eladrc'): {'b', 'a', 'k', 'L'},
    ('position', 'gpio'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
    ('position', 'gpio_steady'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
    ('position', 'model_eso'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
}
"""The ``info`` names of every design (docs/controllers.md's symbols)."""


@pytest.mark.parametrize('mode,variant', sorted(INFO_KEYS))
def test_each_design_records_its_gains_under_their_names(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    info = controller.design.info
    assert set(info) == INFO_KEYS[mode, variant]
    blocks = controller.design.observers
    if 'L' in info and variant != 'tdc':
        np.testing.assert_array_equal(info['L'], blocks[0].eso.L_pred)
    if variant == 'split_eso':
        assert [b.name for b in blocks] == ['motor_eso', 'load_eso']
        np.testing.assert_array_equal(info['L_motor'], blocks[0].eso.L_pred)
        np.testing.assert_array_equal(info['L_load'], blocks[1].eso.L_pred)
    if 'u_d_all' in info:
        # u_d keeps the non-zero coefficients of u_d_all's rows (rows: f1, f2 and derivatives)
        D = np.asarray(info['u_d_all'])
        assert np.count_nonzero(D) >= len(info['u_d'])
        for value in info['u_d'].values():
            assert value in D


def test_the_dob_block_carries_its_design_with_the_q_filter_cutoff():
    controller = make_controller(ControllerConfig.default('force', variant='dob',
                                                          q_filter_cutoff=30.0))
    (block,) = controller.design.observers
    assert block.name == 'dob'
    assert block.eso is not None and block.eso.omega_q == 30.0
    assert controller.design.info['omega_q'] == 30.0


@pytest.mark.parametrize('mode,variant', sorted(INFO_KEYS))
def test_the_reported_linear_maps_are_the_maps_the_step_applies(mode, variant):
    """``controller.linear`` against the maps found by probing ``step`` (tests/closed_loop)."""
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    probed, reported = probe(controller), controller.linear
    for name in ('A_z', 'B_g', 'B_u', 'c_z', 'c_g', 'E_z', 'E_g'):
        np.testing.assert_allclose(getattr(reported, name), getattr(probed, name),
                                   rtol=1e-9, atol=1e-9, err_msg=name)


def test_a_fresh_or_reset_controller_reports_no_torque_and_no_saturation():
    controller = make_controller(ControllerConfig.default('force', variant='model_eso',
                                                          torque_limit=0.01))
    fresh = (controller.last_torque, controller.unsaturated_torque, controller.saturated,
             controller.steps)
    assert fresh == (0.0, 0.0, False, 0)
    plant = SeaPlant(SeaParameters(), controller.dt)
    for _ in range(20):
        plant.step(controller.step(plant.measure(), 1.0))   # 1 N m: far beyond the limit
    assert controller.saturated is True and abs(controller.unsaturated_torque) > 0.01
    controller.reset()
    assert (controller.last_torque, controller.unsaturated_torque, controller.saturated,
            controller.steps) == fresh


def test_the_physical_estimate_names_every_documented_quantity_as_a_float():
    controller = make_controller(ControllerConfig.default('force', variant='model_eso'))
    plant = SeaPlant(SeaParameters(), controller.dt, load_torque=0.2, motor_torque=1e-4)
    for _ in range(3000):
        plant.step(controller.step(plant.measure(), 0.0))
    estimate = controller.physical_estimate()
    assert set(estimate) == {'theta_m', 'theta_l', 'omega_m', 'omega_l', 'f1', 'f2', "f2'",
                             "f2''", "theta_l''", "theta_l'''", 'tau_load',
                             'tau_motor_disturbance', 'tau_m[k-1]'}
    assert all(isinstance(v, float) for v in estimate.values())
    I_M, I_L = 5.25e-6, 0.0225                                # Table 1 [kg m^2]
    assert estimate['tau_load'] == I_L * estimate['f2']
    assert estimate['tau_motor_disturbance'] == I_M * estimate['f1']
    # settled against constant torques: the load torque is the one applied
    assert estimate['tau_load'] == pytest.approx(0.2, rel=1e-3)


def test_disengage_without_a_ramp_stops_at_once():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    controller.step((0.0, 0.0), 0.5)
    controller.disengage()
    assert controller.engaged is False
    assert controller.step((0.0, 0.0), 0.5) == 0.0


def test_a_transfer_takes_over_whether_the_other_was_engaged():
    running = make_controller(ControllerConfig.default('force', variant='model_eso'))
    stopped = make_controller(ControllerConfig.default('force', variant='model_eso'))
    stopped.disengage()
    for other, engaged in ((running, True), (stopped, False)):
        new = make_controller(ControllerConfig.default('force', variant='split_eso'))
        new.transfer_state_from(other)
        assert new.engaged is engaged


def test_load_derivatives_exist_up_to_the_third():
    physics = make_controller(ControllerConfig.default('position', variant='eladrc')).physics
    assert physics.load_derivative(3).shape == (8,)
    with pytest.raises(ValueError) as error:
        physics.load_derivative(4)
    assert str(error.value) == 'load derivative order must be 0..3, got 4'


def test_engage_without_a_ramp_time_gives_the_full_torque_at_once():
    """``engage``'s default ramp_time is 0 (docstring): the first step is the law's torque."""
    config = ControllerConfig.default('force', variant='model_eso', torque_limit=np.inf,
                                      torque_rate_limit=np.inf)
    ramped, direct = make_controller(config), make_controller(config)
    ramped.engage((0.0, 0.0))
    direct.engage((0.0, 0.0), ramp_time=0.0)
    assert not ramped.ramping
    torques = [(c.step((0.0, 0.0), 0.5), c.ramp_scale) for c in (ramped, direct)]
    assert torques[0] == torques[1]
    assert torques[0][1] == 1.0 and torques[0][0] != 0.0
