"""
Core (no ROS): every variant's closed loop against expectations it did not compute.

The plant is written from eqs 1-2 and discretized by scipy here (``tests/closed_loop.py``);
each controller is probed through ``step`` as a black box. Expectations come from the paper:

- separation: with an exact model the closed-loop spectrum is the observer's poles
  ``exp(-omega_o dt)`` plus the spectrum of the loop with ideal estimates, built here from
  the paper's control laws (eqs 4, 12, 24, 28-29, 45, 46) with python-control's ``acker``;
- ladrc and the DOB, whose estimates are not exact in that sense, against their loops
  assembled from eqs 6-12 (ladrc) and ref 22 (DOB) as python-control LTI objects, compared as
  frequency responses (two rational functions of degree <= n that agree at more than 2n
  points are equal);
- physics at steady state: unit setpoint gain, zero output error for constant disturbances,
  disturbance estimates equal to the disturbances;
- absolute figures of the paper's ``force_nominal`` run predicted by that linear analysis.
"""
import math
from pathlib import Path

from closed_loop import (characteristic_ratio, closed_loop, discrete_plant, LOAD_ANGLE,
                         LOAD_TORQUE, MOTOR_TORQUE, plant_matrices, SETPOINT,
                         sine_input_phasor, SPRING, TORQUE)
import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_closed_loop, run_scenario
from sea_adrc_ros.core.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
TABLE_1 = SeaParameters()
FORMS = ('current', 'predictor')
RATES = (1000.0, 2000.0)


def config(mode, variant, **changes):
    """Return the paper's §5 settings for ``mode``/``variant`` with ``changes``."""
    return ControllerConfig.default(mode, variant=variant, **changes)


# -- ideal-estimate loops from the paper's laws ------------------------------------------------
def feedforward_discrete(k1, k2, omega_f, dt):
    """P_F of eq 46 (inverse nominal loop k1/(s^2+k2 s+k1) times a Butterworth), FOH."""
    num = np.polymul([1.0, k2, k1], [omega_f ** 2]) / k1
    den = [1.0, math.sqrt(2.0) * omega_f, omega_f ** 2]
    A, B, C, D, _ = cont2discrete(tf2ss(num, den), dt, method='foh')
    return A, B, C, D


def ideal_force_loop(p, cfg):
    """
    Force loop with exact estimates: eq 24's law, eq 12's u0, eqs 4 and 46's reference.

    ``u = I_M (k/(N^2 I_M) th_M - k/(N I_M) th_L + C_M/I_M w_M + k1 (r - th_M) - k2 w_M)``
    with ``r = N P_F(th_L)`` (no setpoint): state ``[x; P_F state]``.
    """
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    Phi, Gamma = discrete_plant(p, cfg.dt)
    K = p.I_M * np.array([p.k / (p.N ** 2 * p.I_M) - k1, -p.k / (p.N * p.I_M),
                          p.C_M / p.I_M - k2, 0.0])
    A_f, B_f, C_f, D_f = feedforward_discrete(k1, k2, cfg.feedforward_cutoff, cfg.dt)
    e_l = np.array([0.0, 1.0, 0.0, 0.0])
    g = Gamma[:, [0]]
    k_r = p.I_M * k1 * p.N
    return np.block([[Phi + g @ (K + k_r * D_f[0, 0] * e_l)[None, :], k_r * g @ C_f],
                     [B_f @ e_l[None, :], A_f]])


def ideal_position_loop(p, cfg):
    """
    Position loop with exact estimates: eqs 28-29 (eladrc) or eq 45's ``K_x`` (the others).

    eladrc: the canonical coordinates are ``T x`` with ``T = [C; C A; C A^2; C A^3]``
    (``C`` picks theta_L), ``a`` the coefficients of ``det(sI - A)`` (eq 25) and
    ``b = C A^3 B_u``; ``u = ((a - k) T x + k1 r)/b``. The others: ``K_x`` by
    python-control's Ackermann with every pole of ``A + B_u K_x`` at ``-omega_c``.
    """
    import control
    A, B = plant_matrices(p)
    Phi, Gamma = discrete_plant(p, cfg.dt)
    w = cfg.control_bandwidth
    if cfg.variant == 'eladrc':
        T = np.vstack([np.linalg.matrix_power(A, i)[1] for i in range(4)])
        a = np.poly(A)[1:][::-1]
        b = (T @ B[:, 0])[3]
        k = np.array([w ** 4, 4 * w ** 3, 6 * w ** 2, 4 * w])
        K = (a - k) @ T / b
    else:
        K = -np.asarray(control.acker(A, B[:, [0]], [-w] * 4)).ravel()
    return Phi + Gamma[:, [0]] @ K[None, :]


SEPARATION_CASES = [('force', 'model_eso'), ('position', 'eladrc'), ('position', 'gpio'),
                    ('position', 'gpio_steady'), ('position', 'model_eso')]


@pytest.mark.parametrize('rate', RATES)
@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('mode,variant', SEPARATION_CASES)
def test_closed_loop_spectrum_is_the_observer_poles_plus_the_ideal_loop(mode, variant, form,
                                                                        rate):
    cfg = config(mode, variant, eso_form=form, rate=rate)
    loop = closed_loop(make_controller(cfg), TABLE_1)
    ideal = ideal_force_loop(TABLE_1, cfg) if mode == 'force' else \
        ideal_position_loop(TABLE_1, cfg)
    n_observer = loop.M.shape[0] - ideal.shape[0]
    expected = np.concatenate([np.linalg.eigvals(ideal),
                               [math.exp(-cfg.observer_bandwidth * cfg.dt)] * n_observer])
    assert n_observer == {'model_eso': 6, 'eladrc': 5, 'gpio': 8, 'gpio_steady': 8}[variant]
    assert characteristic_ratio(loop.M, expected) < 1e-7      # 1e-9 seen
    assert loop.spectral_radius() < 1.0


def _matched_eigenvalue_error(M, expected):
    """Largest distance between the eigenvalues of ``M`` and ``expected``, paired optimally."""
    from scipy.optimize import linear_sum_assignment
    actual = np.linalg.eigvals(M)
    distance = np.abs(actual[:, None] - np.asarray(expected)[None, :])
    rows, cols = linear_sum_assignment(distance)
    return float(distance[rows, cols].max())


@pytest.mark.parametrize('form', FORMS)
def test_split_eso_spectrum_is_the_separated_one_up_to_the_held_load_angle(form):
    """
    Remark 2's pair holds the other angle over a period (a ZOH input), not exactly true.

    So its spectrum is model_eso's separated one only approximately: every eigenvalue within
    3.0e-3 at 1 kHz and 1.2e-3 at 2 kHz (7.7e-3 at 500 Hz, 4.6e-4 at 4 kHz), shrinking with
    the period as the held-angle error does.
    """
    errors = []
    for rate in RATES:
        cfg = config('force', 'split_eso', eso_form=form, rate=rate)
        loop = closed_loop(make_controller(cfg), TABLE_1)
        expected = np.concatenate([np.linalg.eigvals(ideal_force_loop(TABLE_1, cfg)),
                                   [math.exp(-cfg.observer_bandwidth * cfg.dt)] * 6])
        errors.append(_matched_eigenvalue_error(loop.M, expected))
        assert loop.spectral_radius() < 1.0
    assert errors[0] < 4e-3
    assert errors[1] < 0.5 * errors[0]


def test_the_spectrum_check_sees_a_sign_error_in_the_law():
    """The oracle is sensitive: the ideal loop with eq 24's coupling sign flipped differs."""
    cfg = config('force', 'model_eso')
    loop = closed_loop(make_controller(cfg), TABLE_1)
    ideal = ideal_force_loop(TABLE_1, cfg)
    ideal[:4, :4] += discrete_plant(TABLE_1, cfg.dt)[1][:, [0]] @ np.array(
        [[0.0, 2 * TABLE_1.k / TABLE_1.N, 0.0, 0.0]])
    expected = np.concatenate([np.linalg.eigvals(ideal), [math.exp(-0.04)] * 6])
    assert characteristic_ratio(loop.M, expected) > 1e-3


# -- ladrc and DOB against loops assembled as LTI objects ------------------------------------
def _plant_lti(p, dt):
    """python-control ZOH of the plant: outputs th_M, th_L; inputs tau_M, tau_L, tau_1."""
    import control
    A, B = plant_matrices(p)
    C = np.eye(4)[:2]
    return control.c2d(control.ss(A, B, C, np.zeros((2, 3))), dt, 'zoh')


def _feedforward_lti(k1, k2, omega_f, dt):
    import control
    num = np.polymul([1.0, k2, k1], [omega_f ** 2]) / k1
    return control.c2d(control.tf(num, [1.0, math.sqrt(2.0) * omega_f, omega_f ** 2]), dt,
                       'foh')


def ladrc_lti(cfg):
    """
    Assemble eqs 6-12 as LTI objects.

    The 3-state ESO on th_M (``b = 1/I_M``), ZOH, with its poles placed at
    ``exp(-omega_o dt)`` by python-control's Ackermann on ``Phi`` (current or predictor
    form), ``u = (-x3 + k1 (r - x1) - k2 x2)/b``, ``r = N P_F(th_L + tau_d/k)``.

    Returns ``z -> (u per th_M, u per th_L, u per tau_d)`` at the complex point ``z``.
    """
    import control
    p, dt = cfg.model, cfg.dt
    b = 1.0 / p.I_M
    A_e, B_e, C_e = np.eye(3, k=1), np.array([[0.0], [b], [0.0]]), np.array([[1.0, 0, 0]])
    Phi, Gamma, *_ = cont2discrete((A_e, B_e, C_e, np.zeros((1, 1))), dt, method='zoh')
    poles = [math.exp(-cfg.observer_bandwidth * dt)] * 3
    L_p = np.asarray(control.acker(Phi.T, C_e.T, poles)).reshape(3, 1)
    eye = np.eye(3)
    if cfg.eso_form == 'current':           # xhat = s + Lc (y - C s), s+ = Phi xhat + Gamma u
        L_c = np.linalg.solve(Phi, L_p)
        eso = control.ss(Phi @ (eye - L_c @ C_e), np.hstack([Phi @ L_c, Gamma]),
                         eye - L_c @ C_e, np.hstack([L_c, np.zeros((3, 1))]), dt)
    else:                                   # xhat = s, s+ = Phi s + Gamma u + Lp (y - C s)
        eso = control.ss(Phi - L_p @ C_e, np.hstack([L_p, Gamma]), eye, np.zeros((3, 2)), dt)
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    K = np.array([-k1, -k2, -1.0]) / b
    p_f = _feedforward_lti(k1, k2, cfg.feedforward_cutoff, dt)

    def at(z):
        G = eso(z)                          # xhat = G[:, 0] y + G[:, 1] u
        loop = 1.0 - K @ G[:, 1]
        ref = k1 / b * p.N * p_f(z) / loop
        return np.array([K @ G[:, 0] / loop, ref, ref / p.k])
    return at


def dob_lti(cfg):
    """
    Ref 22's DOB as LTI objects: ``H_i = ZOH(s^i Q)``, ``Q`` a Butterworth at omega_q.

    ``d = I_M H2 th_M + C_M H1 th_M + k/N^2 H0 th_M - k/N H0 th_L - H0 u``, ``w = H1 th_M``,
    ``u = I_M (k1 (r - th_M) - k2 w) + C_M w + k/N^2 th_M - k/N th_L - d``.
    """
    import control
    p, dt, wq = cfg.model, cfg.dt, cfg.q_filter_cutoff
    den = [1.0, math.sqrt(2.0) * wq, wq ** 2]
    H = [control.c2d(control.tf(np.polymul([1.0] + [0.0] * i, [wq ** 2]), den), dt, 'zoh')
         for i in range(3)]
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    p_f = _feedforward_lti(k1, k2, cfg.feedforward_cutoff, dt)

    def at(z):
        h0, h1, h2 = (h(z) for h in H)
        d_th_m = p.I_M * h2 + p.C_M * h1 + p.k / p.N ** 2 * h0
        loop = 1.0 - h0                     # u appears in d as -H0 u
        u_th_m = (-p.I_M * k1 - p.I_M * k2 * h1 + p.C_M * h1 + p.k / p.N ** 2 - d_th_m) / loop
        u_th_l = (-p.k / p.N + p.k / p.N * h0) / loop
        ref = p.I_M * k1 * p.N * p_f(z) / loop
        return np.array([u_th_m, u_th_l + ref, ref / p.k])
    return at


def lti_loop_response(controller_at, p, dt, z):
    """Spring torque and motor torque per [setpoint, tau_L, tau_1] of the assembled loop."""
    P = _plant_lti(p, dt)(z)                # [th_M, th_L] per [tau_M, tau_L, tau_1]
    c = controller_at(z)
    loop = 1.0 - c[:2] @ P[:, 0]
    u = np.array([c[2], c[:2] @ P[:, 1], c[:2] @ P[:, 2]]) / loop
    angles = P[:, [0]] @ u[None, :]
    angles[:, 1:] += P[:, 1:]
    return p.k * (angles[0] / p.N - angles[1]), u


@pytest.mark.parametrize('rate', RATES)
@pytest.mark.parametrize('variant,form', [('ladrc', 'current'), ('ladrc', 'predictor'),
                                          ('dob', 'current')])   # the DOB has no ESO form
def test_ladrc_and_dob_loops_equal_their_loops_assembled_from_the_equations(
        variant, form, rate):
    cfg = config('force', variant, eso_form=form, rate=rate,
                 **({'feedforward_cutoff': 40.0} if variant == 'dob' else {}))
    loop = closed_loop(make_controller(cfg), TABLE_1)
    assert loop.spectral_radius() < 1.0
    lti = ladrc_lti(cfg) if variant == 'ladrc' else dob_lti(cfg)
    worst = 0.0
    frequencies = np.logspace(-1.0, math.log10(0.8 * math.pi * rate), 31)   # > 2 x 12 points
    for omega in frequencies:
        z = np.exp(1j * omega * cfg.dt)
        spring, torque = lti_loop_response(lti, TABLE_1, cfg.dt, z)
        H = loop.frequency_response(z)
        for mine, theirs in ((H[SPRING], spring), (H[TORQUE], torque)):
            scale = np.maximum(np.abs(theirs), 1e-12)
            worst = max(worst, float(np.max(np.abs(mine - theirs) / scale)))
    assert worst < 1e-6        # 2e-8 seen: Ackermann on Phi here, delta form in the core


# -- steady state: physics ---------------------------------------------------------------------
ALL_VARIANTS = [('force', v) for v in ('ladrc', 'model_eso', 'split_eso', 'dob')] + \
    [('position', v) for v in ('eladrc', 'gpio', 'gpio_steady', 'model_eso')]


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('mode,variant', ALL_VARIANTS)
def test_unit_setpoint_gain_and_no_steady_error_for_constant_disturbances(mode, variant,
                                                                          form):
    """Force: spring torque -> tau_d; position: th_L -> r; whatever constant torque acts."""
    cfg = config(mode, variant, eso_form=form)
    loop = closed_loop(make_controller(cfg), TABLE_1)
    dc = loop.dc_gain()
    out = SPRING if mode == 'force' else LOAD_ANGLE
    assert dc[out, SETPOINT] == pytest.approx(1.0, abs=1e-9)
    assert dc[out, LOAD_TORQUE] == pytest.approx(0.0, abs=1e-9)
    assert dc[out, MOTOR_TORQUE] == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('mode,variant', [m for m in ALL_VARIANTS if m[1] != 'ladrc'])
def test_disturbance_estimates_equal_the_disturbances_at_steady_state(mode, variant, form):
    """
    f1 = tau_1/I_M and f2 = tau_L/I_L (eqs 13-14); the DOB's d = tau_1 [N m].

    ELADRC's total disturbance of eq 26 for constant torques: ``f = k/(N I_L I_M) tau_1 +
    k/(N^2 I_L I_M) tau_L`` (eq 25 with the torques kept, at DC).
    """
    p = TABLE_1
    controller = make_controller(config(mode, variant, eso_form=form))
    loop = closed_loop(controller, p)
    dc = loop.dc_gain()
    names = controller.estimate_names

    def gain(name):
        return dc[4 + names.index(name), [LOAD_TORQUE, MOTOR_TORQUE]]

    if variant == 'dob':
        np.testing.assert_allclose(gain('d_hat'), [0.0, 1.0], atol=1e-9)
    elif variant == 'eladrc':
        expected = [p.k / (p.N ** 2 * p.I_L * p.I_M), p.k / (p.N * p.I_L * p.I_M)]
        np.testing.assert_allclose(gain('f'), expected, rtol=1e-9)
    else:
        np.testing.assert_allclose(gain('f1') * p.I_M, [0.0, 1.0], atol=1e-9)
        np.testing.assert_allclose(gain('f2') * p.I_L, [1.0, 0.0], atol=1e-9)


# -- absolute figures of the paper's force run -------------------------------------------------
def _sine_amplitude(t, y, omega):
    """Amplitude of the ``omega`` component of ``y`` by least squares (with an offset)."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef = np.linalg.lstsq(basis, y, rcond=None)[0]
    return float(np.hypot(coef[0], coef[1])), float(coef[2])


@pytest.fixture(scope='module')
def force_nominal():
    sc = load_scenario(SCENARIOS / 'force_nominal.yaml')
    return sc, {v: run_scenario(sc, v) for v in sc.controllers}


@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso'])
def test_force_nominal_rejects_the_load_sine_as_the_linear_analysis_predicts(
        force_nominal, variant):
    """
    Before the setpoint step the spring torque is the loop's answer to 4 sin(3t) N m alone.

    Predicted amplitude: ``4 |C (zI - M)^-1 g(3)|`` at ``z = exp(3j dt)``, with ``g`` the exact
    per-period effect of a continuous sine on the plant. Measured on 2-3 s by a sine fit after
    removing what is left there of the start transient (the free response from minus the
    steady state's initial state; the load's slow pole near -0.34 rad/s keeps it visible).
    """
    sc, runs = force_nominal
    cfg = sc.controller_config(variant)
    loop = closed_loop(make_controller(cfg), sc.plant)
    omega, amplitude = 3.0, 4.0
    g = np.concatenate([sine_input_phasor(sc.plant, cfg.dt, omega, 1),
                        np.zeros(loop.M.shape[0] - 4)])
    z = np.exp(1j * omega * cfg.dt)
    predicted = amplitude * abs((loop.C @ np.linalg.solve(z * np.eye(loop.M.shape[0])
                                                          - loop.M, g))[SPRING])
    # the start transient: the free response from minus the steady state's initial state
    state = -np.imag(amplitude * np.linalg.solve(z * np.eye(loop.M.shape[0]) - loop.M, g))
    transient = np.empty(3000)
    for k in range(3000):
        transient[k] = loop.C[SPRING] @ state
        state = loop.M @ state
    c = runs[variant].columns
    window = (c['t'] >= 2.0) & (c['t'] < 3.0)
    steady = c['tau_spring'][window] - transient[2000:]
    measured, offset = _sine_amplitude(c['t'][window], steady, omega)
    assert measured == pytest.approx(predicted, rel=1e-6)
    assert abs(offset) < 1e-6 * predicted
    # the figures [N m]: both ESO kinds reject the 3 rad/s load about equally well
    assert predicted == pytest.approx({'ladrc': 0.02368, 'model_eso': 0.02425,
                                       'split_eso': 0.02727}[variant], rel=1e-3)


@pytest.mark.parametrize('variant', ['ladrc', 'model_eso', 'split_eso'])
def test_force_nominal_whole_run_equals_the_linear_loop_driven_by_the_scenario(
        force_nominal, variant):
    """
    The runner's spring torque and torque equal the linear loop's, step by step.

    The loop (independent plant, probed controller) is driven by the exact per-period effect
    of the load sine and the held setpoint step; so its RMS error is the absolute target.
    """
    sc, runs = force_nominal
    cfg = sc.controller_config(variant)
    loop = closed_loop(make_controller(cfg), sc.plant)
    g = np.concatenate([sine_input_phasor(sc.plant, cfg.dt, 3.0, 1),
                        np.zeros(loop.M.shape[0] - 4)])
    c = runs[variant].columns
    X = np.zeros(loop.M.shape[0])
    spring = np.empty(len(c['t']))
    torque = np.empty(len(c['t']))
    for k, t in enumerate(c['t']):
        w = np.array([c['setpoint'][k], 0.0, 0.0])
        y = loop.C @ X + loop.D @ w
        spring[k], torque[k] = y[SPRING], y[TORQUE]
        X = loop.M @ X + loop.B @ w + 4.0 * np.imag(np.exp(3j * t) * g)
    np.testing.assert_allclose(c['tau_spring'], spring, atol=1e-9)
    np.testing.assert_allclose(c['tau_m'], torque, atol=1e-9)
    rms = float(np.sqrt(np.mean((c['setpoint'] - spring) ** 2)))
    assert runs[variant].metrics['rms_error'] == pytest.approx(rms, rel=1e-9)
    # the absolute figures [N m]: the model information pays after the setpoint step
    assert rms == pytest.approx({'ladrc': 0.1122, 'model_eso': 0.03586,
                                 'split_eso': 0.03701}[variant], rel=1e-3)


# -- estimates against the plant's truth ---------------------------------------------------------
@pytest.mark.parametrize('form', FORMS)
def test_eladrc_estimates_equal_the_plant_truth(form):
    """
    The ELADRC states are th_L and its derivatives (eq 26); with the exact model they are exact.

    From rest with no disturbance the estimates equal the truth to rounding; after a 1 N m
    load step the total disturbance converges to ``k/(N^2 I_L I_M)`` per N m (eq 25 at DC)
    and the derivatives again equal the plant's.
    """
    p = TABLE_1
    cfg = config('position', 'eladrc', eso_form=form)
    controller = make_controller(cfg)
    plant = SeaPlant(p, cfg.dt, load_torque={'type': 'step', 'time': 2.0, 'final': 1.0})
    A, B = plant_matrices(p)
    # th_L^(i) = C A^i x + sum_j C A^(i-1-j) b_L tau_L^(j): a constant tau_L adds C A^(i-1) b_L
    T = np.vstack([np.linalg.matrix_power(A, i)[1] for i in range(4)])
    load_terms = np.array([0.0] + [(np.linalg.matrix_power(A, i - 1) @ B[:, 1])[1]
                                   for i in range(1, 4)])
    errors_before, errors_after = [], []
    for k in range(6000):
        x = plant.x.copy()
        u = controller.step(plant.measure(), 0.5 if k >= 100 else 0.0)
        est = controller.estimates()
        truth = T @ x + load_terms * plant.external_load_torque()
        if plant.t < 2.0:
            errors_before.append(np.abs(est[:4] - truth) / (1.0 + np.abs(truth)))
            assert abs(est[4]) < 1e-6
        elif plant.t > 5.0:
            errors_after.append(np.abs(est[:4] - truth) / (1.0 + np.abs(truth)))
        plant.step(u)
    assert np.max(errors_before) < 1e-9
    assert np.max(errors_after) < 1e-6
    f_expected = p.k / (p.N ** 2 * p.I_L * p.I_M) * 1.0
    assert est[4] == pytest.approx(f_expected, rel=1e-6)


@pytest.mark.parametrize('form', FORMS)
@pytest.mark.parametrize('mode,variant', [m for m in ALL_VARIANTS if m[1] != 'dob'])
def test_the_fused_step_equals_the_discrete_eso_run_on_its_own(mode, variant, form):
    """``DiscreteESO.estimate/update`` (the readable ESO) reproduce the fused controller."""
    cfg = config(mode, variant, eso_form=form)
    controller = make_controller(cfg)
    esos = [b.eso for b in controller.design.observers]
    states = [np.zeros(e.n) for e in esos]
    load = [{'type': 'sine', 'amplitude': 2.0, 'frequency': 3.0}]
    plant = SeaPlant(TABLE_1, cfg.dt, load_torque=load, noise_std_deg=(0.5, 0.5), seed=3)
    for k in range(1500):
        y = plant.measure()
        u = controller.step(y, 0.5 if k > 200 else 0.0)
        signals = {'theta_m': y[0], 'theta_l': y[1], 'tau_m': u}
        est = []
        for i, eso in enumerate(esos):
            out = np.array([signals[n] for n in eso.model.output_names])
            inp = np.array([signals[n] for n in eso.model.input_names])
            est.append(eso.estimate(states[i], out))
            states[i] = eso.update(states[i], out, inp)
        np.testing.assert_allclose(controller.estimates(), np.concatenate(est),
                                   rtol=1e-9, atol=1e-9)
        plant.step(u)


def test_open_loop_runner_order_is_measure_then_step():
    """One step of the runner by hand: y_k from x_k, then x_k+1 = Phi x_k + Gamma u_k."""
    cfg = config('force', 'model_eso')
    plant = SeaPlant(TABLE_1, cfg.dt, x0=[0.1, 0.0, 0.0, 0.0])
    columns, _ = run_closed_loop(plant, make_controller(cfg), 0.0, 2)
    Phi, Gamma = discrete_plant(TABLE_1, cfg.dt)
    x1 = Phi @ np.array([0.1, 0.0, 0.0, 0.0]) + Gamma[:, 0] * columns['tau_m'][0]
    np.testing.assert_allclose([columns['theta_m'][1], columns['theta_l'][1]], x1[:2],
                               rtol=1e-12, atol=1e-15)
