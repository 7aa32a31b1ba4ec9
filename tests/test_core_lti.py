"""
Core (no ROS): the LTI analysis (core/lti.py) against simulation and independent oracles.

Issue 11, item 3: the predicted stability agrees with the offline runner just inside and just
outside each robustness boundary, the predicted noise RMS with the simulated RMS(u - u_clean),
and the margins with python-control's ``stability_margins`` on the same loop; the loop itself
with the one the core tests assemble from the equations and a probed controller.
"""
from dataclasses import replace
import math
from pathlib import Path
import warnings

from closed_loop import closed_loop as oracle_loop, TORQUE
import numpy as np
import pytest
from sea_adrc_ros.core import lti
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.record import CONTROL_NOISE_METRIC
from sea_adrc_ros.core.runner import run_closed_loop, run_scenario
from sea_adrc_ros.core.scenario import load_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / 'config' / 'scenarios'
PAPER = ('force_nominal', 'force_dob_comparison', 'force_inertia_mismatch', 'force_noise',
         'position_nominal', 'position_inertia_mismatch', 'position_noise')
"""The paper's scenarios (config/scenarios also holds others, e.g. identification runs)."""
CASES = [(name, variant) for name in PAPER
         for variant in load_scenario(SCENARIOS / f'{name}.yaml').controllers]


def scenario_of(name):
    return load_scenario(SCENARIOS / f'{name}.yaml')


@pytest.fixture(scope='module')
def designed():
    """Designed controllers by (scenario, variant), each designed once."""
    cache = {}

    def get(name, variant):
        if (name, variant) not in cache:
            cache[name, variant] = SeaController(scenario_of(name).controller_config(variant))
        return cache[name, variant]
    return get


@pytest.mark.parametrize('name, variant', CASES)
def test_the_loop_is_the_one_assembled_from_the_equations_and_the_probed_controller(
        name, variant, designed):
    """Same spectrum and noise covariance as tests/closed_loop.py (cont2discrete, probing)."""
    sc = scenario_of(name)
    controller = designed(name, variant)
    loop = lti.closed_loop(controller, sc.plant)
    oracle = oracle_loop(controller, sc.plant)
    # an n-fold pole splits by about eps^(1/n): 1e-6 covers the 4-fold control poles
    assert lti.spectral_radius(loop.M) == pytest.approx(oracle.spectral_radius(), abs=1e-6)
    points = [np.exp(1j * w * controller.dt) for w in (0.3, 3.0, 30.0, 300.0)]
    for z in points:           # setpoint -> torque, tau_L -> torque (held) at the same points
        mine = loop.C[lti.TORQUE] @ np.linalg.solve(z * np.eye(loop.M.shape[0]) - loop.M,
                                                    loop.B[:, :2]) + loop.D[lti.TORQUE, :2]
        theirs = oracle.frequency_response(z)[TORQUE, :2]
        np.testing.assert_allclose(mine, theirs, rtol=1e-6, atol=1e-9 * np.max(np.abs(theirs)))
    if oracle.spectral_radius() < 1.0:
        std = np.deg2rad([1.14, 1.14])
        predicted = lti.analyze(controller.config, sc.plant, (1.14, 1.14), robustness=False,
                                controller=controller)['noise_torque_rms']
        gamma0 = oracle.noise_autocovariance(TORQUE, 1, std)[0]
        assert predicted == pytest.approx(math.sqrt(gamma0), rel=1e-6)


def simulated_radius(controller, plant, steps=5000, skip=200):
    """
    Run the offline loop from the predicted dominant mode; return the radius it shows.

    The plant and controller start on the real part of the dominant eigenvector of the
    predicted loop, so the run is that mode (a decaying or growing oscillation, or a real
    exponential) and nothing else drives it. Its per-period factor is then measured from the
    simulated torque alone: a least-squares AR(2) fit ``u[k+2] = a1 u[k+1] + a0 u[k]``
    (``|lambda|^2 = -a0`` for a complex pair) or AR(1) for a real mode. Periods of tens of
    thousands of samples (slow load modes) need no run that long.
    """
    loop = lti.closed_loop(controller, plant)
    values, vectors = np.linalg.eig(loop.M)
    dominant = int(np.argmax(np.abs(values)))
    start = np.real(vectors[:, dominant])
    start = start / np.max(np.abs(start[:4])) * 1e-3
    sim = SeaPlant(plant, controller.dt, x0=tuple(start[:4]))
    controller.reset()
    controller.state = start[4:]
    columns, _ = run_closed_loop(sim, controller, 0.0, steps)
    controller.reset()
    u = columns['tau_m'][skip:]
    assert np.all(np.isfinite(u))
    u = u / np.max(np.abs(u))
    if abs(values[dominant].imag) < 1e-12:
        return abs(float(u[1:] @ u[:-1] / (u[:-1] @ u[:-1])))
    (a1, a0), *_ = np.linalg.lstsq(np.column_stack([u[1:-1], u[:-2]]), u[2:], rcond=None)
    return float(np.max(np.abs(np.roots([1.0, -a1, -a0]))))


@pytest.mark.parametrize('parameter', ['I_L', 'k'])
@pytest.mark.parametrize('name, variant', CASES)
def test_predicted_stability_agrees_with_the_offline_run_around_each_boundary(
        name, variant, parameter, designed):
    sc = scenario_of(name)
    controller = designed(name, variant)
    bounds = lti.stable_factor_range(controller, sc.plant, parameter)
    if bounds == [None, None]:                    # unstable with the model's own value
        plant = sc.plant.replace(**{parameter: getattr(controller.config.model, parameter)})
        assert lti.spectral_radius(lti.closed_loop(controller, plant).M) >= 1.0
        assert simulated_radius(controller, plant) > 1.0
        return
    low, high = lti.FACTOR_RANGE
    factors = [b * m for b in bounds for m in (0.9, 1.1) if low <= b * m <= high]
    assert factors
    for factor in factors:
        plant = sc.plant.replace(**{parameter: getattr(controller.config.model, parameter)
                                    / factor})
        radius = lti.spectral_radius(lti.closed_loop(controller, plant).M)
        predicted = radius < 1.0
        inside = bounds[0] < factor < bounds[1]
        assert predicted == inside, (factor, bounds, radius)
        simulated = simulated_radius(controller, plant)
        assert (simulated < 1.0) == predicted, (factor, radius, simulated)
        assert simulated == pytest.approx(radius, abs=1e-6)


@pytest.mark.parametrize('name', ['force_noise', 'position_noise'])
def test_noise_torque_rms_is_within_10_percent_of_the_simulated_control_noise(name):
    sc = scenario_of(name)
    for variant in sc.controllers:
        predicted = lti.analyze(sc.controller_config(variant), sc.plant, sc.noise_std_deg,
                                robustness=False)['noise_torque_rms']
        simulated = run_scenario(sc, variant).metrics[CONTROL_NOISE_METRIC]
        assert predicted == pytest.approx(simulated, rel=0.10), variant


def python_control_margins(loop, omega):
    """python-control on the same loop: its own frequency response, its FRD margins."""
    import control
    system = control.ss(loop.M_open, loop.B_L, loop.C_L, np.zeros((1, 1)), loop.dt)
    response = control.frequency_response(system, omega)
    magnitude, phase = np.abs(response.complex), np.angle(response.complex, deg=True)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gm, pm, sm, w_pc, w_gc, _ = control.stability_margins((magnitude, phase, omega))
        _, all_pm, _, _, all_gc, _ = control.stability_margins(
            (magnitude, phase, omega), returnall=True)
    return gm, pm, min(sm, float(np.min(np.abs(1.0 + response.complex)))), w_pc, w_gc, \
        all_pm, all_gc


@pytest.mark.parametrize('name, variant', CASES)
def test_margins_agree_with_python_control_stability_margins(name, variant, designed):
    # (python-control's own ss -> tf conversion loses every digit on these 10-14-state loops
    # with poles clustered near z = 1, so its FRD method is given its own frequency response.)
    sc = scenario_of(name)
    controller = designed(name, variant)
    loop = lti.closed_loop(controller, sc.plant)
    omega = lti.frequency_grid(loop.dt, points=4000)
    mine = lti.margins(loop)
    gm, pm, sm, w_pc, w_gc, all_pm, all_gc = python_control_margins(loop, omega)
    if mine['gain_margin_db'] is None:
        assert not np.isfinite(gm)
    else:
        assert mine['gain_margin_db'] == pytest.approx(20 * math.log10(gm), abs=0.01)
        assert mine['phase_crossover_rad_s'] == pytest.approx(w_pc, rel=1e-3)
    if mine['phase_margin_deg'] is None:
        assert not np.isfinite(pm)
    else:
        assert mine['phase_margin_deg'] == pytest.approx(pm, abs=0.05)
        assert mine['gain_crossover_rad_s'] == pytest.approx(w_gc, rel=1e-3)
        assert mine['delay_margin_s'] == pytest.approx(
            min(math.radians(p % 360.0) / w for p, w in zip(all_pm, all_gc)), rel=1e-3)
    # python-control's stability margin is an interior minimum of |1 + L|; where |1 + L| is
    # smallest at the lowest frequency (force mode: L(0) = -0.5625) it reports none
    assert mine['sensitivity_peak'] == pytest.approx(1.0 / sm, rel=2e-3)


def test_the_paper_claims_as_numbers():
    """x100 in force mode is inside the stable range; the full GPIO at x2 is not stable."""
    force = scenario_of('force_nominal')
    for variant in ('model_eso', 'split_eso'):
        lo, hi = lti.analyze(force.controller_config(variant), force.plant)['stable_I_L_factor']
        assert lo <= 0.01 and hi >= 100.0
    mismatch = scenario_of('position_inertia_mismatch')
    gpio = lti.analyze(mismatch.controller_config('gpio'), mismatch.plant)
    assert not gpio['stable'] and gpio['spectral_radius'] > 1.0
    for variant in ('gpio_steady', 'eladrc'):
        assert lti.analyze(mismatch.controller_config(variant), mismatch.plant)['stable']


def test_force_criteria_a_torque_source_at_low_frequency_and_the_filter_cutoff_bandwidth():
    sc = scenario_of('force_nominal')
    config = sc.controller_config('model_eso')
    result = lti.analyze(config, sc.plant, robustness=False)
    for key in lti.SCALAR_KEYS + lti.FORCE_KEYS:
        assert key in result
    # P_F inverts the nominal loop: the locked-load torque bandwidth is P_F's Butterworth
    assert result['torque_bandwidth_rad_s'] == pytest.approx(config.feedforward_cutoff,
                                                             rel=0.02)
    curves = lti.frequency_responses(config, sc.plant, grid=[0.01, 1e4 / 2])
    z_low, z_high = curves['impedance']
    assert abs(z_low) < 1e-3 * sc.plant.k         # integral action: no stiffness at DC
    assert isinstance(result['passive'], bool)
    for band in result['passivity_violation_band_rad_s']:
        assert band[0] <= band[1] <= math.pi * config.rate


def test_an_unstable_loop_reports_none_for_the_stationary_figures():
    sc = scenario_of('position_inertia_mismatch')
    result = lti.analyze(sc.controller_config('gpio'), sc.plant, (1.0, 1.0),
                         robustness=False)
    assert result['stable'] is False
    assert result['noise_torque_rms'] is None and result['bandwidth_rad_s'] is None


def test_the_analysis_module_does_not_import_rclpy():
    import subprocess
    import sys
    code = ('import sys; import sea_adrc_ros.core.lti; '
            'print(any(m.split(".")[0] == "rclpy" for m in sys.modules))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == 'False'


def test_noise_free_scenario_has_zero_noise_rms():
    sc = replace(scenario_of('force_noise'), noise_std_deg=(0.0, 0.0))
    result = lti.analyze(sc.controller_config('dob'), sc.plant, sc.noise_std_deg,
                         robustness=False)
    assert result['noise_torque_rms'] == 0.0 and result['noise_output_rms'] == 0.0
