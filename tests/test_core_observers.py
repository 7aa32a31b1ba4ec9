"""Core (no ROS): the one ESO construction, pole placement and its eigenvalue checks."""
from pathlib import Path

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.design import DesignError, place_observer_structured
from sea_adrc_ros.core.model import STATE_NAMES, state_space
from sea_adrc_ros.core.observers import (design_continuous, design_eso, extend,
                                         printed_pattern_polynomial, split_channel)
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_closed_loop, run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'


def sea_model(orders, p=None):
    m = state_space(p or SeaParameters())
    return extend(m.A, m.B_u, m.B_f, m.C, orders, STATE_NAMES, ('tau_m',),
                  ('theta_m', 'theta_l'), ('f1', 'f2'), (0, 1, 0, 1))


def all_observers(config):
    controller = SeaController(config)
    return [b for b in controller.design.observers if b.eso is not None
            and hasattr(b.eso, 'Phi')]


def test_extended_model_structure_of_eqs_16_and_37():
    model = sea_model((1, 3))
    assert model.state_names == ('theta_m', 'theta_l', 'omega_m', 'omega_l',
                                 'f1', 'f2', "f2'", "f2''")
    assert model.channels == (0, 1, 0, 1, 0, 1, 1, 1)
    # B_d injects f1 into theta_M'' and f2 into theta_L''; B_e is f2 -> f2' -> f2''
    assert model.A[2, 4] == 1.0 and model.A[3, 5] == 1.0
    assert model.A[5, 6] == 1.0 and model.A[6, 7] == 1.0 and not model.A[7].any()
    np.testing.assert_array_equal(model.C, np.hstack([np.eye(2), np.zeros((2, 6))]))


@pytest.mark.parametrize('mode,variant', [(m, v) for m, vs in VARIANTS.items() for v in vs])
@pytest.mark.parametrize('form', ['current', 'predictor'])
@pytest.mark.parametrize('rate', [1000.0, 250.0])
def test_every_discrete_observer_has_its_poles_at_exp_minus_omega_o_dt(mode, variant, form,
                                                                       rate):
    config = ControllerConfig.default(mode, variant=variant, eso_form=form, rate=rate)
    z_o = np.exp(-config.observer_bandwidth / rate)
    for block in all_observers(config):
        eso = block.eso
        n = eso.n
        error = eso.Phi - eso.L_pred @ eso.model.C
        # characteristic polynomial (z - z_o)^n, to 1e-9 per coefficient
        np.testing.assert_allclose(np.poly(error), np.poly([z_o] * n), atol=1e-9)
        # eigenvalues (delta form, (z - 1)/dt): a pole of multiplicity n splits by about
        # eps^(1/n) relative when computed, even for an exact matrix
        eig = np.linalg.eigvals(eso.Delta - eso.L_pred @ eso.model.C / eso.dt)
        target = (z_o - 1) / eso.dt
        splitting = 3 * np.finfo(float).eps ** (1 / n) * abs(target)
        assert np.max(np.abs(eig - target)) < splitting
        assert np.all(np.abs(np.linalg.eigvals(error)) < 1)
        if form == 'current':
            # corrected with this step's sample: x[k|k] error obeys (I - Lc C) Phi
            E_s, _ = eso.estimate_maps()
            np.testing.assert_allclose(np.poly(E_s @ eso.Phi), np.poly([z_o] * n), atol=1e-9)


@pytest.mark.parametrize('orders', [(1, 1), (1, 3)])
def test_continuous_design_with_remark_1_constants_is_exact_and_block_diagonal(orders):
    model = sea_model(orders)
    L = design_continuous(model, 40.0)
    closed = model.A - L @ model.C
    np.testing.assert_allclose(np.poly(closed) / np.poly([-40.0] * model.n), 1.0, rtol=1e-6)
    motor = [i for i, c in enumerate(model.channels) if c == 0]
    load = [i for i, c in enumerate(model.channels) if c == 1]
    assert not closed[np.ix_(motor, load)].any() and not closed[np.ix_(load, motor)].any()
    p = SeaParameters()
    assert L[2, 1] == pytest.approx(p.k / (p.N * p.I_M))     # cancels k/(N I_M) theta_L
    assert L[3, 0] == pytest.approx(p.k / (p.N * p.I_L))     # cancels k/(N I_L) theta_M
    # Remark 2: the same gains as the two single-channel observers
    for j, members in ((0, motor), (1, load)):
        sub = split_channel(model, j)
        np.testing.assert_allclose(L[members, j], design_continuous(sub, 40.0)[:, 0],
                                   rtol=1e-9)


@pytest.mark.parametrize('orders,m', [((1, 1), 2), ((1, 3), 4)])
def test_printed_zero_pattern_leaves_the_coupling_term(orders, m):
    """With eq 22's zeros the polynomial is p_M p_L - c s^m, c = k^2/(N^2 I_M I_L) > 0."""
    p = SeaParameters()
    model = sea_model(orders, p)
    L = design_continuous(model, 40.0)
    n = model.n
    got = printed_pattern_polynomial(model, L)
    wanted = np.poly([-40.0] * n)
    difference = got - wanted
    c = p.k ** 2 / (p.N ** 2 * p.I_M * p.I_L)
    assert difference[n - m] == pytest.approx(-c, rel=1e-6)
    others = np.delete(difference, n - m)
    assert np.max(np.abs(others) / np.maximum(1, np.abs(wanted[np.arange(n + 1) != n - m]))) \
        < 1e-8
    # ... and the solver cannot remove it with the printed pattern alone
    pattern = np.zeros((n, 2), dtype=bool)
    for i, ch in enumerate(model.channels):
        pattern[i, ch] = True
    L0 = np.where(pattern, L, 0.0)
    with pytest.raises(DesignError, match='did not converge'):
        place_observer_structured(model.A, model.C, [-40.0] * n, pattern, L0,
                                  max_iterations=30)


def test_delta_form_placement_works_where_phi_would_be_singular():
    """At 10 kHz the 8-state observability matrix of Phi is numerically singular."""
    eso = design_eso(sea_model((1, 3)), 40.0, 1e-4)
    assert np.max(np.abs(eso.eigenvalues - np.exp(-40.0 * 1e-4))) < 1e-3


def test_observer_rejects_rates_beyond_nyquist():
    with pytest.raises(DesignError, match='Nyquist'):
        design_eso(sea_model((1, 1)), 400.0, 1 / 100.0)


def _run(variant, scenario='force_nominal', **changes):
    sc = load_scenario(SCENARIOS / f'{scenario}.yaml')
    config = sc.controller_config(variant).replace(**changes)
    controller = SeaController(config)
    plant = SeaPlant(sc.plant, config.dt, load_torque=sc.load_torque)
    columns, estimates = run_closed_loop(plant, controller, sc.setpoint, sc.steps)
    return columns, estimates, controller


def test_model_eso_and_split_eso_estimate_the_same_disturbances():
    """Remark 2 in discrete time: the full 6-state ESO and the pair of 3rd-order ESOs."""
    c_full, e_full, full = _run('model_eso')
    c_split, e_split, split = _run('split_eso')
    f2_full = e_full[:, full.estimate_names.index('f2')]
    f2_split = e_split[:, split.estimate_names.index('f2')]
    amplitude = np.max(np.abs(c_full['f2_true']))
    assert np.max(np.abs(f2_full - f2_split)) < 0.02 * amplitude
    np.testing.assert_allclose(c_full['tau_spring'], c_split['tau_spring'], atol=0.01)


@pytest.mark.parametrize('variant', ['model_eso', 'split_eso'])
def test_force_estimate_of_the_load_disturbance_converges(variant):
    columns, estimates, controller = _run(variant)
    f2 = estimates[:, controller.estimate_names.index('f2')]
    true = columns['f2_true']
    late = columns['t'] > 1.0
    # a sine at 3 rad/s through a 40 rad/s observer: lags by about 3*3/40 rad
    assert np.max(np.abs(f2[late] - true[late])) < 0.25 * np.max(np.abs(true))
    shifted = np.interp(columns['t'][late] - 3 * 3 / 40.0 / 3.0, columns['t'], true)
    assert np.max(np.abs(f2[late] - shifted)) < 0.05 * np.max(np.abs(true))


@pytest.mark.parametrize('variant', ['gpio', 'gpio_steady', 'model_eso'])
def test_position_estimate_of_a_step_load_converges(variant):
    result = run_scenario(load_scenario(SCENARIOS / 'position_nominal.yaml'), variant)
    f2 = result.estimate('f2')
    t = result.columns['t']
    true = result.columns['f2_true']
    settled = t > 6.5                                    # 1.5 s after the 1 N m step
    np.testing.assert_allclose(f2[settled], true[settled], rtol=2e-3)
    assert np.max(np.abs(result.estimate('f1')[settled])) < 1e-3 * np.max(np.abs(true))


def test_current_form_tracks_the_disturbance_better_than_the_predictor():
    """Why ``current`` is the default: one sample less lag in every estimate."""
    errors = {}
    for form in ('current', 'predictor'):
        columns, estimates, controller = _run('model_eso', eso_form=form)
        f2 = estimates[:, controller.estimate_names.index('f2')]
        errors[form] = np.sqrt(np.mean((f2 - columns['f2_true']) ** 2))
    assert errors['current'] < errors['predictor']
