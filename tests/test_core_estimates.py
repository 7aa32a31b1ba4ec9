"""
Core (no ROS): what a controller estimates: the load torque, the states' names, the ESO form.

The load torque estimate ``I_L f2_hat`` converges to a constant load (exact for an exact
model) and is NaN for a design without an ``f2`` state; observer states carry the names of
the physical quantities; a predictor ESO's estimates do not see this step's sample, a current
one's do.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant

P = SeaParameters()


def _settle(controller, steps=3000, load=0.3, setpoint=0.0):
    plant = SeaPlant(P, controller.dt, load_torque=load)
    for _ in range(steps):
        plant.step(controller.step(plant.measure(), setpoint))
    return plant


@pytest.mark.parametrize('mode,variant', [('force', 'model_eso'), ('force', 'split_eso'),
                                          ('position', 'gpio'), ('position', 'model_eso')])
def test_load_torque_estimate_converges_to_the_true_load_torque(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    assert controller.load_torque_estimate() == 0.0          # before any step: zero states
    _settle(controller, load=0.3)
    # a constant load is an exact f2 = tau_L/I_L for an exact model: I_L f2_hat -> tau_L
    assert controller.load_torque_estimate() == pytest.approx(0.3, rel=1e-3)
    doubled = make_controller(ControllerConfig.default(mode, variant=variant,
                                                       model=P.replace(I_L=2 * P.I_L)))
    doubled.step((0.0, 0.0), 0.0)
    f2 = doubled.estimates()[doubled.estimate_names.index('f2')]
    assert doubled.load_torque_estimate() == pytest.approx(2 * P.I_L * f2)   # its own I_L


@pytest.mark.parametrize('mode,variant', [('force', 'ladrc'), ('force', 'dob'),
                                          ('position', 'eladrc')])
def test_load_torque_estimate_is_nan_without_an_f2_state(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    controller.step((0.0, 0.0), 0.1)
    assert math.isnan(controller.load_torque_estimate())


def test_observer_state_names_are_the_physical_quantities():
    names = {(m, v): make_controller(ControllerConfig.default(m, variant=v)).state_names
             for m, v in [('force', 'ladrc'), ('force', 'model_eso'), ('force', 'split_eso'),
                          ('position', 'eladrc'), ('position', 'gpio')]}
    assert names['force', 'ladrc'][:3] == ('theta_m', 'omega_m', 'f')
    assert names['force', 'model_eso'][:6] == ('theta_m', 'theta_l', 'omega_m', 'omega_l',
                                               'f1', 'f2')
    assert set(names['force', 'split_eso'][:6]) == set(names['force', 'model_eso'][:6])
    assert names['position', 'eladrc'] == ('theta_l', "theta_l'", "theta_l''", "theta_l'''",
                                           'f')
    assert names['position', 'gpio'][4:] == ('f1', 'f2', "f2'", "f2''")


@pytest.mark.parametrize('mode,variant', [('force', 'split_eso'), ('position', 'eladrc'),
                                          ('position', 'gpio'), ('position', 'model_eso')])
def test_predictor_estimates_do_not_see_this_steps_sample(mode, variant):
    """x[k|k-1] (predictor) is fixed before y_k arrives; x[k|k] (current) moves with it."""
    estimates = {}
    for form in ('predictor', 'current'):
        for y in ((0.0, 0.0), (0.01, 0.002)):
            c = make_controller(ControllerConfig.default(mode, variant=variant, eso_form=form))
            c.step(y, 0.0)
            estimates[form, y] = c.estimates()
    np.testing.assert_array_equal(estimates['predictor', (0.0, 0.0)],
                                  estimates['predictor', (0.01, 0.002)])
    assert np.any(estimates['current', (0.0, 0.0)] != estimates['current', (0.01, 0.002)])
