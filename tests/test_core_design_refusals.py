"""
Core (no ROS): what the designs refuse to build, each by its one-line message.

``design_dob``'s Q-filter cutoff and ``design_eso``'s form, bandwidth and period (both against
the Nyquist frequency of the rate), ``extend``'s orders, the channel split of coupled or
scaled outputs, eq 36's full compensation without the derivative states or without the
input relative degree, and a sampled closed loop that is only mildly unstable.
"""
import math

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SeaParameters

P = SeaParameters()


def test_design_dob_checks_its_cutoff_itself():
    from sea_adrc_ros.core.laws import design_dob
    assert design_dob(P, 0.5, 1e-3).omega_q == 0.5            # a slow Q-filter is fine
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(DesignError, match=r'^Q-filter cutoff must be > 0 rad/s, got '):
            design_dob(P, bad, 1e-3)
    with pytest.raises(DesignError, match=r'^Q-filter cutoff 3141.6 rad/s is beyond the Nyquist '
                                          r'frequency 3141.6 rad/s of the 1000 Hz rate$'):
        design_dob(P, 3141.6, 1e-3)
    with pytest.raises(DesignError, match='beyond the Nyquist'):
        design_dob(P, math.pi / 2e-3, 2e-3)                    # exactly at Nyquist
    design_dob(P, 0.999 * math.pi / 2e-3, 2e-3)


def test_design_eso_checks_its_own_arguments():
    from sea_adrc_ros.core.observers import design_eso, extend
    model = extend([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                   (1,), ('x', 'v'), ('u',), ('x',), ('f',))
    with pytest.raises(DesignError, match=r"^ESO form must be one of \('current', "
                                          r"'predictor'\), got 'future'$"):
        design_eso(model, 40.0, 1e-3, 'future')
    for bad in (0.0, -1.0, math.nan):
        with pytest.raises(DesignError, match=r'^observer bandwidth must be > 0 rad/s, got '):
            design_eso(model, bad, 1e-3)
        with pytest.raises(DesignError, match=r'^sample period must be > 0 s, got '):
            design_eso(model, 40.0, bad)
    with pytest.raises(DesignError, match=r'^observer bandwidth 4000.0 rad/s is beyond the '
                                          r'Nyquist frequency 3141.6 rad/s of the 1000 Hz '
                                          r'rate$'):
        design_eso(model, 4000.0, 1e-3)
    eso = design_eso(model, 40.0, 1e-3, 'predictor')
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(eso.Phi - eso.L_pred @ model.C)),
                               math.exp(-0.04), rtol=1e-4)


def test_design_eso_bandwidth_edges_and_extend_orders():
    from sea_adrc_ros.core.observers import design_eso, extend
    model = extend([[0.0, 1.0], [0.0, 0.0]], [[0.0], [1.0]], [[0.0], [1.0]], [[1.0, 0.0]],
                   (1,), ('x', 'v'), ('u',), ('x',), ('f',))
    eso = design_eso(model, 0.5, 1e-3)                        # a slow observer is fine
    np.testing.assert_allclose(np.abs(np.linalg.eigvals(eso.Phi - eso.L_pred @ model.C)),
                               math.exp(-0.5e-3), rtol=1e-6)
    with pytest.raises(DesignError, match='beyond the Nyquist'):
        design_eso(model, 2 * math.pi, 0.5)                  # omega dt = pi exactly
    with pytest.raises(ValueError, match=r'^need one extension order >= 1 per disturbance '
                                         r'column, got \(0,\)$'):
        extend([[0.0]], [[1.0]], [[1.0]], [[1.0]], (0,), ('x',), ('u',), ('x',), ('f',))


def test_split_channel_refuses_channels_coupled_through_unmeasured_states():
    from sea_adrc_ros.core.observers import extend, split_channel
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 3] = -0.5                                   # motor acceleration from load velocity
    model = extend(A, [[0.0], [0.0], [1.0], [0.0]], [[0, 0], [0, 0], [1, 0], [0, 1]],
                   [[1, 0, 0, 0], [0, 1, 0, 0]], (1, 1), ('a', 'b', 'c', 'd'), ('u',),
                   ('a', 'b'), ('f1', 'f2'), (0, 1, 0, 1))
    with pytest.raises(DesignError, match=r'^channels are coupled through unmeasured states; '
                                          r'they cannot be split$'):
        split_channel(model, 0)


def test_channel_outputs_must_measure_one_state_with_unit_gain():
    from sea_adrc_ros.core.observers import extend, split_channel
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    for C in ([[2, 0, 0, 0], [0, 1, 0, 0]], [[1, 1, 0, 0], [0, 1, 0, 0]]):
        model = extend(A, [[0.0], [0.0], [1.0], [0.0]], [[0, 0], [0, 0], [1, 0], [0, 1]],
                       C, (1, 1), ('a', 'b', 'c', 'd'), ('u',), ('a', 'b'), ('f1', 'f2'),
                       (0, 1, 0, 1))
        with pytest.raises(DesignError, match=r'^output a must measure one state directly for '
                                              r'the channel structure, got C row'):
            split_channel(model, 1)


def test_a_full_compensation_without_the_derivative_states_is_rejected():
    """u_d of eq 36 needs f2' and f2'': an observer with f2 alone cannot give them."""
    from sea_adrc_ros.core import variants
    cfg = ControllerConfig.default('position', variant='gpio')
    with pytest.raises(DesignError, match=r'^u_d needs disturbance derivatives \[\(1, 1\), '
                                          r'\(1, 2\)\] that this observer does not estimate$'):
        variants._design_position_generalized(cfg, (1, 1), False)
    design = variants._design_position_generalized(cfg, (1, 1), True)   # steady: fine
    assert set(design.info['u_d']) == {'f1', 'f2'}


def test_u_d_needs_the_input_relative_degree_to_be_the_order():
    """Eq 36 holds only if C A^i B_u = 0 for i < n - 1 (relative degree n)."""
    from sea_adrc_ros.core.laws import disturbance_compensation
    A = np.eye(3, k=1)                                       # triple integrator, y = x1
    C = np.array([[1.0, 0.0, 0.0]])
    B_f = np.array([[0.0], [0.0], [1.0]])
    for B_u in ([0.0, 1e6, 0.0], [1.0, 0.0, 0.0]):          # relative degree 2, then 1
        with pytest.raises(DesignError, match=r'^u_d of eq 36 needs the input relative degree '
                                              r'to equal the order 3; Markov parameters'):
            disturbance_compensation(A, np.array(B_u), B_f, C, np.zeros(3))
    # a Markov parameter below 1e-12 of the largest counts as zero: relative degree 2 here
    A2 = np.eye(2, k=1)
    D = disturbance_compensation(A2, np.array([1e-12, 1e3]), np.array([[0.0], [1.0]]),
                                 np.array([[1.0, 0.0]]), np.zeros(2))
    # y'' = x2' = 1e3 u + f: u_d = -f/1e3 cancels f
    np.testing.assert_allclose(D, [[-1e-3, 0.0]], atol=1e-15)
    with pytest.raises(DesignError, match='relative degree'):
        disturbance_compensation(A2, np.array([1e-8, 1e3]), np.array([[0.0], [1.0]]),
                                 np.array([[1.0, 0.0]]), np.zeros(2))


def test_a_mildly_unstable_sampled_loop_is_rejected_too():
    """ELADRC at 25 Hz: spectral radius about 1.5 (at 20 Hz it is 2.4), at 30 Hz stable."""
    with pytest.raises(DesignError, match=r'the nominal closed loop is unstable \(spectral '
                                          r'radius 1\.5'):
        make_controller(ControllerConfig.default('position', variant='eladrc', rate=25.0))
    assert make_controller(ControllerConfig.default('position', variant='eladrc',
                                                    rate=30.0)).nominal_spectral_radius < 1.0
