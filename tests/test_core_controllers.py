"""
Core (no ROS): control laws, the fused controller, limits, validation, paper claims.

Then what each design records for inspection (``Design.info``, the observer blocks), the linear
maps a controller reports, and the flags and estimates a fresh, engaged or stopped one gives.
"""
import math
from pathlib import Path

from closed_loop import probe
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import lsim
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.laws import (chain_gains, discretize_filter, disturbance_compensation,
                                    feedforward_filter, reference_scaling, state_feedback)
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
ALL = [(m, v) for m, vs in VARIANTS.items() for v in vs]


def metrics(scenario):
    sc = load_scenario(SCENARIOS / f'{scenario}.yaml')
    return {v: run_scenario(sc, v) for v in sc.controllers}


@pytest.fixture(scope='module')
def paper_runs():
    # the noise cases are statistics over 20 seeds: tests/test_core_noise.py
    names = ['force_nominal', 'force_dob_comparison', 'force_inertia_mismatch',
             'position_nominal', 'position_inertia_mismatch']
    return {name: metrics(name) for name in names}


# -- laws -------------------------------------------------------------------------------------
def test_chain_gains_are_the_binomial_ones_of_eqs_12_and_29():
    np.testing.assert_allclose(chain_gains(2, 10.0), [100.0, 20.0])
    w = 20.0
    np.testing.assert_allclose(chain_gains(4, w), [w ** 4, 4 * w ** 3, 6 * w ** 2, 4 * w])


def test_state_feedback_places_the_closed_loop_at_minus_omega_c():
    m = state_space(SeaParameters())
    K = state_feedback(m.A, m.B_u, 20.0)
    np.testing.assert_allclose(np.poly(m.A + m.B_u @ K), np.poly([-20.0] * 4), rtol=1e-8)


def test_u_d_removes_the_disturbances_from_the_output():
    """Eqs 32-36: with exact f1, f2, f2', f2'' fed through u_d, theta_L ignores them."""
    p = SeaParameters()
    m = state_space(p)
    K = state_feedback(m.A, m.B_u, 20.0)
    D = disturbance_compensation(m.A, m.B_u, m.B_f, m.C[1:2], K)
    assert D[0, 0] == pytest.approx(-p.I_M)                 # matched: cancels f1 directly
    np.testing.assert_allclose(D[0, 1:], 0.0, atol=1e-18)   # no derivative of f1 needed
    assert D[1, 3] == pytest.approx(0.0, abs=1e-18)         # f2''' not needed (eq 37)
    assert D[1, 2] == pytest.approx(-p.N * p.I_M * p.I_L / p.k)

    def f(t):      # f1, f2 and f2's derivatives, exactly
        return (0.3 * np.cos(2 * t), np.sin(3 * t), 3 * np.cos(3 * t), -9 * np.sin(3 * t))

    def rhs(t, x, disturbed):
        f1, f2, df2, ddf2 = f(t) if disturbed else (0, 0, 0, 0)
        u = float((K @ x)[0]) + D[0, 0] * f1 + D[1, 0] * f2 + D[1, 1] * df2 + D[1, 2] * ddf2
        return m.A @ x + m.B_u[:, 0] * u + m.B_f @ np.array([f1, f2])

    x0 = np.array([0.5, 0.02, 0.0, 0.0])
    times = np.linspace(0, 3, 301)
    with_f = solve_ivp(rhs, (0, 3), x0, t_eval=times, args=(True,), rtol=1e-11, atol=1e-13)
    without = solve_ivp(rhs, (0, 3), x0, t_eval=times, args=(False,), rtol=1e-11, atol=1e-13)
    # u_d = sum D f^(i) is the time-domain image of -G_f/G_u only from zero initial values
    # of f's derivatives; f2' (0) = 3 leaves a transient that decays at the loop's -20 rad/s.
    late = times > 1.5
    np.testing.assert_allclose(with_f.y[1][late], without.y[1][late], atol=1e-8)
    assert np.max(np.abs(with_f.y[0] - without.y[0])) > 1e-3   # the states do move


def test_reference_scaling_gives_the_steady_state():
    p = SeaParameters()
    m = state_space(p)
    N_x, N_u = reference_scaling(m.A, m.B_u, m.C[1:2])
    np.testing.assert_allclose(N_x, [p.N * (p.K_L + p.k) / p.k, 1.0, 0.0, 0.0], atol=1e-12)
    assert N_u == pytest.approx(p.K_L / p.N)


@pytest.mark.parametrize('cutoff', [200.0, 40.0])
def test_feedforward_filter_has_unit_dc_gain_and_no_half_sample_lag(cutoff):
    dt = 1e-3
    num, den = feedforward_filter(100.0, 20.0, cutoff)
    assert np.polyval(num, 0) / np.polyval(den, 0) == pytest.approx(1.0)
    t = np.arange(0, 3, dt)
    q = np.sin(3 * t) + 0.3 * np.sin(11 * t)
    _, continuous, _ = lsim((num, den), q, t)
    errors = {}
    for method in ('foh', 'zoh'):
        A, B, C, D = discretize_filter(num, den, dt, method)
        x = np.zeros(A.shape[0])
        out = []
        for value in q:
            out.append(float((C @ x + D[:, 0] * value)[0]))
            x = A @ x + B[:, 0] * value
        errors[method] = np.max(np.abs(np.array(out) - continuous)[t > 0.2])
    # foh is (near) exact for a smooth input; zoh lags by half a sample, times P_F's gain
    assert errors['foh'] < 1e-3 * errors['zoh']
    assert errors['foh'] < 1e-4


# -- fused controller --------------------------------------------------------------------------
@pytest.mark.parametrize('mode,variant', ALL)
def test_fused_step_equals_the_readable_step(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    d = controller.design
    states = [np.zeros(b.P_s.shape[0]) for b in d.observers]
    if d.reference is not None:
        states.append(np.zeros(d.reference.n))
    rng = np.random.default_rng(3)
    for k in range(300):
        y = (rng.normal(0, 0.5), rng.normal(0, 0.05))
        r = 0.5 * math.sin(0.01 * k)
        u = controller.step(y, r)
        u_ref, est_ref, states = controller.reference_step(states, y, r)
        assert u == pytest.approx(u_ref, rel=1e-10, abs=1e-12)
        np.testing.assert_allclose(controller.estimates(), est_ref, rtol=1e-9,
                                   atol=1e-9 * (1 + np.max(np.abs(est_ref))))


@pytest.mark.parametrize('mode,variant', ALL)
def test_torque_limit_always_holds_and_the_observer_sees_the_applied_torque(mode, variant):
    limit = 0.02
    controller = make_controller(ControllerConfig.default(mode, variant=variant,
                                                          torque_limit=limit))
    free = make_controller(ControllerConfig.default(mode, variant=variant))
    torques = [controller.step((0.0, 0.0), 1.0) for _ in range(200)]
    assert max(abs(u) for u in torques) <= limit
    assert controller.saturated and abs(controller.unsaturated_torque) > limit
    unsat = [free.step((0.0, 0.0), 1.0) for _ in range(200)]
    assert not np.allclose(controller.state, free.state)   # anti-windup: different history
    assert max(abs(u) for u in unsat) > limit


def test_rate_limit_bounds_the_torque_change():
    config = ControllerConfig.default('force', variant='model_eso', torque_rate_limit=5.0)
    controller = make_controller(config)
    torques = np.array([controller.step((0.0, 0.0), 1.0) for _ in range(100)])
    assert np.max(np.abs(np.diff(np.concatenate([[0.0], torques])))) <= 5.0 * 1e-3 + 1e-15


@pytest.mark.parametrize('changes,words', [
    ({'variant': 'gpio'}, 'not a force controller'),
    ({'mode': 'torque'}, 'mode must be'),
    ({'observer_bandwidth': -1.0}, 'observer_bandwidth must be a number > 0'),
    ({'rate': math.nan}, r'rate must be a number in \[1, 100000\]'),
    ({'rate': 0.5}, r'rate must be a number in \[1, 100000\], got 0.5'),
    ({'rate': 10.0}, 'Nyquist'),
    ({'feedforward_cutoff': 4000.0}, 'feedforward_cutoff 4000 rad/s is at or beyond'),
    ({'torque_limit': 0.0}, 'torque_limit must be a number > 0'),
    ({'eso_form': 'kalman'}, 'eso_form'),
])
def test_invalid_configurations_are_rejected_with_the_reason(changes, words):
    with pytest.raises(DesignError, match=words):
        make_controller(ControllerConfig.default('force').replace(**changes))


def test_a_rate_where_the_discrete_loop_is_unstable_is_rejected():
    """ELADRC at 20 Hz: every bandwidth is below Nyquist (62.8 rad/s), the sampled loop is not."""
    with pytest.raises(DesignError, match='unstable'):
        make_controller(ControllerConfig.default('position', variant='eladrc', rate=20.0))


def test_non_finite_input_raises_and_changes_nothing():
    controller = make_controller(ControllerConfig.default('force', variant='model_eso'))
    controller.step((0.1, 0.0), 0.5)
    before = controller.state
    for bad in [((math.nan, 0.0), 0.0), ((0.0, math.inf), 0.0), ((0.0, 0.0), math.nan)]:
        with pytest.raises(ValueError, match='finite'):
            controller.step(*bad)
    np.testing.assert_array_equal(controller.state, before)


def test_transfer_state_is_bumpless_for_a_bandwidth_change():
    config = ControllerConfig.default('force', variant='model_eso')
    old = make_controller(config)
    for k in range(500):
        old.step((0.001 * k, 0.0001 * k), 0.5)
    new = make_controller(config.replace(control_bandwidth=10.5))
    new.transfer_state_from(old)
    same = make_controller(config)
    same.transfer_state_from(old)
    y = (0.5, 0.05)
    u_old, u_new = old.step(y, 0.5), new.step(y, 0.5)
    assert same.step(y, 0.5) == pytest.approx(u_old, rel=1e-12)
    assert abs(u_new - u_old) < 0.05 * abs(u_old)
    fresh = make_controller(config.replace(control_bandwidth=10.5))
    assert abs(fresh.step(y, 0.5) - u_old) > 10 * abs(u_new - u_old)


# -- paper claims -----------------------------------------------------------------------------
def test_zero_steady_state_error_for_every_position_variant(paper_runs):
    for variant, result in paper_runs['position_nominal'].items():
        assert not result.metrics['diverged'], variant
        tail = result.columns['t'] > result.columns['t'][-1] - 1.0
        error = np.mean(result.columns['setpoint'][tail] - result.columns['theta_l'][tail])
        assert abs(error) < 1e-6, (variant, error)


@pytest.mark.parametrize('variant', ['eladrc', 'gpio', 'gpio_steady', 'model_eso'])
def test_each_position_variant_on_the_nominal_model_has_no_steady_state_error(variant):
    sc = load_scenario(SCENARIOS / 'position_nominal.yaml')
    result = run_scenario(sc, variant)
    assert abs(result.metrics['steady_state_error']) < 1e-6


def test_claim_model_information_beats_conventional_ladrc(paper_runs):
    """§5.1, Figs 3-4: the proposed ADRC tracks better than conventional LADRC."""
    runs = paper_runs['force_nominal']
    assert runs['model_eso'].metrics['rms_error'] < 0.5 * runs['ladrc'].metrics['rms_error']
    assert runs['split_eso'].metrics['rms_error'] < 0.5 * runs['ladrc'].metrics['rms_error']


def test_claim_adrc_beats_dob_without_noise(paper_runs):
    """§5.1, Figs 6-7: lower interaction-force error than the DOB (noise: test_core_noise)."""
    runs = paper_runs['force_dob_comparison']
    assert runs['model_eso'].metrics['rms_error'] < runs['dob'].metrics['rms_error']
    assert runs['model_eso'].metrics['overshoot_pct'] < runs['dob'].metrics['overshoot_pct']


def test_claim_force_control_survives_100x_load_inertia_mismatch(paper_runs):
    """§5.1, Fig 8: still tracks with I_L 100x too large in the controller."""
    nominal = paper_runs['force_nominal']['model_eso'].metrics['rms_error']
    for result in paper_runs['force_inertia_mismatch'].values():
        assert not result.metrics['diverged']
        assert result.metrics['rms_error'] < 1.2 * nominal


def test_claim_steady_compensation_uses_least_energy(paper_runs):
    """§5.2, Fig 12: gpio_steady consumes the least control effort."""
    runs = paper_runs['position_nominal']
    effort = {v: r.metrics['effort_rms'] for v, r in runs.items()}
    assert min(effort, key=effort.get) == 'gpio_steady'


def test_claim_gpio_diverges_with_doubled_load_inertia_and_steady_does_not(paper_runs):
    """
    §5.2, Figs 14-16: gpio does not converge.

    gpio_steady oscillates less than ELADRC and uses much less energy.
    """
    runs = paper_runs['position_inertia_mismatch']
    assert runs['gpio'].metrics['diverged']
    steady, eladrc = runs['gpio_steady'].metrics, runs['eladrc'].metrics
    assert not steady['diverged'] and not eladrc['diverged']
    assert steady['overshoot_pct'] < eladrc['overshoot_pct']
    assert steady['disturbance_peak_error'] < eladrc['disturbance_peak_error']
    assert steady['effort_rms'] < 0.5 * eladrc['effort_rms']


def test_open_loop_reevaluation_feeds_the_observer_the_recorded_torque():
    config = ControllerConfig.default('force', variant='model_eso')
    normal, replayed, other = (make_controller(config) for _ in range(3))
    for k in range(200):
        y, r = (0.01 * k, 0.001 * k), 0.5
        u = normal.step(y, r)
        assert replayed.step(y, r, applied=u) == u        # same torque fed back: identical
        other.step(y, r, applied=0.0)
    np.testing.assert_array_equal(replayed.state, normal.state)
    assert not np.allclose(other.state, normal.state)
    with pytest.raises(ValueError, match='applied torque must be finite'):
        other.step((0.0, 0.0), 0.0, applied=math.nan)


def test_transfer_between_model_eso_and_split_eso_keeps_the_observer():
    """Both estimate the same quantities: a runtime switch between them is (nearly) bumpless."""
    config = ControllerConfig.default('force', variant='model_eso')
    old = make_controller(config)
    for k in range(2000):
        old.step((0.02 * math.sin(0.003 * k), 0.001 * math.sin(0.003 * k)), 0.5)
    new = make_controller(config.replace(variant='split_eso'))
    new.transfer_state_from(old)
    fresh = make_controller(config.replace(variant='split_eso'))
    y = (0.02 * math.sin(6.0), 0.001 * math.sin(6.0))
    u_old, u_new, u_fresh = old.step(y, 0.5), new.step(y, 0.5), fresh.step(y, 0.5)
    assert abs(u_new - u_old) < 0.02 * abs(u_old)
    assert abs(u_fresh - u_old) > 10 * abs(u_new - u_old)


# -- what each design records for inspection (Design.info, the observer blocks) ---------------
# design_summary prints only some info entries; the others (the observer gains L,
# L_motor/L_load, u_d_all, the DOB's omega_q) are the design's record for a reader, and their
# names are pinned here with what they hold.

INFO_KEYS = {
    ('force', 'ladrc'): {'b', 'k1', 'k2', 'L'},
    ('force', 'model_eso'): {'k1', 'k2', 'L'},
    ('force', 'split_eso'): {'k1', 'k2', 'L_motor', 'L_load'},
    ('force', 'dob'): {'k1', 'k2', 'omega_q'},
    ('force', 'tdc'): {'k1', 'k2', 'tdc_inertia', 'L'},
    ('position', 'eladrc'): {'b', 'a', 'k', 'L'},
    ('position', 'gpio'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
    ('position', 'gpio_steady'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
    ('position', 'model_eso'): {'K_x', 'u_d', 'u_d_all', 'N_x', 'N_u', 'L'},
}
"""The ``info`` names of every design (docs/controllers.md's symbols)."""


@pytest.mark.parametrize('mode,variant', sorted(INFO_KEYS))
def test_each_design_records_its_gains_under_their_names(mode, variant):
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    info = controller.design.info
    assert set(info) == INFO_KEYS[mode, variant]
    blocks = controller.design.observers
    if 'L' in info and variant != 'tdc':
        np.testing.assert_array_equal(info['L'], blocks[0].eso.L_pred)
    if variant == 'split_eso':
        assert [b.name for b in blocks] == ['motor_eso', 'load_eso']
        np.testing.assert_array_equal(info['L_motor'], blocks[0].eso.L_pred)
        np.testing.assert_array_equal(info['L_load'], blocks[1].eso.L_pred)
    if 'u_d_all' in info:
        # u_d keeps the non-zero coefficients of u_d_all's rows (rows: f1, f2 and derivatives)
        D = np.asarray(info['u_d_all'])
        assert np.count_nonzero(D) >= len(info['u_d'])
        for value in info['u_d'].values():
            assert value in D


def test_the_dob_block_carries_its_design_with_the_q_filter_cutoff():
    controller = make_controller(ControllerConfig.default('force', variant='dob',
                                                          q_filter_cutoff=30.0))
    (block,) = controller.design.observers
    assert block.name == 'dob'
    assert block.eso is not None and block.eso.omega_q == 30.0
    assert controller.design.info['omega_q'] == 30.0


@pytest.mark.parametrize('mode,variant', sorted(INFO_KEYS))
def test_the_reported_linear_maps_are_the_maps_the_step_applies(mode, variant):
    """``controller.linear`` against the maps found by probing ``step`` (tests/closed_loop)."""
    controller = make_controller(ControllerConfig.default(mode, variant=variant))
    probed, reported = probe(controller), controller.linear
    for name in ('A_z', 'B_g', 'B_u', 'c_z', 'c_g', 'E_z', 'E_g'):
        np.testing.assert_allclose(getattr(reported, name), getattr(probed, name),
                                   rtol=1e-9, atol=1e-9, err_msg=name)


def test_a_fresh_or_reset_controller_reports_no_torque_and_no_saturation():
    controller = make_controller(ControllerConfig.default('force', variant='model_eso',
                                                          torque_limit=0.01))
    fresh = (controller.last_torque, controller.unsaturated_torque, controller.saturated,
             controller.steps)
    assert fresh == (0.0, 0.0, False, 0)
    plant = SeaPlant(SeaParameters(), controller.dt)
    for _ in range(20):
        plant.step(controller.step(plant.measure(), 1.0))   # 1 N m: far beyond the limit
    assert controller.saturated is True and abs(controller.unsaturated_torque) > 0.01
    controller.reset()
    assert (controller.last_torque, controller.unsaturated_torque, controller.saturated,
            controller.steps) == fresh


def test_the_physical_estimate_names_every_documented_quantity_as_a_float():
    controller = make_controller(ControllerConfig.default('force', variant='model_eso'))
    plant = SeaPlant(SeaParameters(), controller.dt, load_torque=0.2, motor_torque=1e-4)
    for _ in range(3000):
        plant.step(controller.step(plant.measure(), 0.0))
    estimate = controller.physical_estimate()
    assert set(estimate) == {'theta_m', 'theta_l', 'omega_m', 'omega_l', 'f1', 'f2', "f2'",
                             "f2''", "theta_l''", "theta_l'''", 'tau_load',
                             'tau_motor_disturbance', 'tau_m[k-1]'}
    assert all(isinstance(v, float) for v in estimate.values())
    I_M, I_L = 5.25e-6, 0.0225                                # Table 1 [kg m^2]
    assert estimate['tau_load'] == I_L * estimate['f2']
    assert estimate['tau_motor_disturbance'] == I_M * estimate['f1']
    # settled against constant torques: the load torque is the one applied
    assert estimate['tau_load'] == pytest.approx(0.2, rel=1e-3)


def test_disengage_without_a_ramp_stops_at_once():
    controller = make_controller(ControllerConfig.default('force', variant='ladrc'))
    controller.step((0.0, 0.0), 0.5)
    controller.disengage()
    assert controller.engaged is False
    assert controller.step((0.0, 0.0), 0.5) == 0.0


def test_a_transfer_takes_over_whether_the_other_was_engaged():
    running = make_controller(ControllerConfig.default('force', variant='model_eso'))
    stopped = make_controller(ControllerConfig.default('force', variant='model_eso'))
    stopped.disengage()
    for other, engaged in ((running, True), (stopped, False)):
        new = make_controller(ControllerConfig.default('force', variant='split_eso'))
        new.transfer_state_from(other)
        assert new.engaged is engaged


def test_load_derivatives_exist_up_to_the_third():
    physics = make_controller(ControllerConfig.default('position', variant='eladrc')).physics
    assert physics.load_derivative(3).shape == (8,)
    with pytest.raises(ValueError) as error:
        physics.load_derivative(4)
    assert str(error.value) == 'load derivative order must be 0..3, got 4'


def test_engage_without_a_ramp_time_gives_the_full_torque_at_once():
    """``engage``'s default ramp_time is 0 (docstring): the first step is the law's torque."""
    config = ControllerConfig.default('force', variant='model_eso', torque_limit=np.inf,
                                      torque_rate_limit=np.inf)
    ramped, direct = make_controller(config), make_controller(config)
    ramped.engage((0.0, 0.0))
    direct.engage((0.0, 0.0), ramp_time=0.0)
    assert not ramped.ramping
    torques = [(c.step((0.0, 0.0), 0.5), c.ramp_scale) for c in (ramped, direct)]
    assert torques[0] == torques[1]
    assert torques[0][1] == 1.0 and torques[0][0] != 0.0
