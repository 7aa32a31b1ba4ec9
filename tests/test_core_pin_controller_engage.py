"""
Core (no ROS): ``SeaController.engage`` on a real plant state, and a few design records.

Written against the mutation run's survivors in ``core/controllers.py`` (docs/testing.md).
The expected values are the plant's own (``core/plant.py``, an exact zero-order-hold
simulation) and Table 1's equilibria and derivatives worked out by hand here:

* engaged at a static equilibrium of the plant, the first torque of every variant is the one
  that holds it (TDC's by hand: its torque history starts at 0), also when the setpoint is
  left to its default, the last one the controller saw;
* engaged on a moving load with the plant's velocities, each variant's physical estimate is
  the prediction for the pair being engaged: the measured angles and velocities where the
  variant estimates them, and for every variant a load angle that, taken one period back
  by eq 2, is the plant's previous sample (``ladrc``, ``dob`` and ``tdc`` estimate no load
  side: their load angle comes from that prior alone);
* after an engage no torque and no saturation are reported, a bad input is refused with a
  message that says what was wrong, ``open_loop`` records that it is one, and a design
  whose observers share a state name is refused.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core import variants
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.pieces import Design
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.settings import VARIANTS

I_M, I_L, C_L, K_L, K, N = 5.25e-6, 0.0225, 0.4697, 0.16, 0.48, 20.0
"""Table 1 (SI): the model of every controller below and of the plant."""
DT = 1e-3
ALL = [('force', v) for v in VARIANTS['force']] + [('position', v) for v in VARIANTS['position']]
NO_LOAD_ESTIMATE = ('ladrc', 'dob', 'tdc')
"""The force variants whose observers see the motor side only."""


def test_the_model_is_table_1():
    assert SeaParameters() == SeaParameters(I_M=I_M, I_L=I_L, C_M=4.5356e-6, C_L=C_L, K_L=K_L,
                                            k=K, N=N)


# -- engaged at a static equilibrium ------------------------------------------------------------
def _equilibrium(mode):
    """
    Return ``(x, load torque, setpoint, holding torque)`` of a static equilibrium (eq 13).

    Force: spring torque ``tau_s = k (theta_M/N - theta_L) = 0.2`` N m against a load torque
    0.3 N m, so the load spring holds ``K_L theta_L = tau_s + tau_L`` and the motor needs
    ``tau_s/N``. Position: no load torque, ``theta_L = 0.5`` rad, the spring holds the load
    spring, ``k (theta_M/N - theta_L) = K_L theta_L``, and the motor needs
    ``K_L theta_L/N``.
    """
    if mode == 'force':
        tau_s, tau_l = 0.2, 0.3
        theta_l = (tau_s + tau_l) / K_L
        return [N * (theta_l + tau_s / K), theta_l, 0.0, 0.0], tau_l, tau_s, tau_s / N
    theta_l = 0.5
    return [N * theta_l * (K + K_L) / K, theta_l, 0.0, 0.0], 0.0, theta_l, K_L * theta_l / N


@pytest.mark.parametrize('mode, variant', ALL)
def test_engaged_at_an_equilibrium_the_first_torque_holds_it(mode, variant):
    """
    Stopped and engaged again at rest, the first step commands the holding torque.

    The engage is given no setpoint: it takes the last one the controller saw (force mode:
    ``P_F`` starts at its steady state for ``theta_L + tau_d/k``, so ``r = theta_M`` and
    every law is left with the torque that cancels the spring). The controller had other
    states before (a history to forget) and its last torque was 0 (stopped), so a default
    taken from anything but the setpoint is seen. TDC's torque history starts at 0
    (engage's Notes): its memory then predicts the acceleration ``-u0/I_M`` the spring
    alone would give, its backward-difference velocity is ``dt/2 u0/I_M`` and its law
    ``u0 - Mbar k2 dt/2 u0/I_M = u0 (1 - k2 dt/2)``, 1 % low at ``omega_c = 10`` rad/s.
    """
    x, tau_l, setpoint, holding = _equilibrium(mode)
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    plant = SeaPlant(SeaParameters(), controller.dt, load_torque=tau_l, x0=x)
    for _ in range(3):                                      # the plant agrees it is held
        plant.step(holding)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    for k in range(20):
        controller.step((0.1 * k, 0.01 * k), setpoint)
    controller.disengage()
    assert controller.step((2.0, 0.1), setpoint) == 0.0
    controller.engage(plant.measure())
    u = controller.step(plant.measure(), setpoint)
    if variant == 'tdc':
        k2 = 2.0 * controller.config.control_bandwidth
        assert u == pytest.approx(holding * (1.0 - k2 * DT / 2.0), rel=1e-9)
    else:
        assert u == pytest.approx(holding, rel=1e-9)


def test_after_an_engage_no_torque_and_no_saturation_are_reported():
    """Saturated before, the engaged controller reports what a reset one does (torque 0)."""
    controller = make_controller(ControllerConfig.default('force', variant='model_eso',
                                                          torque_limit=0.01))
    plant = SeaPlant(SeaParameters(), controller.dt)
    for _ in range(20):
        plant.step(controller.step(plant.measure(), 1.0))  # 1 N m: far beyond the limit
    assert controller.saturated is True and abs(controller.unsaturated_torque) > 0.01
    controller.engage(plant.measure(), plant.x[2:4], ramp_time=0.1)
    assert controller.last_torque == 0.0
    assert controller.unsaturated_torque == 0.0
    assert controller.saturated is False


def test_a_non_finite_engage_input_is_named_in_the_message():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    with pytest.raises(ValueError) as error:
        controller.engage((math.nan, 0.01), (None, 2.0), setpoint=0.5)
    assert str(error.value) == ('engage needs finite measurements, velocities and setpoint, '
                                'got (nan, 0.01, 0.0, 2.0, 0.5)')


# -- engaged on a moving load -------------------------------------------------------------------
@pytest.fixture(scope='module')
def moving():
    """
    Run the plant from rest 0.3 s into a motor torque of 4 mN m + 10 mN m at 2 Hz.

    Returns the state at the engage and the state one period before. No external torque
    acts, so the disturbances the engage assumes (zero) are the plant's: the load angle
    moves at 0.72 rad/s, the motor at -220 rad/s.
    """
    plant = SeaPlant(SeaParameters(), DT)
    previous = None
    for k in range(300):
        previous = plant.x.copy()
        plant.step(0.004 + 0.01 * math.sin(2.0 * math.pi * 2.0 * k * DT))
    return plant.x.copy(), previous


def _load_acceleration(theta_m, theta_l, omega_l, f2=0.0):
    """Eq 2: ``I_L theta_L'' = k (theta_M/N - theta_L) - K_L theta_L - C_L omega_L + I_L f2``."""
    return (K * (theta_m / N - theta_l) - K_L * theta_l - C_L * omega_l) / I_L + f2


@pytest.mark.parametrize('mode, variant', ALL)
def test_engaged_on_a_moving_load_the_estimate_is_the_plants_state(moving, mode, variant):
    """
    The physical estimate after an engage with measured velocities, against the plant.

    Every variant: ``theta_M`` and ``omega_M`` as measured; the estimated load angle taken
    one period back by a second-order Taylor step (eq 2's acceleration of the estimate) is
    the plant's previous sample, to the third-order remainder ``dt^3/6 |theta_L'''|``
    (2.2e-8 rad here, with ``theta_L''' = -133`` rad/s^3 from eq 2 differentiated), far
    inside the 1e-7 allowed. The variants that estimate the load side also have the plant's
    ``theta_L`` and ``omega_L``, and no load disturbance.
    """
    x, previous = moving
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    assert controller.dt == DT
    controller.engage(x[:2], x[2:4], setpoint=0.1)
    estimate = controller.physical_estimate()
    # DOB: the motor angle comes out of its filter states, ELADRC: through load derivatives
    assert estimate['theta_m'] == pytest.approx(x[0], abs=1e-5 if variant == 'dob' else 1e-8)
    assert estimate['omega_m'] == pytest.approx(x[2], abs=1e-5)
    theta_l, omega_l = estimate['theta_l'], estimate['omega_l']
    accel = _load_acceleration(estimate['theta_m'], theta_l, omega_l, estimate['f2'])
    back = theta_l - DT * omega_l + 0.5 * DT ** 2 * accel
    assert back == pytest.approx(previous[1], abs=1e-7)
    if variant not in NO_LOAD_ESTIMATE:
        assert theta_l == pytest.approx(x[1], abs=1e-9)
        assert omega_l == pytest.approx(x[3], abs=1e-6)
        assert estimate['f2'] == pytest.approx(0.0, abs=1e-5)


def test_the_moving_load_is_moving_and_the_taylor_remainder_is_small(moving):
    """The numbers the test above relies on, from the plant and eq 2 by hand."""
    x, previous = moving
    assert abs(x[3]) > 0.5 and abs(x[2]) > 100.0
    accel = _load_acceleration(x[0], x[1], x[3])
    jerk = (K * (x[2] / N - x[3]) - K_L * x[3] - C_L * accel) / I_L
    assert 100.0 < abs(jerk) < 200.0
    # the plant's previous sample against the second-order step back from x
    back = x[1] - DT * x[3] + 0.5 * DT ** 2 * accel
    assert abs(back - previous[1]) < 1.2 * DT ** 3 / 6 * abs(jerk)
    # what a wrong step back would be off by is far above the 1e-7 allowed
    assert 0.5 * DT ** 2 * abs(accel) > 2e-6


# -- design records ------------------------------------------------------------------------------
@pytest.mark.parametrize('mode', sorted(VARIANTS))
def test_open_loop_records_that_it_is_one(mode):
    """``open_loop``'s design has no observer and no law: its ``info`` says so, nothing else."""
    controller = make_controller(ControllerConfig.default(mode, variant='open_loop'))
    assert controller.design.info == {'open_loop': True}
    assert controller.design.observers == [] and controller.state_names == ()


def test_a_design_whose_observers_share_a_state_name_is_refused(monkeypatch):
    """
    States are matched by name in a bumpless switch: two blocks naming one state are refused.

    A made-up design with LADRC's ESO twice (the same states ``theta_m``, ``omega_m``,
    ``f``), registered in place of ``ladrc``.
    """
    ladrc = make_controller(ControllerConfig.default('force', variant='ladrc')).design
    (block,) = ladrc.observers

    def twice(cfg):
        return Design(observers=[block, block], K_est=np.concatenate([ladrc.K_est] * 2),
                      K_g=ladrc.K_g, k_r=ladrc.k_r, reference=ladrc.reference)
    monkeypatch.setitem(variants.DESIGNS, ('force', 'ladrc'), twice)
    with pytest.raises(DesignError) as error:
        make_controller(ControllerConfig.default('force', variant='ladrc'))
    assert str(error.value) == ("duplicate state names in ('theta_m', 'omega_m', 'f', "
                                "'theta_m', 'omega_m', 'f', 'reference.pf_0', "
                                "'reference.pf_1')")
