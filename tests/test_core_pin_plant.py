"""
Core (no ROS): SeaPlant and SeaPlantBank pinned by hand values and an independent integration.

Written against the mutation run's survivors in ``core/plant.py`` (docs/testing.md): the
bank's error messages and its group loop, the Karnopp friction by hand, the command delay's
1e-12 s tolerance and its split of a period, the batch input at a breakpoint on either end
of a period, and sines, steps and delays against piecewise ``expm`` of the 4-state model or
``scipy.integrate.solve_ivp`` (not the plant's own Van Loan block).
"""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from sea_adrc_ros.core.model import load_torque_input, motor_torque_input, state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant, SeaPlantBank

# a plant of round numbers (eigenvalues of order 1 to 10 rad/s: no stiffness for solve_ivp)
P = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.1, C_L=0.3, K_L=0.4, k=3.0, N=2.0)
X0 = np.array([0.3, -0.2, 0.7, 0.9])


def _hold(x, h, tau_m=0.0, tau_l=0.0, tau_d=0.0):
    """Return the 4-state after ``h`` [s] holding motor, load and motor-disturbance torques."""
    m = state_space(P)
    B = np.column_stack([m.B_u[:, 0], load_torque_input(P)[:, 0], motor_torque_input(P)[:, 0]])
    M = np.zeros((7, 7))
    M[:4, :4], M[:4, 4:] = m.A, B
    E = expm(M * h)
    return E[:4, :4] @ x + E[:4, 4:] @ np.array([tau_m, tau_l, tau_d])


# -- SeaPlantBank ---------------------------------------------------------------------------
def test_bank_errors_say_what_is_wrong_word_for_word():
    plant = SeaPlant(P, 0.01)
    with pytest.raises(ValueError, match=r'^SeaPlantBank needs one or more SeaPlant objects$'):
        SeaPlantBank([])
    with pytest.raises(ValueError, match=r'^SeaPlantBank: a plant is given more than once$'):
        SeaPlantBank([plant, plant])
    bank = SeaPlantBank([plant, SeaPlant(P, 0.01)])
    with pytest.raises(ValueError, match=r'^SeaPlantBank\.step needs 2 torques, got 1$'):
        bank.step([0.0])
    with pytest.raises(ValueError, match=r'^motor torques must be finite, got \[0\.0, nan\]$'):
        bank.step([0.0, float('nan')])
    assert plant.t == 0.0                      # no plant stepped


def test_a_group_with_nothing_to_batch_does_not_stop_the_later_groups():
    # the friction plant (4 + 3 columns, no sine) is the first group and never batched; the
    # sine plant (4 + 2 + 3 columns) is the second group: it must be stepped all the same
    sine = {'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0}
    bank = SeaPlantBank([SeaPlant(P, 0.01, coulomb_friction=0.01),
                         SeaPlant(P, 0.01, load_torque=sine, x0=X0)])
    twin = SeaPlant(P, 0.01, load_torque=sine, x0=X0)
    bank.step([0.1, 0.2])
    twin.step(0.2)
    assert [p.t for p in bank.plants] == [0.01, 0.01]
    assert np.array_equal(bank.plants[1].x, twin.x)


def test_a_period_that_is_not_dt_to_the_bit_is_the_plants_own_step_bit_for_bit():
    # at t0 = 1e5 s a float's spacing is 1.5e-11 s: t_b - t_a misses dt by more than 1e-12,
    # so the plant takes its own step (expm of that length), not the batched dt transition
    dt, t0 = 1e-3, 1e5
    assert any(abs((t0 + (k + 1) * dt) - (t0 + k * dt) - dt) > 1e-12 for k in range(5))
    bank = SeaPlantBank([SeaPlant(P, dt, x0=X0, t0=t0)])
    twin = SeaPlant(P, dt, x0=X0, t0=t0)
    for k in range(5):
        bank.step([0.1 * k])
        twin.step(0.1 * k)
        assert np.array_equal(bank.plants[0].x, twin.x)


def test_a_breakpoint_floats_put_just_outside_a_period_does_not_split_it():
    # 3 * 0.1 = 0.30000000000000004 > 0.3: the step at 0.3 lies 5e-17 s before the period
    # [3 dt, 4 dt); 3 * 0.3 = 0.8999999999999999 < 0.9: the step at 0.9 lies just after the
    # period [2 dt, 3 dt). Neither period is split: the plant's own step is the batched one,
    # bit for bit (a split would add a sub-period of -5e-17 s)
    kwargs = [{'dt': 0.1, 'load_torque': {'type': 'step', 'time': 0.3, 'final': 0.5}},
              {'dt': 0.3, 'load_torque': {'type': 'step', 'time': 0.9, 'final': 0.5}}]
    bank = SeaPlantBank([SeaPlant(P, x0=X0, **k) for k in kwargs])
    alone = [SeaPlant(P, x0=X0, **k) for k in kwargs]
    for k in range(6):
        bank.step([0.2, -0.2])
        for plant, twin, tau in zip(bank.plants, alone, (0.2, -0.2)):
            twin.step(tau)
            assert np.array_equal(plant.x, twin.x)


# -- batch_input at breakpoints -------------------------------------------------------------
def test_a_breakpoint_at_either_end_of_a_period_keeps_it_plain():
    # dt = 0.1 from t0 = 0.5: the period [0.5, 0.6) (0.5 + 0.1 == 0.6 in floats)
    at_start = SeaPlant(P, 0.1, t0=0.5, x0=X0,
                        load_torque={'type': 'step', 'time': 0.5, 'final': 0.25},
                        motor_torque={'type': 'step', 'time': 0.3, 'final': 2.0})
    # z = [x, tau_M, load's constant part, motor's constant part] inside the period
    assert at_start.batch_input(0.75) == [0.3, -0.2, 0.7, 0.9, 0.75, 0.25, 2.0]
    at_end = SeaPlant(P, 0.1, t0=0.5, load_torque={'type': 'step', 'time': 0.6, 'final': 1.0})
    assert at_end.batch_input(0.0) == [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    # a breakpoint on the start and one inside: not plain (the one inside is not skipped)
    both = SeaPlant(P, 0.1, t0=0.5, load_torque=[{'type': 'step', 'time': 0.5, 'final': 1.0},
                                                 {'type': 'step', 'time': 0.55, 'final': 1.0}])
    assert both.batch_input(0.0) is None


# -- Karnopp friction by hand ---------------------------------------------------------------
def _friction_plant(omega_m):
    # F_c = 100 N m, dt = 0.01 s, I_M = 0.5: the slip threshold F_c dt/I_M is 2 rad/s
    x0 = [0.3, -0.2, omega_m, 0.9]
    return SeaPlant(P, 0.01, x0=x0, coulomb_friction=100.0,
                    motor_torque={'type': 'step', 'time': 0.5, 'initial': 0.0, 'final': 0.25})


def test_sticking_friction_cancels_the_net_motor_torque_by_hand():
    # net = tau_M + tau_d(t) - k/N (theta_M/N - theta_L) - C_M omega_M
    #     = 1 + 0.25 - 1.5 (0.15 + 0.2) - 0.1 * 0.7 = 0.655 N m   (|omega_M| = 0.7 < 2)
    assert _friction_plant(0.7)._friction(1.0, 1.0) == pytest.approx(-0.655, abs=1e-12)
    # before the disturbance's step (t = 0.2 < 0.5): 0.655 - 0.25
    assert _friction_plant(0.7)._friction(1.0, 0.2) == pytest.approx(-0.405, abs=1e-12)
    # a net torque beyond F_c is clipped to F_c
    assert _friction_plant(0.7)._friction(500.0, 1.0) == -100.0
    # exactly on the threshold the motor still sticks (slipping needs |omega_M| > F_c dt/I_M):
    # net = 1 + 0.25 - 0.525 - 0.1 * 2 = 0.525 N m
    on = 100.0 * 0.01 / 0.5
    assert _friction_plant(on)._friction(1.0, 1.0) == pytest.approx(-0.525, abs=1e-12)


def test_slipping_friction_is_minus_f_c_sign_of_omega():
    # |omega_M| = 3 > 2 rad/s: -F_c sign(omega_M), whatever the net torque
    assert _friction_plant(3.0)._friction(1.0, 1.0) == -100.0
    assert _friction_plant(-3.0)._friction(1.0, 1.0) == 100.0


# -- command delay --------------------------------------------------------------------------
def test_a_delay_within_1e_12_s_of_dt_acts_from_the_next_period_start():
    # delay dt + 1e-12: the command of t = 0 acts at 0.5 + 1e-12, which counts as 0.5 (the
    # plant's 1e-12 s tolerance): the torques act one whole period late, as with delay dt
    dt = 0.5
    delayed = SeaPlant(P, dt, x0=X0, command_delay=dt + 1e-12)
    x = X0.copy()
    for tau, acting in ((1.0, 0.0), (-2.0, 1.0), (0.5, -2.0)):
        delayed.step(tau)
        x = _hold(x, dt, tau_m=acting)
        np.testing.assert_allclose(delayed.x, x, rtol=0, atol=1e-10)


def test_a_delay_of_one_period_is_the_torques_one_step_late_bit_for_bit():
    # the command of t_a acts at t_a + dt, which floats put 1e-17 s after t_b at times
    # (12 * 0.1 + 0.1 > 13 * 0.1): that is the next period's start, not inside this one
    dt = 0.1
    assert (12 * dt + dt) > 13 * dt
    delayed = SeaPlant(P, dt, x0=X0, command_delay=dt)
    twin = SeaPlant(P, dt, x0=X0)
    taus = np.sin(np.arange(20))
    for k, tau in enumerate(taus):
        delayed.step(tau)
        twin.step(taus[k - 1] if k else 0.0)
        assert np.array_equal(delayed.x, twin.x)


def test_a_delayed_period_that_is_dt_to_rounding_uses_the_one_period_transition():
    # from t0 = 0.7 the first period is 0.7999999999999999 - 0.7 = dt - 1.3e-16 s: the
    # delayed plant takes expm(F dt) for it, as the plain step does (bit for bit)
    dt, t0 = 0.1, 0.7
    assert (t0 + dt) - t0 != dt
    delayed = SeaPlant(P, dt, x0=X0, t0=t0, command_delay=dt)
    twin = SeaPlant(P, dt, x0=X0, t0=t0)
    for k, tau in enumerate((0.5, -1.0, 2.0, 0.0)):
        delayed.step(tau)
        twin.step((0.0, 0.5, -1.0, 2.0)[k])
        assert np.array_equal(delayed.x, twin.x)


def test_a_delay_of_1_5_periods_holds_zero_then_splits_the_period_where_a_command_acts():
    # dt = 0.1, delay 0.15: [0, 0.1) no command acts (0 N m); [0.1, 0.15) still 0,
    # [0.15, 0.2) the first command; [0.2, 0.25) the first, [0.25, 0.3) the second
    dt = 0.1
    plant = SeaPlant(P, dt, x0=X0, command_delay=0.15)
    plant.step(1.0)
    x = _hold(X0, 0.1)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    plant.step(-2.0)
    x = _hold(_hold(x, 0.05), 0.05, tau_m=1.0)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    plant.step(0.0)
    x = _hold(_hold(x, 0.05, tau_m=1.0), 0.05, tau_m=-2.0)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)


# -- external torques -----------------------------------------------------------------------
def test_a_load_step_inside_a_period_splits_it_there():
    # dt = 0.1: the load torque steps to 0.8 N m at t = 0.025, inside the first period
    plant = SeaPlant(P, 0.1, x0=X0, load_torque={'type': 'step', 'time': 0.025, 'final': 0.8})
    plant.step(0.3)
    x = _hold(_hold(X0, 0.025, tau_m=0.3), 0.075, tau_m=0.3, tau_l=0.8)
    np.testing.assert_allclose(plant.x, x, rtol=0, atol=1e-12)
    plant.step(0.3)
    np.testing.assert_allclose(plant.x, _hold(x, 0.1, tau_m=0.3, tau_l=0.8), rtol=0,
                               atol=1e-12)


def test_two_load_sines_and_a_motor_sine_against_solve_ivp():
    # three harmonic oscillators in the Van Loan block, each with its own columns
    load = [{'type': 'sine', 'amplitude': 0.5, 'frequency': 3.0, 'phase': 0.2},
            {'type': 'sine', 'amplitude': 0.2, 'frequency': 7.0, 'offset': 0.1}]
    motor = {'type': 'sine', 'amplitude': 0.3, 'frequency': 5.0, 'phase': 1.0}
    dt, tau = 0.05, 0.4
    plant = SeaPlant(P, dt, x0=X0, load_torque=load, motor_torque=motor)
    for _ in range(10):
        plant.step(tau)
    m = state_space(P)
    b_l, b_d = load_torque_input(P)[:, 0], motor_torque_input(P)[:, 0]

    def rhs(t, x):
        tau_l = 0.5 * np.sin(3.0 * t + 0.2) + 0.1 + 0.2 * np.sin(7.0 * t)
        tau_d = 0.3 * np.sin(5.0 * t + 1.0)
        return m.A @ x + m.B_u[:, 0] * tau + b_l * tau_l + b_d * tau_d

    ref = solve_ivp(rhs, (0.0, 10 * dt), X0, method='DOP853', rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(plant.x, ref.y[:, -1], rtol=0, atol=1e-9)
