"""
Core (no ROS): the engage numerics and a few small helpers, by hand values.

Written against the mutation run's survivors (docs/testing.md). Despite the name, the file
pins more than ``core/engage.py`` (its ``constrained_least_squares`` and
``TorqueRamp.advance``): ``SeaController.physical_vector`` and ``transfer_state_from``
(``core/controllers.py``), ``MultiScenario.with_rate`` and ``with_duration``
(``core/multi.py``) and ``check_output_file`` (``core/errors.py``).
"""
import os

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.engage import constrained_least_squares, PHYSICAL_SCALE, TorqueRamp
from sea_adrc_ros.core.errors import check_output_file, InputError
from sea_adrc_ros.core.multi import multi_scenario_from_dict

UNIT = np.ones(2)          # no scaling: the hand solutions below are in the plain variables


# -- constrained_least_squares -----------------------------------------------------------------
def test_a_hard_row_is_met_and_the_soft_rows_decide_the_rest():
    # min x0^2 + x1^2 + (x2 - 5)^2 subject to x0 + x1 = 2: x0 = x1 = 1, x2 = 5
    p = constrained_least_squares([[1.0, 1.0, 0.0]], [2.0], np.eye(3), [0.0, 0.0, 5.0],
                                  np.ones(3), scale=np.ones(3))
    np.testing.assert_allclose(p, [1.0, 1.0, 5.0], rtol=0, atol=1e-12)


def test_a_zero_hard_row_carries_no_constraint():
    # an all-zero hard row (an estimate that says nothing about p) is left out of the rank,
    # not divided by its zero norm: the answer is that of the other row alone
    p = constrained_least_squares([[1.0, 1.0, 0.0], [0.0, 0.0, 0.0]], [2.0, 0.0], np.eye(3),
                                  [0.0, 0.0, 5.0], np.ones(3), scale=np.ones(3))
    np.testing.assert_allclose(p, [1.0, 1.0, 5.0], rtol=0, atol=1e-12)


def test_rcond_zero_still_cuts_an_exactly_zero_singular_value():
    # H = [[1, 0], [0, 0]] has singular values [1, 0]: with rcond = 0 only the strict
    # "above the cut-off" keeps the 0 out (no division by it); x0 = 2 hard, x1 from the
    # soft row x0 + x1 = 5
    p = constrained_least_squares([[1.0, 0.0], [0.0, 0.0]], [2.0, 0.0], [[1.0, 1.0]], [5.0],
                                  [1.0], scale=UNIT, rcond=0.0)
    np.testing.assert_array_equal(np.isfinite(p), True)
    np.testing.assert_allclose(p, [2.0, 3.0], rtol=0, atol=1e-12)


def test_the_rank_cut_off_is_relative_to_the_largest_singular_value():
    # unit rows [1, 0] three times and [0, 1] once: singular values sqrt(3) and 1. With
    # rcond = 0.7 the cut-off is 0.7 sqrt(3) = 1.21 > 1, so only the x0 direction is hard
    # (x0 = 1, the mean of the three rows' values) and x1 comes from its soft row (0), not
    # from the hard row x1 = 2 (which an absolute cut-off 0.7, or one relative to the second
    # singular value, would keep)
    H = [[1.0, 0.0], [1.0, 0.0], [1.0, 0.0], [0.0, 1.0]]
    p = constrained_least_squares(H, [1.0, 1.0, 1.0, 2.0], np.eye(2), [0.0, 0.0], [1.0, 1.0],
                                  scale=UNIT, rcond=0.7)
    np.testing.assert_allclose(p, [1.0, 0.0], rtol=0, atol=1e-12)
    # below the cut-off both rows are hard
    p = constrained_least_squares(H, [1.0, 1.0, 1.0, 2.0], np.eye(2), [0.0, 0.0], [1.0, 1.0],
                                  scale=UNIT, rcond=0.5)
    np.testing.assert_allclose(p, [1.0, 2.0], rtol=0, atol=1e-12)


def test_a_single_hard_row_and_no_hard_rows():
    # one hard row: one singular value (nothing to compare it with)
    p = constrained_least_squares([[0.0, 2.0]], [4.0], [[1.0, 0.0]], [7.0], [1.0], scale=UNIT)
    np.testing.assert_allclose(p, [7.0, 2.0], rtol=0, atol=1e-12)
    # no hard rows (open_loop estimates nothing): weighted least squares on the soft rows,
    # x0 = (1^2 * 3 + 2^2 * 6) / (1^2 + 2^2) = 5.4, x1 = 4
    p = constrained_least_squares(np.zeros((0, 2)), np.zeros(0),
                                  [[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]], [3.0, 6.0, 4.0],
                                  [1.0, 2.0, 1.0], scale=UNIT)
    np.testing.assert_allclose(p, [5.4, 4.0], rtol=0, atol=1e-12)


# -- TorqueRamp.advance ------------------------------------------------------------------------
def test_a_ramp_ends_exactly_at_its_last_period():
    ramp = TorqueRamp()
    ramp.start(0.2, 0.7, 4)
    assert ramp.active is True and ramp.scale == 0.2
    scales = []
    for _ in range(3):
        scales.append(ramp.advance())
        assert ramp.active is True
    # step n has the end value and the ramp is over (not one period later)
    scales.append(ramp.advance())
    assert ramp.active is False and ramp.remaining == 0
    np.testing.assert_allclose(scales[:3], [0.325, 0.45, 0.575], rtol=0, atol=1e-15)
    assert scales[3] == 0.7
    assert ramp.advance() == 0.7 and ramp.active is False      # idle: the end value stays


def test_a_one_period_ramp_is_over_after_one_step():
    ramp = TorqueRamp()
    ramp.start(1.0, 0.0, 1)
    assert ramp.advance() == 0.0
    assert ramp.active is False


# -- SeaController.physical_vector / transfer_state_from ----------------------------------------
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


# -- MultiScenario.with_rate / with_duration --------------------------------------------------
def test_a_one_actuator_scenario_changes_rate_and_duration():
    one = multi_scenario_from_dict({'name': 'one', 'duration': 1.0, 'rate': 1000.0,
                                    'actuators': [{'name': 'knee', 'mode': 'force'}]})
    slow = one.with_rate(500.0)
    assert slow.rate == 500.0 and slow.actuators[0].scenario.rate == 500.0
    short = one.with_duration(0.25)
    assert short.duration == 0.25 and short.actuators[0].scenario.duration == 0.25
    assert short.steps == 250


# -- check_output_file -------------------------------------------------------------------------
def _deny_writes_to(monkeypatch, denied):
    """Make ``os.access`` refuse write access to ``denied`` (the tests may run as root)."""
    real = os.access

    def access(path, mode, *args, **kwargs):
        if os.fspath(path) == os.fspath(denied) and mode & os.W_OK:
            return False
        return real(path, mode, *args, **kwargs)
    monkeypatch.setattr(os, 'access', access)


def test_a_folder_without_write_access_is_refused(tmp_path, monkeypatch):
    target = tmp_path / 'run.csv'
    _deny_writes_to(monkeypatch, tmp_path)
    with pytest.raises(InputError) as error:
        check_output_file(target, '--csv')          # the file does not exist yet
    assert str(error.value) == f'--csv {target}: not writable'


def test_an_existing_file_without_write_access_is_refused(tmp_path, monkeypatch):
    target = tmp_path / 'run.csv'
    target.write_text('old')
    _deny_writes_to(monkeypatch, target)
    with pytest.raises(InputError) as error:
        check_output_file(target, '--plot')         # its folder is writable
    assert str(error.value) == f'--plot {target}: not writable'
