"""Core (no ROS): discretization and pole placement against scipy, closed forms and hand values."""
import math

import numpy as np
import pytest
from scipy.signal import cont2discrete, place_poles
from sea_adrc_ros.core import design
from sea_adrc_ros.core.design import (acker, char_poly, check_poles, delta_pole, DesignError,
                                      place_observer, place_observer_structured, zoh, zoh_delta)

RNG = np.random.default_rng(20210601)
A3 = np.array([[-1.0, 2.0, 0.0], [0.5, -3.0, 1.0], [0.0, 0.3, -0.2]])
B32 = np.array([[1.0, 0.0], [0.0, 2.0], [0.5, -1.0]])


@pytest.mark.parametrize('dt', [1e-3, 0.05])
def test_zoh_is_scipys_zoh_with_several_inputs(dt):
    Phi, Gamma = zoh(A3, B32, dt)
    Ad, Bd, _, _, _ = cont2discrete((A3, B32, np.eye(3), np.zeros((3, 2))), dt, method='zoh')
    np.testing.assert_allclose(Phi, Ad, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(Gamma, Bd, rtol=1e-12, atol=1e-15)
    assert Gamma.shape == (3, 2)


def test_zoh_of_a_double_integrator_and_a_scalar_by_hand():
    dt = 0.1
    Phi, Gamma = zoh([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], dt)   # B as a flat list
    np.testing.assert_allclose(Phi, [[1.0, dt], [0.0, 1.0]], atol=1e-15)
    np.testing.assert_allclose(Gamma, [[dt ** 2 / 2], [dt]], rtol=1e-14)
    phi, gamma = zoh(-2.0, 3.0, dt)                               # 1x1: e^(-2dt), 3(1-e^-2dt)/2
    assert phi[0, 0] == pytest.approx(math.exp(-0.2), rel=1e-14)
    assert gamma[0, 0] == pytest.approx(1.5 * (1.0 - math.exp(-0.2)), rel=1e-13)


def test_zoh_delta_by_hand_and_against_zoh():
    dt = 0.1
    Delta, Gamma = zoh_delta([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], dt)
    np.testing.assert_allclose(Delta, [[0.0, 1.0], [0.0, 0.0]], atol=1e-15)  # exact for chains
    np.testing.assert_allclose(Gamma, [[dt ** 2 / 2], [dt]], rtol=1e-14)
    Delta, Gamma = zoh_delta(-2.0, [3.0], dt)
    assert Delta[0, 0] == pytest.approx(math.expm1(-0.2) / dt, rel=1e-14)
    assert Gamma[0, 0] == pytest.approx(1.5 * -math.expm1(-0.2), rel=1e-13)
    Phi, Gamma_z = zoh(A3, B32, 0.02)
    Delta, Gamma_d = zoh_delta(A3, B32, 0.02)
    np.testing.assert_allclose(np.eye(3) + 0.02 * Delta, Phi, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Gamma_d, Gamma_z, rtol=1e-12, atol=1e-15)


def test_acker_places_distinct_poles_like_scipy_and_a_repeated_pole_exactly():
    B = np.array([[0.0], [0.0], [1.0]])
    poles = [-1.0, -2.0, -3.0]
    K = acker(A3, B, poles)
    assert K.shape == (1, 3)
    np.testing.assert_allclose(K, place_poles(A3, B, poles).gain_matrix, rtol=1e-9)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A3 - B @ K).real), [-3, -2, -1],
                               rtol=1e-9)
    # double integrator, both poles at -w: K = [w^2, 2w] (the binomial gains)
    K = acker([[0.0, 1.0], [0.0, 0.0]], [0.0, 1.0], [-5.0, -5.0])
    np.testing.assert_allclose(K, [[25.0, 10.0]], rtol=1e-12)


def test_acker_reports_an_unreachable_pair_as_a_design_error():
    with pytest.raises(DesignError, match='pole placement failed'):
        acker(np.diag([-1.0, -2.0]), [[1.0], [0.0]], [-3.0, -4.0])
    assert issubclass(DesignError, ValueError)


def test_place_observer_is_the_dual_placement():
    C = np.array([[1.0, 0.0, 0.0]])
    L = place_observer(A3, C, [-4.0, -5.0, -6.0])
    assert L.shape == (3, 1)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A3 - L @ C).real), [-6, -5, -4],
                               rtol=1e-9)
    L2 = place_observer(A3, [1.0, 0.0, 0.0], [-4.0, -5.0, -6.0])     # C as a flat row
    np.testing.assert_allclose(L2, L)


def test_char_poly_and_the_faddeev_leverrier_recursion():
    companion = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])
    np.testing.assert_allclose(char_poly(companion), [1.0, 6.0, 11.0, 6.0], rtol=1e-12)
    M = RNG.standard_normal((5, 5))
    np.testing.assert_allclose(design._faddeev_leverrier(M), np.poly(M), rtol=1e-9,
                               atol=1e-12)
    np.testing.assert_allclose(design._faddeev_leverrier(companion), [1, 6, 11, 6],
                               rtol=1e-14)
    assert char_poly(np.array([[0.0, -1.0], [1.0, 0.0]])).dtype == float   # s^2 + 1, real


def _two_channel_model():
    """Two coupled double integrators, both positions measured (a 4-state, 2-output model)."""
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-2.0, -0.1, 1.0, 0.0],
                  [0.0, 0.0, 0.0, 1.0], [0.5, 0.0, -1.5, -0.3]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    return A, C


def test_structured_placement_reaches_the_target_and_keeps_fixed_entries():
    A, C = _two_channel_model()
    poles = [-8.0] * 4
    L0 = np.zeros((4, 2))
    L0[:2, 0] = [16.0, 64.0]          # per-channel guesses
    L0[2:, 1] = [16.0, 64.0]
    L0[1, 1] = 1.0                    # coupling-cancelling constants, kept fixed
    L0[3, 0] = 0.5
    free = np.zeros((4, 2), dtype=bool)
    free[:2, 0] = free[2:, 1] = True
    L = place_observer_structured(A, C, poles, free, L0)
    np.testing.assert_array_equal(L[~free], L0[~free])
    np.testing.assert_allclose(np.poly(A - L @ C), np.poly(poles), rtol=1e-9)
    # with the couplings cancelled the channels are independent: closed-form binomial gains
    # of (s + 8)^2 on each channel s^2 + 0.1 s + 2 and s^2 + 0.3 s + 1.5 (to ~sqrt of the
    # solver's 1e-13: a product of two equal quadratics is a double root of the equations)
    np.testing.assert_allclose(L[:2, 0], [16.0 - 0.1, 64.0 - 2.0 - 0.1 * (16.0 - 0.1)],
                               rtol=1e-5)
    np.testing.assert_allclose(L[2:, 1], [16.0 - 0.3, 64.0 - 1.5 - 0.3 * (16.0 - 0.3)],
                               rtol=1e-5)


def test_structured_placement_that_cannot_converge_is_a_design_error():
    A, C = _two_channel_model()
    free = np.zeros((4, 2), dtype=bool)
    free[0, 0] = True                 # one free gain cannot set four coefficients
    with pytest.raises(DesignError, match='structured observer placement did not converge: '
                                          'normalized characteristic polynomial off by'):
        place_observer_structured(A, C, [-8.0] * 4, free, np.zeros((4, 2)))
    good = np.zeros((4, 2))
    good[:2, 0], good[2:, 1] = [16.0, 64.0], [16.0, 64.0]
    with pytest.raises(DesignError, match='did not converge'):
        place_observer_structured(A, C, [-8.0] * 4, np.ones((4, 2), dtype=bool), good,
                                  max_iterations=0)


def _companion(coefficients):
    """Companion matrix of the monic polynomial ``s^n + c[0] s^(n-1) + ... + c[n-1]``."""
    n = len(coefficients)
    M = np.eye(n, k=1)
    M[-1, :] = -np.asarray(coefficients[::-1], float)
    return M


def test_check_poles_returns_the_eigenvalues_of_a_correct_placement():
    M = _companion([3.0, 3.0, 1.0])                     # (s + 1)^3
    eig = check_poles(M, [-1.0] * 3, 'chain')
    assert eig.shape == (3,)
    np.testing.assert_allclose(eig, -1.0, atol=1e-4)
    distinct = _companion([3.0, 2.0])                   # (s + 1)(s + 2)
    np.testing.assert_allclose(np.sort(check_poles(distinct, [-2.0, -1.0], 'pair').real),
                               [-2.0, -1.0], rtol=1e-12)


def test_check_poles_rejects_a_wrong_polynomial_naming_what():
    with pytest.raises(DesignError, match=r'my ESO: characteristic polynomial off by 1 '
                                          r'\(relative\)'):
        check_poles(_companion([3.0, 2.0]), [-1.0, -1.0], 'my ESO')   # s^2+3s+2 vs +2s+1
    with pytest.raises(DesignError, match='characteristic polynomial off'):
        check_poles(_companion([2.0, 1.0 + 2e-7]), [-1.0, -1.0], 'x')  # just over 1e-7
    check_poles(_companion([2.0, 1.0 + 1e-15]), [-1.0, -1.0], 'x')     # rounding is fine


def test_check_poles_rejects_split_eigenvalues_that_the_polynomial_test_misses():
    # (s + 1)^2 + 5e-8 passes the coefficient test (< 1e-7) but its roots -1 +- 2.2e-4 j are
    # far outside the splitting radius of an exactly placed double pole (~ 20 sqrt(eps))
    M = _companion([2.0, 1.0 + 5e-8])
    with pytest.raises(DesignError, match=r'x: eigenvalue 0.000224 away from its target'):
        check_poles(M, [-1.0, -1.0], 'x')


def test_check_poles_stability_continuous_and_delta():
    with pytest.raises(DesignError, match='unstable eigenvalues'):
        check_poles(np.array([[0.5]]), [0.5], 'x')
    with pytest.raises(DesignError, match='unstable eigenvalues'):
        check_poles(np.array([[0.0]]), [0.0], 'x')                 # on the axis: unstable
    check_poles(np.array([[-25.0]]), [-25.0], 'x')                 # stable in s
    with pytest.raises(DesignError, match='unstable'):
        check_poles(np.array([[-25.0]]), [-25.0], 'x', dt=0.1)     # z = 1 - 2.5 = -1.5
    with pytest.raises(DesignError, match='unstable'):
        check_poles(np.array([[-20.0]]), [-20.0], 'x', dt=0.1)     # z = -1: on the circle
    check_poles(np.array([[-19.0]]), [-19.0], 'x', dt=0.1)         # z = -0.9


def test_check_poles_scales_its_tolerance_with_the_pole_radius():
    w = 1e4                                                   # (s + w)^2, coefficients ~1e8
    M = _companion([2 * w, w ** 2])
    check_poles(M, [-w, -w], 'fast')
    slow = _companion([2e-3, 1e-6])                            # (s + 1e-3)^2
    check_poles(slow, [-1e-3, -1e-3], 'slow')
    with pytest.raises(DesignError, match='away from its target'):
        check_poles(_companion([2e-3, 1e-6 + 1e-12]), [-1e-3, -1e-3], 'slow')


@pytest.mark.parametrize('omega,dt', [(40.0, 1e-3), (300.0, 4e-3), (1.0, 1.0)])
def test_delta_pole_is_the_image_of_minus_omega(omega, dt):
    assert delta_pole(omega, dt) == pytest.approx((math.exp(-omega * dt) - 1.0) / dt,
                                                  rel=1e-12)
    assert 1.0 + dt * delta_pole(omega, dt) == pytest.approx(math.exp(-omega * dt), rel=1e-12)
