"""
Core (no ROS): the robustness scan's ZOH stack and its one-parameter wrapper, pinned.

Written against the survivors of the mutation run's expensive end (docs/testing.md). Every
test plant of the suite has four eigenvalues well away from zero, so the branch of
:func:`lti._zoh_stack` for ``|lambda dt| < 1e-8`` (a plant with a free rigid-body mode,
``K_L = 0``) never ran. Here diagonal stacks have closed-form ZOHs
(``Phi = exp(lambda dt)``, ``Gamma = b (exp(lambda dt) - 1)/lambda``, ``b dt`` at 0), and
the free plant is compared with ``scipy.linalg.expm`` of the augmented matrix.
"""
from dataclasses import replace
import math
from pathlib import Path
import warnings

from closed_loop import closed_loop as oracle_loop
import numpy as np
import pytest
from scipy.linalg import expm
from sea_adrc_ros.core import lti
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.model import SeaParameters, state_space
from sea_adrc_ros.core.scenario import load_scenario

DT = 1e-3
SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


def exact_diagonal_zoh(eigenvalues, b, dt):
    """Closed-form ZOH of ``x' = diag(eigenvalues) x + b u``, with ``math.expm1``."""
    phi = np.diag([math.exp(v * dt) for v in eigenvalues])
    gamma = np.array([bi * (dt if v == 0.0 else math.expm1(v * dt) / v)
                      for v, bi in zip(eigenvalues, b)])
    return phi, gamma


def augmented_zoh(A, b, dt):
    """ZOH from ``expm([[A, b], [0, 0]] dt)`` (Van Loan), independent of eigenvectors."""
    n = A.shape[0]
    big = np.zeros((n + 1, n + 1))
    big[:n, :n] = A
    big[:n, n] = b
    e = expm(big * dt)
    return e[:n, :n], e[:n, n]


def assert_stack_matches_van_loan(stack, b, rtol, atol_phi, atol_gamma):
    """Check :func:`lti._zoh_stack` of ``stack`` (n, 4, 4) against :func:`augmented_zoh`."""
    with warnings.catch_warnings():
        warnings.simplefilter('error')       # no division by a zero eigenvalue either
        Phi, Gamma = lti._zoh_stack(stack, b, DT)
    for i in range(len(stack)):
        phi, gamma = augmented_zoh(stack[i], b, DT)
        np.testing.assert_allclose(Phi[i], phi, rtol=rtol, atol=atol_phi)
        np.testing.assert_allclose(Gamma[i], gamma, rtol=rtol, atol=atol_gamma)


@pytest.mark.parametrize('eigenvalues', [
    (0.0, -20.0, -0.3, -700.0),          # an exact zero: the guarded branch alone
    (-5e-6, 0.0, -20.0, 3.0),            # |lambda dt| = 5e-9: the series 1 + x/2 matters
    (-900.0, -19.8, -0.35, 2e-6),        # every mode of the large branch but one tiny one
])
def test_zoh_stack_of_diagonal_systems_matches_the_closed_form(eigenvalues):
    b = np.array([1.0, -2.0, 0.5, 3.0])
    A = np.stack([np.diag(eigenvalues), np.diag(eigenvalues[::-1])])
    with warnings.catch_warnings():
        # the guard exists so that a zero eigenvalue divides nothing by zero
        warnings.simplefilter('error')
        Phi, Gamma = lti._zoh_stack(A, b, DT)
    for i, values in enumerate((eigenvalues, eigenvalues[::-1])):
        phi, gamma = exact_diagonal_zoh(values, b, DT)
        np.testing.assert_allclose(Phi[i], phi, rtol=1e-14, atol=0)
        # tiny modes: the series differs from dt by |x|/2 = 2.5e-9 relative; the error of
        # a wrong coefficient is of that order, far above rounding
        np.testing.assert_allclose(Gamma[i], gamma, rtol=1e-13, atol=0)


def test_zoh_stack_of_a_plant_with_a_free_rigid_body_mode_matches_van_loan():
    free = SeaParameters(K_L=0.0)            # load not tied to ground: one eigenvalue 0
    A = state_space(free).A
    values = np.linalg.eigvals(A)
    assert np.min(np.abs(values)) < 1e-9 < np.sort(np.abs(values))[1]
    b = state_space(free).B_u[:, 0]
    stack = np.stack([A, state_space(SeaParameters()).A])
    assert_stack_matches_van_loan(stack, b, rtol=1e-9, atol_phi=1e-12, atol_gamma=1e-15)


def test_stable_factor_range_passes_its_options_on():
    scenario = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
    controller = SeaController(scenario.controller_config('model_eso'))
    wide = lti.stable_factor_range(controller, scenario.plant, 'k')
    narrow = lti.stable_factor_range(controller, scenario.plant, 'k', search=(0.9, 1.1),
                                     steps_per_decade=4)
    # the default search reaches past +-10 %: the narrow one stops at its own limits
    assert wide[0] < 0.9 and wide[1] > 1.1
    assert narrow == [0.9, 1.1]
    assert narrow == lti.stable_factor_ranges(controller, scenario.plant, ('k',),
                                              search=(0.9, 1.1))['k']


def test_zoh_stack_of_a_defective_matrix_takes_the_direct_zoh():
    # a Jordan block: the eigenvectors are parallel, V^-1 is useless, and the stack must
    # fall back to the per-matrix ZOH (condition number above 1e6)
    jordan = np.array([[-20.0, 1.0, 0.0, 0.0],
                       [0.0, -20.0, 0.0, 0.0],
                       [0.0, 0.0, -3.0, 0.0],
                       [0.0, 0.0, 0.0, 0.0]])
    b = np.array([0.5, 1.0, -1.0, 2.0])
    stack = np.stack([np.diag([-1.0, -2.0, -3.0, -4.0]), jordan])
    assert_stack_matches_van_loan(stack, b, rtol=1e-12, atol_phi=1e-15, atol_gamma=1e-18)


def test_plant_stack_names_the_parameters_it_can_scale():
    with pytest.raises(ValueError, match=r"^robustness factor of 'C_L': I_L or k$"):
        lti._plant_stack(SeaParameters(), 'C_L', np.array([1.0]))


def test_factor_radii_reports_an_overflowing_zoh_as_unstable_and_keeps_the_others():
    # k 1e300 times the model's: the ZOH overflows to inf/nan; that factor's radius is inf
    # and the finite loops of the same stacked call are unchanged
    scenario = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
    controller = SeaController(scenario.controller_config('model_eso'))
    alone = lti.factor_radii(controller, scenario.plant, 'k', [1.0, 0.5])
    with np.errstate(all='ignore'):
        radii = lti.factor_radii(controller, scenario.plant, 'k', [1.0, 1e-300, 0.5])
    assert radii[1] == np.inf
    np.testing.assert_array_equal(radii[[0, 2]], alone)
    assert np.all(alone < 1.0)


def oracle_radius(controller, plant, name, factor):
    """Spectral radius of the oracle loop (tests/closed_loop.py) with plant.<name> scaled."""
    scaled = replace(plant, **{name: getattr(controller.config.model, name) / factor})
    return float(np.max(np.abs(np.linalg.eigvals(oracle_loop(controller, scaled).M))))


@pytest.mark.parametrize('rtol', [1e-3, 1e-7])
@pytest.mark.parametrize('variant', ['model_eso', 'ladrc'])
def test_stable_factor_ranges_end_where_the_oracle_loop_turns_unstable(variant, rtol):
    # force_dob_comparison: model_eso loses stability at both ends of its k range, ladrc at
    # the lower one; the reported factor is stable and the one rtol outward is not
    scenario = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
    controller = SeaController(scenario.controller_config(variant))
    ranges = lti.stable_factor_ranges(controller, scenario.plant, rtol=rtol)
    assert ranges['I_L'] == list(lti.FACTOR_RANGE)    # no boundary: the search limits
    low, high = ranges['k']
    assert 1e-2 < low < 0.1 and 2.0 < high <= 1e3
    for factor in np.geomspace(low, high, 25):
        assert oracle_radius(controller, scenario.plant, 'k', factor) < 1.0, factor
    boundaries = [(low, 1.0 / (1.0 + 2 * rtol))]
    if high < lti.FACTOR_RANGE[1]:
        boundaries.append((high, 1.0 + 2 * rtol))
    for boundary, outward in boundaries:
        assert oracle_radius(controller, scenario.plant, 'k', boundary * outward) >= 1.0


def test_stable_factor_ranges_go_on_after_a_name_unstable_at_its_model_value():
    # the plant's k is 20x too small (factor 20, beyond the upper boundary near 11): with the
    # model's own I_L that loop is unstable, so I_L has no range; k's own scan sets k and
    # keeps the plant's I_L, which is the model's, so its range is the nominal one
    scenario = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
    controller = SeaController(scenario.controller_config('model_eso'))
    nominal = lti.stable_factor_ranges(controller, scenario.plant, ('k',))['k']
    soft = replace(scenario.plant, k=scenario.plant.k / 20.0)
    assert oracle_radius(controller, soft, 'I_L', 1.0) > 1.0
    ranges = lti.stable_factor_ranges(controller, soft, ('I_L', 'k'))
    assert ranges == {'I_L': [None, None], 'k': nominal}


def test_stable_factor_ranges_read_each_side_of_an_uneven_scan():
    # search (0.5, 1e3): 4 scan points below 1 and 25 above; the upper boundary (near 11)
    # lies beyond the first 4 points of the upper side
    scenario = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
    controller = SeaController(scenario.controller_config('model_eso'))
    default = lti.stable_factor_ranges(controller, scenario.plant, ('k',))['k']
    low, high = lti.stable_factor_ranges(controller, scenario.plant, ('k',),
                                         search=(0.5, 1e3))['k']
    assert low == 0.5
    assert high == pytest.approx(default[1], rel=2e-3)
