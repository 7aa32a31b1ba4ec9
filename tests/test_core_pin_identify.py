"""
Core (no ROS): identify's frequency and time responses pinned on small synthetic signals.

Written against the mutation run's survivors in ``core/identify.py`` (docs/testing.md); fast
(no fit): the H1 estimate of a pure gain on a sine (by hand: the gain, coherence 1), its
default Welch segment and a torque without power (H = 0, not NaN); the model's FRF and the
simulated angles against an independent discretisation (``scipy.signal.cont2discrete``,
``scipy.signal.dlsim``), with inputs shaped or typed other than the plain float vector.
"""
import math

import numpy as np
import pytest
from scipy import signal
from sea_adrc_ros.core.identify import (excitation_band, frequency_response,
                                        IdentificationData, model_frequency_response,
                                        simulate_angles, spring_resonance)
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.params import SeaParameters

# a plant of round numbers (eigenvalues of order 1 to 10 rad/s)
P = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.1, C_L=0.3, K_L=0.4, k=3.0, N=2.0)


def _discrete(dt):
    """Return ``(Phi, Gamma, C)`` of the ZOH model by scipy's own discretisation."""
    m = state_space(P)
    Phi, Gamma, C, _, _ = signal.cont2discrete((m.A, m.B_u, m.C, np.zeros((2, 1))), dt,
                                               method='zoh')
    return Phi, Gamma, C


def _sine_data(samples, dt=1e-3):
    """Return data of a 50 Hz sine torque (mean 0.3 N m), theta_m = 2 u, theta_l = -0.5 u."""
    t = np.arange(samples) * dt
    u = 0.3 + np.sin(2.0 * math.pi * 50.0 * t)
    return IdentificationData(dt, u, 2.0 * u + 1.0, -0.5 * u)


# -- frequency_response ---------------------------------------------------------------------
def test_frequency_response_of_a_pure_gain_is_the_gain_with_coherence_one():
    f, H, coherence = frequency_response(_sine_data(5000))
    # default segment min(T, 4096) = 4096 samples at 1 kHz: 2049 bins 1000/4096 Hz apart
    assert f.size == 2049 and f[1] == pytest.approx(1000.0 / 4096, rel=1e-12)
    assert H.dtype == np.complex128 and H.shape == (2049, 2)
    band = slice(int(45 * 4.096), int(55 * 4.096))          # the sine's bins (elsewhere 0/0)
    np.testing.assert_allclose(H[band, 0], 2.0, rtol=1e-9)
    np.testing.assert_allclose(H[band, 1], -0.5, rtol=1e-9)
    np.testing.assert_allclose(coherence[band], 1.0, rtol=1e-9)


def test_frequency_response_default_segment_is_the_record_when_shorter_than_4096():
    f, H, _ = frequency_response(_sine_data(1000))
    assert f.size == 501 and f[1] == pytest.approx(1.0, rel=1e-12)
    assert H.shape == (501, 2)


def test_frequency_response_takes_the_given_segment_length():
    f, H, coherence = frequency_response(_sine_data(5000), nperseg=500)
    assert f.size == 251 and f[1] == pytest.approx(2.0, rel=1e-12)
    assert H.shape == coherence.shape == (251, 2)
    np.testing.assert_allclose(H[24:27, 0], 2.0, rtol=1e-9)     # 48 to 52 Hz


def test_frequency_response_of_a_constant_torque_is_zero_not_nan():
    # no torque power at any frequency: H = P_uy/P_uu is taken as 0 (P_uu = 0 -> inf)
    t = np.arange(512) * 1e-3
    data = IdentificationData(1e-3, np.full(512, 0.5), np.sin(20.0 * t), np.cos(30.0 * t))
    with np.errstate(invalid='ignore', divide='ignore'):   # the coherence is 0/0 there
        _, H, _ = frequency_response(data)
    assert np.array_equal(H, np.zeros((257, 2), dtype=complex))


# -- model_frequency_response ---------------------------------------------------------------
def test_model_frequency_response_against_cont2discrete_in_double_precision():
    # a float32 frequency grid is evaluated in double precision (as its float64 values)
    dt = 0.01
    f32 = np.array([0.1, 0.37, 1.3, 7.7, 31.0], dtype=np.float32)
    Phi, Gamma, C = _discrete(dt)
    expected = np.array([(C @ np.linalg.solve(np.exp(2j * np.pi * f * dt) * np.eye(4) - Phi,
                                              Gamma))[:, 0] for f in f32.astype(float)])
    got = model_frequency_response(P, dt, f32)
    assert got.dtype == np.complex128 and got.shape == (5, 2)
    np.testing.assert_allclose(got, expected, rtol=1e-11, atol=0)


# -- simulate_angles ------------------------------------------------------------------------
def test_simulate_angles_against_dlsim_with_column_shaped_torque_and_state():
    # a (T, 1) torque and a (4, 1) initial state are flattened as the docstring's (T,), (4,)
    dt = 0.05
    u = np.array([0.0, 1.0, 1.0, -0.5, 2.0, 0.0, 0.0, 0.3, -1.0, 0.0])
    x0 = np.array([0.2, -0.1, 0.5, 0.3])
    Phi, Gamma, C = _discrete(dt)
    _, expected, _ = signal.dlsim((Phi, Gamma, C, np.zeros((2, 1)), dt), u, x0=x0)
    got = simulate_angles(P, dt, u[:, None], x0=x0[:, None])
    assert got.shape == (10, 2)
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got[0], [0.2, -0.1], rtol=0, atol=1e-15)   # y_0 = C x_0


# -- spring_resonance, excitation_band ------------------------------------------------------
def test_spring_resonance_by_hand():
    # sqrt(k (1/(N^2 I_M) + 1/I_L))/(2 pi) = sqrt(3 (1/2 + 1/2))/(2 pi)
    assert spring_resonance(P) == pytest.approx(math.sqrt(3.0) / (2.0 * math.pi), rel=1e-14)


def test_excitation_band_of_a_pure_sine_is_its_bin():
    # a 50 Hz sine on exact bins (T = 2000 at 1 kHz: one segment, bins 0.5 Hz apart): the
    # Hann window spreads it over 49.5, 50 and 50.5 Hz in power 1 : 4 : 1, so 1 % tails
    # leave the band at the outer bins, and 20 % tails (fraction 0.6) at the centre one
    t = np.arange(2000) * 1e-3
    u = 0.7 + np.sin(2.0 * math.pi * 50.0 * t)
    assert excitation_band(u, 1e-3) == (49.5, 50.5)
    assert excitation_band(u, 1e-3, fraction=0.6) == (50.0, 50.0)
    assert excitation_band(np.full(100, 0.7), 1e-3) == (0.0, 0.0)    # no power
