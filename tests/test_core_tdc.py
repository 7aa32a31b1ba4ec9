"""
Core (no ROS): the time-delay controller ``tdc`` (the paper's ref 20) against its equations.

Oracles the controller did not compute:

- the TDC law assembled here from its equations, ``tau(z) (1 - z^-1) = -Mbar ((1 - z^-1)^2 /
  dt^2 + k2 (1 - z^-1)/dt + k1) theta_M + Mbar k1 N P_F(z) (theta_L + tau_d/k)``, as
  python-control transfer functions around the plant discretized by python-control, compared
  with the probed loop of ``tests/closed_loop.py`` as frequency responses;
- the same law written as a state space on ``[theta_M[k-1], theta_M[k-2], tau[k-1], P_F]``
  (not the core's coordinates), whose closed loop gives the spectral radius also where
  ``make_controller`` refuses the design;
- a closed form: on a pure inertia the loop's characteristic polynomial is
  ``z (z-1)^3 + m/2 (z+1) ((z-1)^2 + k2 dt z (z-1) + k1 dt^2 z^2)`` (``m = Mbar/I``) times
  P_F's, which for ``k1 = k2 = 0`` is the classic TDC pair ``z^2 - (1 - m/2) z + m/2``.

``test_tdc_is_registered_in_the_table`` checks the variant table, the ``tdc_inertia`` setting
and the ``ControllerConfig`` field; the last tests pin the design's own argument check, its
summary and its design record.
"""
import math
from pathlib import Path

from closed_loop import (closed_loop, discrete_plant, plant_matrices, probe, SETPOINT,
                         sine_input_phasor, SPRING, TORQUE)
import numpy as np
import pytest
from scipy.signal import cont2discrete, tf2ss
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_closed_loop
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.core.settings import VARIANTS
from sea_adrc_ros.core.summary import design_summary
from sea_adrc_ros.core.tdc import design_force_tdc, STATE_NAMES
from sea_adrc_ros.core.variants import DESIGNS

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
TABLE_1 = SeaParameters()
I_M = TABLE_1.I_M
RIGID = 1.0 + TABLE_1.I_L / (TABLE_1.N ** 2 * TABLE_1.I_M)     # (I_M + I_L/N^2)/I_M = 11.71


def tdc_config(m=1.0, **changes):
    """Return the paper's force settings for ``tdc`` with ``Mbar = m I_M`` and ``changes``."""
    return ControllerConfig.default('force', variant='tdc', tdc_inertia=m * I_M, **changes)


# -- the TDC assembled from its equations -------------------------------------------------------
def _feedforward(cfg):
    """P_F of eq 46 (inverse nominal loop times a Butterworth at omega_f), triangle hold."""
    k1, k2, wf = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth, cfg.feedforward_cutoff
    num = np.polymul([1.0, k2, k1], [wf ** 2]) / k1
    return num, [1.0, math.sqrt(2.0) * wf, wf ** 2]


def tdc_lti(cfg):
    """
    TDC as python-control transfer functions: ``z -> (u per th_M, u per th_L, u per tau_d)``.

    ``tau = tau z^-1 - Mbar alpha + Mbar (k1 (r - th_M) - k2 w)`` with ``alpha = (1 - z^-1)^2
    th_M / dt^2`` (acceleration at ``t - L``), ``w = (1 - z^-1) th_M / dt`` and ``r = N
    P_F (th_L + tau_d/k)``.
    """
    import control
    p, dt, mbar = cfg.model, cfg.dt, cfg.tdc_inertia
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    q = control.tf([1.0, -1.0], [1.0, 0.0], dt)            # 1 - z^-1
    p_f = control.c2d(control.tf(*_feedforward(cfg)), dt, 'foh')
    u_th_m = -mbar * (q * q / dt ** 2 + k2 * q / dt + k1) / q
    u_th_l = mbar * k1 * p.N * p_f / q

    def at(z):
        u_l = u_th_l(z)
        return np.array([u_th_m(z), u_l, u_l / p.k])
    return at


def plant_lti(p, dt):
    """Return the plant of eqs 1-2 by python-control: angles per ``[tau_M, tau_L, tau_1]``."""
    import control
    A, B = plant_matrices(p)
    return control.c2d(control.ss(A, B, np.eye(4)[:2], np.zeros((2, 3))), dt, 'zoh')


def lti_loop_response(controller, plant, p, z):
    """Spring torque and motor torque per [setpoint, tau_L, tau_1] of the assembled loop."""
    P = plant(z)
    c = controller(z)
    loop = 1.0 - c[:2] @ P[:, 0]
    u = np.array([c[2], c[:2] @ P[:, 1], c[:2] @ P[:, 2]]) / loop
    angles = P[:, [0]] @ u[None, :]
    angles[:, 1:] += P[:, 1:]
    return p.k * (angles[0] / p.N - angles[1]), u


def tdc_loop_family(cfg, plant_params=TABLE_1):
    """
    ``m -> M``: the closed loop ``X+ = M X`` of the TDC with ``Mbar = m I_M`` (Table 1).

    Written on ``X = [x, th_M[k-1], th_M[k-2], tau[k-1], p]`` (``p`` P_F's state, triangle
    hold by scipy; the plant is ``tests/closed_loop.py``'s), without the core, so it also
    exists where the core refuses the design.
    """
    p, dt = cfg.model, cfg.dt
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    A_f, B_f, C_f, D_f, _ = cont2discrete(tf2ss(*_feedforward(cfg)), dt, method='foh')
    Phi, Gamma = discrete_plant(plant_params, dt)
    n = 4 + 3 + A_f.shape[0]
    TH, TH_L, TH1, TH2, TAU1, PF = 0, 1, 4, 5, 6, slice(7, n)
    per_mbar = np.zeros(n)                   # u = tau[k-1] + Mbar per_mbar . X (no setpoint)
    per_mbar[[TH, TH1, TH2]] -= np.array([1.0, -2.0, 1.0]) / dt ** 2    # - alpha
    per_mbar[TH] -= k1 + k2 / dt                                        # k1 (r - th_M) - k2 w
    per_mbar[TH1] += k2 / dt
    per_mbar[TH_L] += k1 * p.N * D_f[0, 0]                              # r = N P_F th_L
    per_mbar[PF] += k1 * p.N * C_f[0]

    def at(m):
        u = m * I_M * per_mbar
        u[TAU1] += 1.0
        M = np.zeros((n, n))
        M[:4, :4] = Phi
        M[:4] += np.outer(Gamma[:, 0], u)
        M[TH1, TH] = M[TH2, TH1] = 1.0
        M[TAU1] = u
        M[PF, PF] = A_f
        M[PF, TH_L] = B_f[:, 0]
        return M
    return at


def radius(M):
    """Spectral radius of ``M``."""
    return float(np.max(np.abs(np.linalg.eigvals(M))))


@pytest.mark.parametrize('m', [0.5, 1.0, 1.5])
@pytest.mark.parametrize('rate', [1000.0, 2000.0])
def test_tdc_loop_equals_the_loop_assembled_from_its_equations(m, rate):
    """Frequency responses at 31 points (the loop has 9 states: 4 + 3 TDC + 2 P_F)."""
    cfg = tdc_config(m, rate=rate)
    loop = closed_loop(make_controller(cfg), TABLE_1)
    assert loop.M.shape == (9, 9)
    controller, plant = tdc_lti(cfg), plant_lti(TABLE_1, cfg.dt)
    worst = 0.0
    for omega in np.logspace(-1.0, math.log10(0.8 * math.pi * rate), 31):
        z = np.exp(1j * omega * cfg.dt)
        spring, torque = lti_loop_response(controller, plant, TABLE_1, z)
        H = loop.frequency_response(z)
        for mine, theirs in ((H[SPRING], spring), (H[TORQUE], torque)):
            worst = max(worst, float(np.max(np.abs(mine - theirs)
                                            / np.maximum(np.abs(theirs), 1e-12))))
    assert worst < 1e-6        # 2e-7 seen (python-control's polynomials in 1 - z^-1, / dt^2)
    # the same law in other coordinates: the same spectrum
    M = tdc_loop_family(cfg)(m)
    assert radius(M) == pytest.approx(loop.spectral_radius(), abs=1e-12)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(M)),
                               np.sort_complex(np.linalg.eigvals(loop.M)), atol=1e-10)


@pytest.mark.parametrize('m', [0.3, 1.0, 1.9])
def test_on_a_pure_inertia_the_loop_polynomial_is_the_closed_form(m):
    """``I th'' = tau`` sampled exactly; the probed TDC; the characteristic polynomial above."""
    cfg = tdc_config(m)
    dt, inertia = cfg.dt, I_M
    maps = probe(make_controller(cfg))
    Phi = np.array([[1.0, dt], [0.0, 1.0]])
    Gamma = np.array([[dt ** 2 / (2.0 * inertia)], [dt / inertia]])
    C_y = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0]])      # g = [th_M, 0, 0]
    u_x = maps.c_g @ C_y
    M = np.block([[Phi + Gamma @ u_x[None, :], Gamma @ maps.c_z[None, :]],
                  [maps.B_g @ C_y + maps.B_u @ u_x[None, :],
                   maps.A_z + maps.B_u @ maps.c_z[None, :]]])
    k1, k2 = cfg.control_bandwidth ** 2, 2.0 * cfg.control_bandwidth
    z, one = np.poly1d([1.0, 0.0]), np.poly1d([1.0, -1.0])
    closed_form = z * one ** 3 + m / 2.0 * np.poly1d([1.0, 1.0]) * (
        one ** 2 + k2 * dt * z * one + k1 * dt ** 2 * z ** 2)
    A_f = cont2discrete(tf2ss(*_feedforward(cfg)), dt, method='foh')[0]
    # and one pole at 0: the TDC's 3 states realize a transfer function of order 2
    expected = np.concatenate([closed_form.r, [0.0], np.linalg.eigvals(A_f)])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(M)),
                               np.sort_complex(expected), atol=1e-6)
    # without the PD (k1 = k2 = 0) the fast pair is z^2 - (1 - m/2) z + m/2: |z| = sqrt(m/2)
    assert max(abs(np.roots([1.0, -(1.0 - m / 2.0), m / 2.0]))) < 1.0


def test_constant_disturbances_leave_no_force_error():
    """``tau(t-L)`` integrates: at DC ``th_M = N (th_L + tau_d/k)``, whatever torque acts."""
    loop = closed_loop(make_controller(tdc_config()), TABLE_1)
    dc = loop.dc_gain()
    assert dc[SPRING, SETPOINT] == pytest.approx(1.0, abs=1e-9)
    np.testing.assert_allclose(dc[SPRING, 1:], 0.0, atol=1e-9)


# -- the runtime: fused step, limits, memory of the applied torque, swaps ------------------------
def test_state_names_for_the_readable_step():
    """The fused step against ``reference_step``: test_core_controllers covers every variant."""
    controller = make_controller(tdc_config())
    assert controller.state_names == STATE_NAMES + ('reference.pf_0', 'reference.pf_1')
    assert [b.P_s.shape[0] for b in controller.design.observers] == [3]


def test_estimates_are_the_differences_of_the_samples_and_h_hat():
    """Acceleration: 2nd difference / dt^2; velocity: backward difference / dt; h_hat."""
    cfg = tdc_config(0.7)
    controller = make_controller(cfg)
    dt = cfg.dt
    rng = np.random.default_rng(5)
    angles, torques = [0.0, 0.0], [0.0]
    for _ in range(20):
        theta = float(rng.normal(0.0, 0.3))
        torques.append(controller.step((theta, float(rng.normal(0.0, 0.01))), 0.2))
        angles.append(theta)
        h_hat, alpha, omega = controller.estimates()
        assert alpha == pytest.approx((angles[-1] - 2 * angles[-2] + angles[-3]) / dt ** 2,
                                      rel=1e-9, abs=1e-6)
        assert omega == pytest.approx((angles[-1] - angles[-2]) / dt, rel=1e-9, abs=1e-9)
        assert h_hat == pytest.approx(torques[-2] - cfg.tdc_inertia * alpha,
                                      rel=1e-9, abs=1e-12)
        assert controller.state[2] == torques[-1]          # tau(t - L) of the next step


def test_torque_limit_holds_and_the_memory_is_the_applied_torque():
    limit = 0.02
    controller = make_controller(tdc_config(torque_limit=limit))
    free = make_controller(tdc_config())
    torques = [controller.step((0.0, 0.0), 1.0) for _ in range(200)]
    assert max(abs(u) for u in torques) <= limit
    assert controller.saturated and abs(controller.unsaturated_torque) > limit
    assert controller.state[2] == torques[-1]              # anti-windup: tau(t - L) is applied
    unsat = [free.step((0.0, 0.0), 1.0) for _ in range(200)]
    assert max(abs(u) for u in unsat) > limit
    assert not np.allclose(controller.state, free.state)


def test_rate_limit_bounds_the_torque_change_and_reevaluation_remembers_the_recorded_torque():
    controller = make_controller(tdc_config(torque_rate_limit=5.0))
    torques = np.array([controller.step((0.0, 0.0), 1.0) for _ in range(100)])
    assert np.max(np.abs(np.diff(np.concatenate([[0.0], torques])))) <= 5.0 * 1e-3 + 1e-15
    replay = make_controller(tdc_config())
    replay.step((0.0, 0.0), 1.0, applied=0.125)
    assert replay.state[2] == 0.125


def _run_to(controller, steps=2500):
    scenario = load_scenario(SCENARIOS / 'force_nominal.yaml')
    plant = SeaPlant(scenario.plant, controller.dt, load_torque=scenario.load_torque)
    for _ in range(steps):
        plant.step(controller.step(plant.measure(), 0.0))
    return plant


def test_swaps_are_bumpless_between_tdc_settings_and_take_over_an_esos_angle_and_velocity():
    """TDC -> TDC keeps the memory; model_eso -> TDC takes theta_m, omega_m (x[k|k-1])."""
    old = make_controller(tdc_config())
    plant = _run_to(old)                                   # th_M ~ 2.5 rad, moving at 150 rad/s
    y = plant.measure()
    new = make_controller(tdc_config(1.2))
    new.transfer_state_from(old)
    fresh = make_controller(tdc_config(1.2))
    u_old, u_new, u_fresh = old.step(y, 0.0), new.step(y, 0.0), fresh.step(y, 0.0)
    assert abs(u_new - u_old) < 1e-5                       # 1.6e-6 N m seen
    assert abs(u_fresh) > 10.0                             # -13.7 N m: zero angles remembered
    eso = make_controller(ControllerConfig.default('force', variant='model_eso'))
    plant = _run_to(eso)
    y = plant.measure()
    swapped = make_controller(tdc_config())
    swapped.transfer_state_from(eso)
    assert abs(swapped.step(y, 0.0) - eso.step(y, 0.0)) < 2e-3   # 5.3e-4 N m seen
    assert abs(make_controller(tdc_config()).step(y, 0.0)) > 10.0


# -- convergence: the paper's "does not converge" ------------------------------------------------
CRITICAL = {100.0: 1.61966, 250.0: 1.84608, 500.0: 1.92270, 1000.0: 1.96125,
            2000.0: 1.98060, 5000.0: 1.99223}
"""Largest stable ``Mbar/I_M`` at each rate [Hz] (Table 1, omega_c 10, P_F 200 rad/s)."""


def _critical_ratio(rate, plant_params=TABLE_1):
    """Bisection on ``m`` for the spectral radius of :func:`tdc_loop_family` crossing 1."""
    loop = tdc_loop_family(tdc_config(rate=rate, model=plant_params), plant_params)
    lo, hi = 1.0, 2.5
    for _ in range(30):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius(loop(mid)) < 1.0 else (lo, mid)
    return lo


@pytest.mark.parametrize('rate', sorted(CRITICAL))
def test_the_loop_is_stable_for_mbar_below_about_2_minus_4_omega_c_dt_times_i_m(rate):
    """
    The TDC condition ``|1 - Mbar/I_M| < 1``, narrowed by the PD: ``m* = 2 - 4 omega_c dt``.

    The core agrees: ``make_controller`` accepts 0.99 m* and refuses 1.01 m*.
    """
    critical = _critical_ratio(rate)
    assert critical == pytest.approx(CRITICAL[rate], abs=1e-4)
    assert abs(critical - (2.0 - 4.0 * 10.0 / rate)) < 0.025
    assert make_controller(tdc_config(0.99 * critical, rate=rate)).nominal_spectral_radius < 1
    with pytest.raises(DesignError, match='unstable'):
        make_controller(tdc_config(1.01 * critical, rate=rate))
    # the rigid-body inertia I_M + I_L/N^2 = 11.71 I_M never converges
    assert radius(tdc_loop_family(tdc_config(rate=rate))(RIGID)) > 1.5


@pytest.mark.parametrize('change', [{'I_L': 0.01}, {'I_L': 10.0}, {'C_L': 0.01}, {'C_L': 100.0}])
def test_the_bound_is_about_the_motor_inertia_not_the_load_ratios(change):
    """The load's inertia and damping ratios (10.71, 258.89 in Table 1) do not move ``m*``."""
    p = TABLE_1.replace(**{name: getattr(TABLE_1, name) * f for name, f in change.items()})
    assert _critical_ratio(1000.0, p) == pytest.approx(CRITICAL[1000.0], abs=1e-4)


def test_the_paper_ratios():
    p = TABLE_1
    assert p.I_L / (p.N ** 2 * p.I_M) == pytest.approx(10.714, abs=1e-3)
    assert p.C_L / (p.N ** 2 * p.C_M) == pytest.approx(258.896, abs=1e-3)
    assert RIGID == pytest.approx(11.714, abs=1e-3)


# RMS spring-torque error [N m] of force_nominal (6 s) per (rate [Hz], Mbar/I_M)
RMS = {(1000.0, 0.1): 0.047898, (1000.0, 0.5): 0.038156, (1000.0, 1.0): 0.036224,
       (1000.0, 1.5): 0.035505, (1000.0, 1.9): 0.035204,
       (250.0, 1.0): 0.041368, (2000.0, 1.0): 0.036092}


def _force_nominal(m, rate=1000.0):
    scenario = load_scenario(SCENARIOS / 'force_nominal.yaml')
    cfg = tdc_config(m, rate=rate, model=scenario.controller_model, **scenario.controller)
    controller = make_controller(cfg)
    plant = SeaPlant(scenario.plant, cfg.dt, load_torque=scenario.load_torque)
    columns, _ = run_closed_loop(plant, controller, scenario.setpoint,
                                 int(round(scenario.duration * rate)))
    return scenario, controller, columns


@pytest.mark.parametrize('rate,m', sorted(RMS))
def test_force_nominal_converges_with_the_rms_error_of_the_table(rate, m):
    _, _, c = _force_nominal(m, rate)
    error = c['setpoint'] - c['tau_spring']
    assert np.all(np.isfinite(error))
    assert float(np.sqrt(np.mean(error ** 2))) == pytest.approx(RMS[rate, m], rel=1e-3)
    tail = c['t'] > 5.0                                    # only the load sine's answer is left
    assert np.max(np.abs(error[tail])) < 0.05


def test_force_nominal_with_mbar_i_m_equals_its_linear_loop_and_beats_ladrc():
    """The run is the linear loop driven by the scenario, step by step (so the RMS is exact)."""
    scenario, controller, c = _force_nominal(1.0)
    loop = closed_loop(controller, scenario.plant)
    g = np.concatenate([sine_input_phasor(scenario.plant, controller.dt, 3.0, 1),
                        np.zeros(loop.M.shape[0] - 4)])
    X = np.zeros(loop.M.shape[0])
    spring = np.empty(len(c['t']))
    for k, t in enumerate(c['t']):
        w = np.array([c['setpoint'][k], 0.0, 0.0])
        spring[k] = (loop.C @ X + loop.D @ w)[SPRING]
        X = loop.M @ X + loop.B @ w + 4.0 * np.imag(np.exp(3j * t) * g)
    np.testing.assert_allclose(c['tau_spring'], spring, atol=1e-9)
    rms = float(np.sqrt(np.mean((c['setpoint'] - spring) ** 2)))
    # between model_eso (0.03586) and split_eso (0.03701); LADRC 0.1122 (test_core_closed_loop)
    assert 0.0358 < rms < 0.0370


def test_the_price_is_noise_the_second_difference_amplifies_it_by_mbar_over_dt_squared():
    """
    force_noise (1.14 deg on both angles): stationary RMS of the torque's noise part.

    From the loop's discrete Lyapunov equation (``tests/closed_loop.py``): TDC 0.2132 N m,
    model_eso 0.0033 N m (64x less); one seeded run of TDC measures 0.2128 N m.
    """
    scenario = load_scenario(SCENARIOS / 'force_noise.yaml')
    std = np.radians(scenario.noise_std_deg)
    cfg = tdc_config(model=scenario.controller_model, **scenario.controller)
    tdc = closed_loop(make_controller(cfg), scenario.plant)
    eso = closed_loop(make_controller(scenario.controller_config('model_eso')), scenario.plant)
    noise = {name: math.sqrt(loop.noise_autocovariance(TORQUE, 1, std)[0])
             for name, loop in (('tdc', tdc), ('model_eso', eso))}
    assert noise['tdc'] == pytest.approx(0.2132, rel=1e-3)
    assert noise['tdc'] > 60.0 * noise['model_eso']


def test_tdc_is_registered_in_the_table():
    from sea_adrc_ros.core.settings import setting
    assert DESIGNS[('force', 'tdc')] is design_force_tdc and 'tdc' in VARIANTS['force']
    entry = setting('tdc_inertia')
    assert (entry.unit, entry.default_for('force'), entry.field) == ('kg m^2', I_M, 'tdc_inertia')
    assert entry.applies('force', 'tdc') and not entry.applies('force', 'ladrc')
    assert ControllerConfig().tdc_inertia == I_M
    cfg = ControllerConfig.default('force', variant='tdc', tdc_inertia=2e-6)
    assert ControllerConfig.from_settings(cfg.as_settings()) == cfg
    for bad in (0.0, -1e-6, math.inf, math.nan):
        with pytest.raises(DesignError, match='tdc_inertia'):
            cfg.replace(tdc_inertia=bad).validate()


# -- the design's own argument check, its summary and design record ---------------------------
# ControllerConfig.validate rejects a bad tdc_inertia first, so the design's own check is
# reached by calling design_force_tdc directly, as a caller that builds a Design without the
# config's validation would.

@pytest.mark.parametrize('mbar', [0.0, -I_M, math.inf, math.nan, True, '5e-6', None])
def test_design_refuses_an_inertia_that_is_not_a_finite_positive_number(mbar):
    config = ControllerConfig.default('force', variant='tdc', tdc_inertia=mbar)
    with pytest.raises(DesignError) as error:
        design_force_tdc(config)
    assert str(error.value) == f'tdc_inertia must be a finite number > 0 [kg m^2], got {mbar!r}'


@pytest.mark.parametrize('mbar', [I_M, 1, 1e-300])
def test_design_takes_any_finite_positive_inertia(mbar):
    design = design_force_tdc(ControllerConfig.default('force', variant='tdc', tdc_inertia=mbar))
    assert design.info['tdc_inertia'] == float(mbar)
    assert isinstance(design.info['tdc_inertia'], float)


def test_summary_and_design_record_of_tdc():
    controller = make_controller(ControllerConfig.default('force', variant='tdc', rate=2000.0,
                                                          tdc_inertia=1.5 * I_M))
    # Mbar = 1.5 I_M: inside TDC's stable range m < 2 - 4 omega_c dt (core/tdc.py)
    # k1 = omega_c^2 = 100 and k2 = 2 omega_c = 20 at omega_c = 10 rad/s (eq 12); L = 1/rate
    lines = design_summary(controller).split('\n')
    assert lines[:4] == [
        'force tdc at 2000 Hz: omega_o 40, omega_c 10 rad/s, ESO form current',
        '  tdc: time-delay control, Mbar 7.875e-06 kg m^2, L = 0.0005 s',
        '  k1 = [100]',
        '  k2 = [20]']
    assert lines[4].startswith('  nominal closed-loop spectral radius ') and len(lines) == 5
    assert [block.name for block in controller.design.observers] == ['tdc']
    assert controller.design.info == {'k1': 100.0, 'k2': 20.0, 'tdc_inertia': 1.5 * I_M,
                                      'L': 0.0005}
