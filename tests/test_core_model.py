"""Core (no ROS): parameters, state-space model, canonical form, exact plant stepping."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import ss2tf
from sea_adrc_ros.core.design import zoh, zoh_delta
from sea_adrc_ros.core.model import canonical_form, state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import Piecewise, profile_from_spec, Sine, Step


def test_table_1_and_the_ratios_the_paper_states():
    p = SeaParameters()
    assert (p.I_M, p.I_L, p.C_M, p.C_L, p.K_L, p.k, p.N) == (
        5.25e-6, 0.0225, 4.5356e-6, 0.4697, 0.16, 0.48, 20.0)
    assert p.inertia_ratio == pytest.approx(10.71, abs=5e-3)      # §5.1
    assert p.damping_ratio == pytest.approx(258.89, abs=1e-2)   # 258.896, truncated
    assert 1 / p.I_M == pytest.approx(190476, abs=1)               # §5.1 b
    assert canonical_form(p)[1] == pytest.approx(203174.6, abs=0.1)  # §5.2 b


@pytest.mark.parametrize('field,value,words', [
    ('I_M', 0.0, 'I_M must be > 0'), ('k', -1.0, 'k must be > 0'),
    ('C_L', -0.1, 'C_L must be >= 0'), ('N', math.nan, 'N must be finite'),
    ('I_L', math.inf, 'I_L must be finite'), ('K_L', 'x', 'K_L must be a number'),
])
def test_invalid_parameters_are_rejected_naming_the_field(field, value, words):
    with pytest.raises(ValueError, match=words):
        SeaParameters(**{field: value})


def test_unknown_parameter_key_is_rejected():
    with pytest.raises(ValueError, match='unknown SEA parameter'):
        SeaParameters.from_mapping({'J_M': 1.0})


def test_canonical_form_transfer_function_equals_state_space():
    for p in (SeaParameters(), SeaParameters(I_L=2.25, C_M=1e-4, K_L=0.0)):
        m = state_space(p)
        num, den = ss2tf(m.A, m.B_u, m.C[1:2], np.zeros((1, 1)))
        a, b = canonical_form(p)
        np.testing.assert_allclose(den, np.concatenate([[1.0], a[::-1]]), rtol=1e-10,
                                   atol=1e-12)
        np.testing.assert_allclose(num[0], [0, 0, 0, 0, b], rtol=1e-10, atol=1e-9 * b)


@pytest.mark.parametrize('dt', [1e-3, 5e-3])
def test_discretization_keeps_the_dc_gain(dt):
    m = state_space(SeaParameters())
    Phi, Gamma = zoh(m.A, m.B_u, dt)
    continuous = -np.linalg.solve(m.A, m.B_u)
    discrete = np.linalg.solve(np.eye(4) - Phi, Gamma)
    np.testing.assert_allclose(discrete, continuous, rtol=1e-8, atol=1e-9)
    Delta, Gamma_d = zoh_delta(m.A, m.B_u, dt)
    np.testing.assert_allclose(np.eye(4) + dt * Delta, Phi, atol=1e-12)
    np.testing.assert_allclose(Gamma_d, Gamma, rtol=1e-10)


def _reference_trajectory(p, torques, dt, load):
    m = state_space(p)
    x = np.zeros(4)
    for k, u in enumerate(torques):
        def rhs(t, x, u=u):
            return m.A @ x + m.B_u[:, 0] * u + np.array([0, 0, 0, load(t) / p.I_L])
        edges = sorted({k * dt, (k + 1) * dt}
                       | {b for b in (0.0105,) if k * dt < b < (k + 1) * dt})
        for lo, hi in zip(edges, edges[1:]):
            x = solve_ivp(rhs, (lo, hi), x, method='DOP853', rtol=1e-12, atol=1e-14).y[:, -1]
    return x


def test_plant_steps_exactly_with_sine_and_step_loads_inside_a_period():
    p = SeaParameters()
    dt = 1e-3
    spec = [{'type': 'sine', 'amplitude': 4.0, 'frequency': 3.0},
            {'type': 'step', 'time': 0.0105, 'final': 1.0}]
    plant = SeaPlant(p, dt, load_torque=spec)
    torques = 0.01 * np.sin(np.arange(40) * 0.3)
    for u in torques:
        plant.step(u)
    profile = profile_from_spec(spec)
    expected = _reference_trajectory(p, torques, dt, profile.value)
    np.testing.assert_allclose(plant.x, expected, rtol=1e-8, atol=1e-10)
    assert plant.t == pytest.approx(0.04, abs=1e-15)


def test_measurement_noise_is_seeded_and_in_degrees():
    a = SeaPlant(SeaParameters(), 1e-3, noise_std_deg=(1.14, 2.0), seed=7)
    b = SeaPlant(SeaParameters(), 1e-3, noise_std_deg=(1.14, 2.0), seed=7)
    samples = np.array([a.measure() for _ in range(20000)])
    assert samples[:5].tolist() == [list(b.measure()) for _ in range(5)]
    n, sigma = len(samples), np.deg2rad([1.14, 2.0])     # bounds: 4 standard errors
    np.testing.assert_allclose(samples.std(axis=0) / sigma, 1.0, atol=4 / np.sqrt(2 * n))
    assert np.all(np.abs(samples.mean(axis=0)) < 4 * sigma / np.sqrt(n))


def test_plant_rejects_bad_inputs():
    with pytest.raises(ValueError, match='dt'):
        SeaPlant(SeaParameters(), 0.0)
    plant = SeaPlant(SeaParameters(), 1e-3)
    with pytest.raises(ValueError, match='finite'):
        plant.step(math.nan)
    with pytest.raises(ValueError, match='noise'):
        SeaPlant(SeaParameters(), 1e-3, noise_std_deg=(-1.0, 0.0))


def test_profiles():
    assert Step(3.0, 0.0, 1.0).value(2.999) == 0.0 and Step(3.0, 0.0, 1.0).value(3.0) == 1.0
    assert Sine(4.0, 3.0).value(0.5) == pytest.approx(4 * math.sin(1.5))
    staircase = Piecewise(((0.0, 1.0), (1.0, 2.0)))
    ramp = Piecewise(((0.0, 1.0), (1.0, 2.0)), 'linear')
    assert staircase.value(0.5) == 1.0 and ramp.value(0.5) == 1.5 and ramp.value(9) == 2.0
    total = profile_from_spec([1.5, {'type': 'step', 'time': 1, 'final': 2}])
    assert total.value(0.0) == 1.5 and total.value(1.0) == 3.5
    with pytest.raises(ValueError, match='profile type'):
        profile_from_spec({'type': 'square'})
    with pytest.raises(ValueError, match='unknown field'):
        profile_from_spec({'type': 'step', 'tme': 1})
    with pytest.raises(ValueError, match='increase'):
        Piecewise(((1.0, 0.0), (0.5, 1.0)))
