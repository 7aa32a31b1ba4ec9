"""
Core (no ROS): what ``SeaController.transfer_state_from`` carries from one design to another.

The physical state a transfer goes through (``physical_vector``) at a static equilibrium
worked out by hand (eq 13, Table 1) and for TDC's prior on its last acceleration; the last
torque the new rate limit starts from; the reference filter's states taken by name between
force variants and zeroed when the old design has none; and a transfer into every position
variant at rest under a held load, whose first torque is the holding torque.
"""
import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.engage import PHYSICAL_SCALE
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.settings import VARIANTS


# -- the physical state a transfer carries (physical_vector) --------------------------------------
def _static_equilibrium(u):
    """
    ``(theta_M, theta_L)`` at rest under the torque ``u`` with Table 1's model (eq 13).

    Motor: ``u = (k/N)(theta_M/N - theta_L)``; load: ``k (theta_M/N - theta_L) = K_L
    theta_L``, so ``theta_L = N u / K_L`` and ``theta_M = N (theta_L + N u / k)``.
    """
    k, N, K_L = 0.48, 20.0, 0.16
    theta_l = N * u / K_L
    return N * (theta_l + N * u / k), theta_l


def test_open_loop_at_rest_under_a_torque_is_read_as_that_rest():
    # open_loop estimates nothing: p is the priors alone. At rest under u = 0.012 N m
    # (theta_L = 1.5 rad, theta_M = 40 rad, every acceleration zero) the priors agree: the
    # angles stay where they were (the motor's u cancels its spring, the load feels no u),
    # velocities and disturbances are zero, so p is that state exactly
    u = 0.012
    theta_m, theta_l = _static_equilibrium(u)
    assert (theta_m, theta_l) == pytest.approx((40.0, 1.5), rel=1e-14)
    controller = make_controller(ControllerConfig.default('force', variant='open_loop'))
    for _ in range(3):
        assert controller.step((theta_m, theta_l), u) == u
    p = controller.physical_vector()
    # to rounding in PHYSICAL_SCALE's units (a few 1e-14 measured; the torque entering the
    # load-angle prior would move theta_L by dt^2/2 u = 6e-9 rad)
    np.testing.assert_allclose(p / PHYSICAL_SCALE,
                               np.array([theta_m, theta_l, 0, 0, 0, 0, 0, 0]) / PHYSICAL_SCALE,
                               rtol=0, atol=1e-12)


def test_tdcs_last_acceleration_is_a_prior_of_one_rad_per_s2_against_f1s_thousand():
    # TDC held at rest (theta_M = N theta_L, its memory [theta_M, 0, u], its last
    # acceleration estimate 0) under an applied u = 0.5 N m: the physics says theta_M'' =
    # u/I_M + f1, so either f1 = -u/I_M (something holds the motor) or the motor accelerates.
    # TDC's hard rows (tdc.py: alpha = (theta_M - theta_m)/dt^2, omega = (theta_M -
    # theta_m)/dt + omega_m, with their meanings theta_M'' and omega_M - dt/2 theta_M'') leave
    # one direction, theta_M = theta_m + dt^2 a, omega_M = 1.5 dt a; along it the prior on the
    # last acceleration (std PRIOR_STD theta/dt^2 = 1 rad/s^2 at 1 kHz) meets the f1 prior
    # (std 1e3 rad/s^2), whose f1 moves by c1 = 1 + k dt^2/(N^2 I_M) + 1.5 dt C_M/I_M per a.
    # The optimum balances them: a = -(1/1e3)^2 c1 f1 (the velocity prior's share is 1e-8)
    config = ControllerConfig.default('force', variant='tdc')
    controller = make_controller(config)
    dt, u, theta_l = 1e-3, 0.5, 0.05
    theta_m = 20.0 * theta_l
    assert controller.dt == dt
    for _ in range(5):
        controller.step((theta_m, theta_l), 0.0, applied=u)
    np.testing.assert_allclose(controller.state[:3], [theta_m, 0.0, u], rtol=0, atol=1e-12)
    p = controller.physical_vector()
    a = (p[0] - theta_m) / dt ** 2
    assert p[2] == pytest.approx(1.5 * dt * a, rel=1e-6)
    assert p[4] == pytest.approx(-u / 5.25e-6, rel=0.01)      # f1 ~ -u/I_M = -95238 rad/s^2
    c1 = 1.0 + 0.48 * dt ** 2 / (20.0 ** 2 * 5.25e-6) + 1.5 * dt * 4.5356e-6 / 5.25e-6
    assert a == pytest.approx(-1e-6 * c1 * p[4], rel=1e-4)   # 0.0952 rad/s^2


# -- what a transfer keeps, takes by name and zeroes ----------------------------------------------
P = SeaParameters()


def test_transfer_keeps_the_last_torque_for_the_rate_limit():
    old = make_controller(ControllerConfig.default('force', variant='model_eso'))
    plant = SeaPlant(P, old.dt)
    for _ in range(200):
        plant.step(old.step(plant.measure(), 0.5))
    assert abs(old.last_torque) > 1e-4
    limit = 0.01                                              # N m/s: 1e-5 N m per period
    new = make_controller(ControllerConfig.default('force', variant='split_eso',
                                                   torque_rate_limit=limit))
    new.transfer_state_from(old)
    assert new.last_torque == old.last_torque
    u = new.step(plant.measure(), 0.5)
    assert abs(u - old.last_torque) <= limit * new.dt * (1 + 1e-12)


@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso', 'dob'])
def test_force_variants_share_the_reference_filter_states_by_name(variant):
    """A swap between force variants keeps P_F's state: its two states carry one name."""
    controller = make_controller(ControllerConfig.default('force', variant=variant))
    assert controller.state_names[-2:] == ('reference.pf_0', 'reference.pf_1')
    other = make_controller(ControllerConfig.default('force', variant='ladrc'))
    plant = SeaPlant(P, other.dt)
    for _ in range(50):
        plant.step(other.step(plant.measure(), 0.5))
    controller.transfer_state_from(other)
    np.testing.assert_array_equal(controller.state[-2:], other.state[-2:])
    assert np.any(other.state[-2:] != 0.0)


def test_a_transfer_from_open_loop_zeroes_the_reference_filter():
    # open_loop has no reference filter to take P_F's states from by name: they start from
    # zero (as after a reset), not from what this controller held before
    ladrc = make_controller(ControllerConfig.default('force', variant='ladrc'))
    for _ in range(50):
        ladrc.step((0.01, 0.0), 0.5)
    index = [i for i, name in enumerate(ladrc.state_names) if name.startswith('reference.')]
    assert len(index) == 2 and np.all(ladrc.state[index] != 0.0)
    other = make_controller(ControllerConfig.default('force', variant='open_loop'))
    for _ in range(3):
        other.step((0.0, 0.0), 0.0)
    ladrc.transfer_state_from(other)
    state = ladrc.state
    assert np.all(np.isfinite(state))
    np.testing.assert_array_equal(state[index], 0.0)
    # at rest with no torque every observer state is zero as well (theta_m, omega_m, f)
    np.testing.assert_allclose(state, 0.0, rtol=0, atol=1e-12)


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
