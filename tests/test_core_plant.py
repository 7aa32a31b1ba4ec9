"""Core (no ROS): the exact ZOH plant against solve_ivp, closed-form steady states, its truth."""
import math
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from sea_adrc_ros.core.model import load_torque_input, motor_torque_input, state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant, SeaPlantBank
from sea_adrc_ros.core.profiles import profile_from_spec, Step


def _ode_reference(p, x0, t0, dt, torques, load, motor, events):
    """Integrate eqs 1-2 directly (DOP853), restarting at every profile discontinuity."""
    x = np.array(x0, dtype=float)
    for k, u in enumerate(torques):
        lo_k, hi_k = t0 + k * dt, t0 + (k + 1) * dt

        def rhs(t, s, u=u):
            th_m, th_l, w_m, w_l = s
            spring = p.k * (th_m / p.N - th_l)                 # eq 3
            acc_m = (u - p.C_M * w_m - spring / p.N + motor(t)) / p.I_M       # eq 1
            acc_l = (spring - p.C_L * w_l - p.K_L * th_l + load(t)) / p.I_L  # eq 2
            return [w_m, w_l, acc_m, acc_l]

        edges = sorted({lo_k, hi_k} | {e for e in events if lo_k < e < hi_k})
        for lo, hi in zip(edges, edges[1:]):
            # evaluate the right-continuous profiles inside the piece, not on its left edge
            x = solve_ivp(rhs, (lo, hi), x, method='DOP853', rtol=1e-12, atol=1e-14,
                          first_step=(hi - lo) / 8).y[:, -1]
    return x


def test_motor_and_load_torques_with_late_sines_and_steps_match_the_ode():
    p = SeaParameters()
    dt, t0 = 1e-3, 0.2
    load_spec = [{'type': 'step', 'time': 0.205, 'initial': 0.1, 'final': -0.4},   # on a sample
                 {'type': 'sine', 'amplitude': 0.3, 'frequency': 40.0, 'phase': 0.7,
                  'offset': 0.05, 'start': 0.2113}]
    motor_spec = [{'type': 'step', 'time': 0.2072, 'final': 2e-3},                    # inside
                  {'type': 'sine', 'amplitude': 1e-3, 'frequency': 90.0, 'phase': 1.1,
                   'start': 0.2034}]
    x0 = [0.3, 0.01, -2.0, 0.5]
    plant = SeaPlant(p, dt, load_torque=load_spec, motor_torque=motor_spec, x0=x0, t0=t0)
    assert plant.t == t0 and plant.x.tolist() == x0
    torques = 0.02 * np.cos(np.arange(20) * 0.4)
    for u in torques:
        plant.step(u)
    load, motor = profile_from_spec(load_spec), profile_from_spec(motor_spec)
    events = load.breakpoints() + motor.breakpoints()
    assert sorted(events) == [0.2034, 0.205, 0.2072, 0.2113]
    expected = _ode_reference(p, x0, t0, dt, torques, load.value, motor.value, events)
    np.testing.assert_allclose(plant.x, expected, rtol=1e-7, atol=1e-9)
    assert plant.t == pytest.approx(t0 + 20 * dt, abs=1e-15)


def test_a_step_on_a_sample_instant_acts_from_that_period_on():
    p = SeaParameters()
    dt = 1e-3
    on_grid = SeaPlant(p, dt, load_torque={'type': 'step', 'time': 0.003, 'final': 1.0})
    for _ in range(3):
        on_grid.step(0.0)
    assert np.all(on_grid.x == 0.0)                      # nothing before 3 ms
    on_grid.step(0.0)
    # during [3, 4) ms the load torque 1 N m accelerates the load: w_l ~ dt / I_L
    assert on_grid.x[3] == pytest.approx(dt / p.I_L, rel=0.02)


def test_time_advances_without_drift():
    plant = SeaPlant(SeaParameters(), 1e-3, t0=0.5)
    for _ in range(10000):
        plant.step(0.0)
    assert plant.t == 0.5 + 10000 * 1e-3                 # exact: t0 + n dt, no summed error
    sums = 0.5
    for _ in range(10000):
        sums += 1e-3
    assert sums != plant.t                               # (repeated addition would drift)


def test_constant_torque_reaches_the_closed_form_steady_state():
    p = SeaParameters()
    u, tau_l = 1e-3, 0.02
    plant = SeaPlant(p, 0.2, load_torque=tau_l)
    for _ in range(3000):                                # 600 s: the slowest mode is ~3 s
        plant.step(u)
    # at rest: k/N (th_M/N - th_L) = u (eq 1) and k (th_M/N - th_L) = K_L th_L - tau_L (eq 2)
    theta_l = (p.N * u + tau_l) / p.K_L
    theta_m = p.N * (theta_l + p.N * u / p.k)
    np.testing.assert_allclose(plant.x, [theta_m, theta_l, 0.0, 0.0], rtol=1e-6, atol=1e-9)
    truth = plant.truth()
    assert truth['tau_spring'] == pytest.approx(p.N * u, rel=1e-6)
    assert truth['theta_m'] == pytest.approx(theta_m, rel=1e-6)
    assert truth['theta_l'] == pytest.approx(theta_l, rel=1e-6)
    assert truth['omega_m'] == pytest.approx(0.0, abs=1e-9)
    assert truth['omega_l'] == pytest.approx(0.0, abs=1e-9)
    assert plant.measure() == (pytest.approx(theta_m, rel=1e-6), pytest.approx(theta_l,
                                                                               rel=1e-6))


def test_motor_side_disturbance_shifts_the_steady_state_like_a_motor_torque():
    p = SeaParameters()
    a = SeaPlant(p, 0.01, motor_torque=1e-3)
    b = SeaPlant(p, 0.01)
    for _ in range(300):
        a.step(0.0)
        b.step(1e-3)
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=1e-15)


def test_truth_and_external_torques_now_and_at_a_given_time():
    p = SeaParameters()
    plant = SeaPlant(p, 1e-3, load_torque=Step(0.002, 0.5, 1.5),
                     motor_torque={'type': 'step', 'time': 0.001, 'final': 2e-4},
                     x0=[0.4, 0.01, 1.0, -0.5])
    truth = plant.truth()
    assert truth == {'theta_m': 0.4, 'theta_l': 0.01, 'omega_m': 1.0, 'omega_l': -0.5,
                     'tau_spring': pytest.approx(0.48 * (0.4 / 20 - 0.01)),
                     'tau_load': 0.5, 'tau_motor_disturbance': 0.0,
                     'f1': 0.0, 'f2': pytest.approx(0.5 / 0.0225)}
    assert plant.external_load_torque() == 0.5
    assert plant.external_load_torque(0.002) == 1.5
    assert plant.external_motor_torque() == 0.0
    assert plant.external_motor_torque(0.0015) == 2e-4
    plant.step(0.0)
    plant.step(0.0)
    truth = plant.truth()
    assert truth['tau_load'] == 1.5 and truth['f2'] == pytest.approx(1.5 / p.I_L)
    assert truth['tau_motor_disturbance'] == 2e-4
    assert truth['f1'] == pytest.approx(2e-4 / p.I_M)
    assert all(isinstance(v, float) for v in truth.values())


def test_noise_is_per_channel_and_zero_noise_measures_exactly():
    p = SeaParameters()
    quiet = SeaPlant(p, 1e-3, noise_std_deg=(0.0, 0.0), x0=[0.1, 0.2, 0, 0], seed=3)
    assert quiet.measure() == (0.1, 0.2)
    only_load = SeaPlant(p, 1e-3, noise_std_deg=(0.0, 5.0), seed=3)
    samples = np.array([only_load.measure() for _ in range(4000)])
    assert np.all(samples[:, 0] == 0.0)
    # std of 4000 normal samples: standard error sigma/sqrt(2n) ~ 1.1 %, 5 sigma below
    assert np.rad2deg(samples[:, 1].std()) == pytest.approx(5.0, rel=0.06)
    other_seed = SeaPlant(p, 1e-3, noise_std_deg=(0.0, 5.0), seed=4)
    assert other_seed.measure() != tuple(samples[0])


@pytest.mark.parametrize('dt', [0, -1e-3, math.inf, math.nan, '0.001', None])
def test_plant_rejects_a_bad_period(dt):
    with pytest.raises(ValueError, match='plant dt must be a finite number > 0 s'):
        SeaPlant(SeaParameters(), dt)


@pytest.mark.parametrize('noise', [(1.0,), (1.0, 1.0, 1.0), (math.nan, 0.0), (0.0, math.inf),
                                   (0.0, -0.1)])
def test_plant_rejects_bad_noise(noise):
    with pytest.raises(ValueError, match='noise_std_deg must be two finite values >= 0'):
        SeaPlant(SeaParameters(), 1e-3, noise_std_deg=noise)


def test_plant_rejects_a_non_finite_initial_state_and_torque():
    with pytest.raises(ValueError, match='initial state must be finite'):
        SeaPlant(SeaParameters(), 1e-3, x0=[0.0, math.nan, 0.0, 0.0])
    plant = SeaPlant(SeaParameters(), 1e-3)
    for bad in (math.inf, -math.inf, math.nan):
        with pytest.raises(ValueError, match='motor torque must be finite'):
            plant.step(bad)
    assert plant.t == 0.0 and np.all(plant.x == 0.0)
    plant.step(1)                                         # an int torque is fine
    assert plant.x[2] > 0.0


# -- by hand values and an independent integration (piecewise expm, solve_ivp) --------------------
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


# -- its inputs: profile objects, a column state, seeded noise, refused settings ------------------
TABLE_1 = SeaParameters()


def test_plant_takes_profile_objects_for_both_torques_and_a_column_initial_state():
    from sea_adrc_ros.core.profiles import Constant, Step
    plant = SeaPlant(TABLE_1, 1e-3, load_torque=Step(0.0, 0.0, 0.2), motor_torque=Constant(1e-4),
                     x0=np.array([[0.1], [0.0], [0.0], [0.0]]))
    assert plant.x.shape == (4,) and plant.x[0] == 0.1
    assert plant.external_motor_torque() == 1e-4 and plant.external_load_torque() == 0.2
    assert type(Constant(3).level) is float                # stored converted


def test_measurement_noise_is_the_seeded_generators_draw_added_per_channel():
    std_deg = (1.0, 3.0)
    plant = SeaPlant(TABLE_1, 1e-3, noise_std_deg=std_deg, seed=11, x0=[0.5, -0.2, 0.0, 0.0])
    draws = np.random.default_rng(11).standard_normal((3, 2)) * np.deg2rad(std_deg)
    for draw in draws:
        np.testing.assert_allclose(np.subtract(plant.measure(), [0.5, -0.2]), draw,
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize('name', ['coulomb_friction', 'command_delay'])
def test_a_negative_plant_friction_or_delay_is_named(name):
    expected = f'plant {name} must be a finite number >= 0, got -0.5'
    with pytest.raises(ValueError, match=f'^{re.escape(expected)}$'):
        SeaPlant(SeaParameters(), 1e-3, **{name: -0.5})
