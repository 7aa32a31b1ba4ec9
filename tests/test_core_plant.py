"""Core (no ROS): the exact ZOH plant against solve_ivp, closed-form steady states, its truth."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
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
