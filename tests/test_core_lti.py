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

from closed_loop import (closed_loop as oracle_loop, discrete_plant, LOAD_ANGLE, plant_matrices,
                         probe, SETPOINT as O_SETPOINT, sine_input_phasor, SPRING as O_SPRING,
                         TORQUE, TORQUE as O_TORQUE)
import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import brentq
from scipy.signal import tf2ss
from sea_adrc_ros.core import lti
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.design import DesignError
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.params import SeaParameters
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


# -- the numeric helpers and figures against closed forms and the oracle loops --------------------
# The root finder, the peak search, the bandwidth, the violation bands and the margins on
# synthetic functions and loops with known answers (a first-order low-pass, a lightly damped
# resonance, a delayed integrator, python-control's stability_margins); analyze,
# frequency_responses and analyze_scenario against the loops of tests/closed_loop.py, the locked
# load and the impedance against the free loop with a load 1e9 times heavier.
FORCE = load_scenario(SCENARIOS / 'force_dob_comparison.yaml')
"""Force mode, model_eso and dob, a 3 rad/s load sine (``load_frequency`` 3.0)."""


NOISE_DEG = (0.5, 0.3)


HEAVY = 1e9
"""Load inertia factor that makes the free loop's load a locked (or driven) one."""


def z_of(omega, dt):
    return np.exp(1j * np.asarray(omega, float) * dt)


def oracle_response(oracle, omega, column):
    """Oracle ``C (zI - M)^-1 B[:, column] + D[:, column]`` at each frequency, (nf, rows)."""
    return np.array([oracle.frequency_response(z, oracle.B[:, [column]],
                                               oracle.D[:, [column]])[:, 0]
                     for z in z_of(omega, oracle.dt)])


def oracle_sine_load(oracle, plant, omega):
    """Oracle response of every row to the continuous load torque ``exp(j omega t)``."""
    n = oracle.M.shape[0]
    out = []
    for w, z in zip(np.atleast_1d(omega), z_of(omega, oracle.dt)):
        b = np.zeros((n, 1), complex)
        if w == 0.0:
            b[:, 0] = oracle.B[:, 1]                     # DC: the held input
        else:
            b[:4, 0] = sine_input_phasor(plant, oracle.dt, w, 1)
        out.append(oracle.frequency_response(z, b, np.zeros((oracle.C.shape[0], 1)))[:, 0])
    return np.array(out)


def oracle_loop_gain(controller, plant, omega):
    """
    ``L = -u / v`` of the probed controller and the cont2discrete plant, broken at ``v``.

    ``v`` is the torque applied to the plant and reported to the controller (its ``applied``
    input); ``u`` the torque the controller asks for.
    """
    maps = probe(controller)
    Phi, Gamma = discrete_plant(plant, controller.dt)
    n_z = maps.A_z.shape[0]
    C_y = np.zeros((2, 4))
    C_y[0, 0] = C_y[1, 1] = 1.0
    M = np.block([[Phi, np.zeros((4, n_z))], [maps.B_g[:, :2] @ C_y, maps.A_z]])
    b = np.concatenate([Gamma[:, 0], maps.B_u[:, 0]])
    u = np.concatenate([maps.c_g[:2] @ C_y, maps.c_z])
    return np.array([-u @ np.linalg.solve(z * np.eye(4 + n_z) - M, b)
                     for z in z_of(omega, controller.dt)])


def oracle_rms(oracle, row, std_deg):
    return math.sqrt(oracle.noise_autocovariance(row, 1, np.deg2rad(std_deg))[0])


@pytest.fixture(scope='module')
def force():
    """Return the designed model_eso and dob of FORCE with their oracle loops (nominal plant)."""
    out = {}
    for variant in FORCE.controllers:
        controller = SeaController(FORCE.controller_config(variant))
        out[variant] = controller, oracle_loop(controller, FORCE.plant)
    return out


def siso_loop(num, den, dt):
    """Return a :class:`lti.ClosedLoop` whose broken loop is ``num/den`` (scipy's tf2ss)."""
    A, B, C, D = tf2ss(num, den)
    assert not np.any(D)
    empty = np.zeros((0, 0))
    return lti.ClosedLoop('force', dt, empty, empty, empty, empty, A, B, C, empty, empty)


# -- frequency_grid ------------------------------------------------------------------------
def test_the_default_grid_is_300_log_points_from_0_01_to_just_below_nyquist():
    grid = lti.frequency_grid(1e-3)
    assert grid.size == 300
    assert grid[0] == pytest.approx(0.01, rel=1e-12)
    assert grid[-1] == pytest.approx(0.999 * math.pi * 1e3, rel=1e-12)
    np.testing.assert_allclose(np.diff(np.log(grid)), math.log(0.999e5 * math.pi) / 299,
                               rtol=1e-9)


# -- _root -----------------------------------------------------------------------------------
def recording(f):
    calls = []

    def g(w):
        calls.append(np.array(w, float))
        return f(np.asarray(w, float))
    return g, calls


def test_root_two_rounds_of_16_interior_log_points_then_linear_interpolation():
    # the documented schedule: f(lo), then one batched call of lo, 16 log points, hi per
    # round; the second round's bracket is the first's 1/17 (in log); a linear f is then
    # solved exactly by the interpolation
    f, calls = recording(lambda w: w - 30.0)
    assert lti._root(f, 1.0, 1000.0) == pytest.approx(30.0, rel=1e-12)
    assert [c.size for c in calls] == [1, 18, 18]
    np.testing.assert_array_equal(calls[0], [1.0])
    np.testing.assert_allclose(calls[1], 1000.0 ** (np.arange(18) / 17), rtol=1e-12)
    i = int(math.floor(17 * math.log(30.0) / math.log(1000.0)))       # 30 in [g_i, g_i+1]
    lo, hi = 1000.0 ** (i / 17), 1000.0 ** ((i + 1) / 17)
    np.testing.assert_allclose(calls[2], lo * (hi / lo) ** (np.arange(18) / 17), rtol=1e-12)


@pytest.mark.filterwarnings('error')
def test_root_a_zero_plateau_on_the_grid_is_a_root_and_found_silently():
    # f = 1 below 4, 0 on [4, 6], -1 above: the sign change passes through exact zeros; the
    # root returned is a point of the plateau (no 0 products skipped, no division by 0)
    def f(w):
        return np.where(w < 4.0, 1.0, np.where(w <= 6.0, 0.0, -1.0))
    root = lti._root(f, 1.0, 100.0)
    assert 4.0 <= root <= 6.0


def test_root_without_a_sign_change_is_the_secant_of_the_last_sub_bracket():
    # w^2 - 9 on [1, 2] never changes sign: the bracket falls back to the last sub-interval
    # in each round, [2^(1 - 1/289), 2] after two, and the secant there crosses at
    # (lo hi + 9) / (lo + hi) (not an error)
    lo, hi = 2.0 ** (1.0 - 1.0 / 289.0), 2.0
    assert lti._root(lambda w: w ** 2 - 9.0, 1.0, 2.0) == pytest.approx(
        (lo * hi + 9.0) / (lo + hi), rel=1e-9)


def test_root_of_a_function_zero_on_the_whole_bracket_is_its_low_end():
    assert lti._root(lambda w: np.zeros_like(w), 2.0, 50.0) == 2.0


# -- _crossings --------------------------------------------------------------------------------
@pytest.mark.filterwarnings('error')
def test_crossings_are_strict_sign_changes_refined_in_their_own_interval():
    def f(w):
        return (w - 1.5) * (w - 3.5)
    grid = np.array([1.0, 2.0, 3.0, 4.0])
    # the second crossing lies in the grid's last interval
    np.testing.assert_allclose(lti._crossings(f, grid, f(grid)), [1.5, 3.5], rtol=1e-6)

    # touching zero at a grid point from below is no sign change: no crossing
    def touch(w):
        return -(w - 2.0) ** 2
    grid = np.array([1.0, 2.0, 3.0])
    assert lti._crossings(touch, grid, touch(grid)) == []


def test_a_sign_change_through_a_zero_at_a_grid_point_is_a_crossing_there():
    """-, 0, +: the root is the grid point itself (was lost: both products are 0, not < 0)."""
    def f(w):
        return (w - 2.0) * (w - 3.5)
    grid = np.array([1.0, 2.0, 3.0, 4.0])              # f = 2.5, 0, -0.5, 1
    np.testing.assert_allclose(lti._crossings(f, grid, f(grid)), [2.0, 3.5], rtol=1e-6)
    assert lti._crossings(lambda w: w - 2.0, np.array([1.0, 2.0, 3.0]),
                          np.array([-1.0, 0.0, 1.0])) == [2.0]


def test_a_sign_change_across_a_run_of_zeros_is_one_crossing_and_a_touch_is_none():
    """-, 0, 0, +: one root at the first zero (was lost: no neighbour product is < 0)."""
    def never(w):
        raise AssertionError('no refinement across exact zeros')
    grid = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0])
    values = np.array([-1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -2.0])   # up at 2, down at 6
    assert lti._crossings(never, grid, values) == [2.0, 6.0]
    assert lti._crossings(never, grid, -values) == [2.0, 6.0]
    # the same runs without a sign change across them: touches, no crossing
    assert lti._crossings(never, grid, np.array([1.0, 0, 0, 1, 0, 0, 0, 2])) == []
    assert lti._crossings(never, grid, np.array([-1.0, 0, 0, -1, 0, 0, 0, -2])) == []
    # zeros at the ends of the grid have no value beyond them to change sign against
    assert lti._crossings(never, grid, np.array([0.0, 0, 1, 1, 1, 1, 0, 0])) == []
    assert lti._crossings(never, grid, np.zeros(8)) == []


# -- _peak -----------------------------------------------------------------------------------
def test_peak_of_a_resonance_between_grid_points_is_its_closed_form():
    # |1 / (1 - (w/w0)^2 + 2j zeta w/w0)| peaks at 1 / (2 zeta sqrt(1 - zeta^2)); w0 lies
    # between the points of a coarse grid (ratio 1.44) and the peak is 2 % wide
    zeta, w0 = 0.01, 31.7

    def f(w):
        x = np.asarray(w) / w0
        return 1.0 / np.abs(1.0 - x ** 2 + 2j * zeta * x)
    grid = np.geomspace(1.0, 1000.0, 20)
    assert np.max(f(grid)) < 20.0
    assert lti._peak(f, grid, f(grid)) == pytest.approx(
        1.0 / (2.0 * zeta * math.sqrt(1.0 - zeta ** 2)), rel=1e-5)


def check_refinement(f, calls, grid, maxima):
    """Three nested 33-point log grids per grid maximum, each around the best point so far."""
    assert len(calls) == 3 * len(maxima)
    for m, i in enumerate(maxima):
        first = calls[3 * m]
        assert first.size == 33
        np.testing.assert_allclose(first, np.geomspace(grid[i - 1], grid[i + 1], 33),
                                   rtol=1e-12)
        for k in (1, 2):
            previous, this = calls[3 * m + k - 1], calls[3 * m + k]
            j = int(np.argmax(f(previous)))
            assert this.size == 33
            assert this[0] == previous[max(j - 1, 0)] and this[-1] == previous[min(j + 1, 32)]


def test_peak_refines_each_grid_maximum_on_three_nested_33_point_grids():
    grid = np.array([1.0, 2.0, 4.0, 8.0, 16.0])

    def bump(w):                       # one maximum, at 4 (grid index 2)
        return -(np.log2(w) - 2.1) ** 2
    f, calls = recording(bump)
    assert lti._peak(f, grid, bump(grid)) == pytest.approx(0.0, abs=1e-4)
    check_refinement(bump, calls, grid, [2])
    # a spike one fine step left of 8: the best point is the 32nd of 33, and the next grid
    # spans its two neighbours (the right one being 8)
    fine31 = np.geomspace(2.0, 8.0, 33)[31]

    def spiked(w):
        w = np.asarray(w)
        return bump(w) + 10.0 * np.maximum(0.0, 1.0 - np.abs(np.log(w / fine31)) / 0.01)
    f, calls = recording(spiked)
    assert lti._peak(f, grid, spiked(grid)) > 9.0
    check_refinement(spiked, calls, grid, [2])
    # a flat curve: every interior point is a maximum (>= both neighbours), each refined,
    # and the best point of a tie is the first
    f, calls = recording(lambda w: np.ones_like(np.asarray(w)))
    assert lti._peak(f, grid, np.ones(5)) == 1.0
    check_refinement(lambda w: np.ones_like(np.asarray(w)), calls, grid, [1, 2, 3])


@pytest.mark.parametrize('spike', [1.5, 3.5])
def test_peak_a_flat_top_of_two_grid_points_is_refined_on_both_sides(spike):
    # (w - 1)(4 - w) is 2 at both w = 2 and w = 3: both are maxima, so a narrow resonance
    # hidden on either side of the flat top (between grid points) is found
    grid = np.array([1.0, 2.0, 3.0, 4.0])

    def f(w):
        w = np.asarray(w)
        return (w - 1.0) * (4.0 - w) + 5.0 * np.maximum(0.0, 1.0 - ((w - spike) / 0.05) ** 2)
    values = f(grid)
    assert values[1] == values[2] == 2.0
    assert lti._peak(f, grid, values) == pytest.approx(1.25 + 5.0, rel=1e-3)


# -- _bands ----------------------------------------------------------------------------------
@pytest.mark.parametrize('violated, bands', [
    ([0, 1, 1, 0, 1, 0], [[2, 3], [5, 5]]),
    ([1, 0, 0, 0, 0, 1], [[1, 1], [6, 6]]),
    ([0, 0, 1, 1, 1, 1], [[3, 6]]),
    ([0, 0, 0, 0, 0, 0], []),
    ([1, 1, 1, 1, 1, 1], [[1, 6]]),
    ([0, 1, 0, 0, 1, 1], [[2, 2], [5, 6]]),
])
def test_bands_are_the_contiguous_violated_runs_by_their_end_frequencies(violated, bands):
    grid = np.arange(1.0, 7.0)
    out = lti._bands(grid, np.array(violated, bool))
    assert out == bands
    assert all(type(v) is float for band in out for v in band)


# -- _bandwidth ------------------------------------------------------------------------------
def low_pass(gain, cutoff):
    return lambda w: gain / (1.0 + 1j * np.asarray(w) / cutoff)


@pytest.mark.parametrize('grid', [np.geomspace(0.1, 100.0, 40), np.geomspace(2.0, 100.0, 30),
                                  np.array([0.5, 1.0, 2.0, 2.9, 3.5])])
@pytest.mark.parametrize('gain', [1.0, math.sqrt(2.0), 5.0])
def test_bandwidth_of_a_first_order_low_pass_is_its_cutoff(grid, gain):
    # |K / (1 + j w/3)| = |K| / sqrt 2 at w = 3 exactly; the crossing lies inside the grid,
    # between its first two points, or between its last two
    assert lti._bandwidth(low_pass(gain, 3.0), grid) == pytest.approx(3.0, rel=1e-7)


def test_bandwidth_at_the_grid_edges_without_dc_gain_and_at_a_touch_of_minus_3_db():
    grid = np.geomspace(10.0, 100.0, 10)
    # already below at the first point: the first point
    assert lti._bandwidth(low_pass(1.0, 3.0), grid) == 10.0
    # never below (cut-off beyond the grid), and no DC gain: none
    assert lti._bandwidth(low_pass(1.0, 1e4), grid) is None
    assert lti._bandwidth(lambda w: 1j * np.asarray(w) / (1.0 + 1j * np.asarray(w)),
                          grid) is None
    # touching the -3 dB level exactly at one point (a notch to it) is not falling below it
    level = 1.0 / math.sqrt(2.0)

    def notch(w):
        w = np.asarray(w, float)
        return np.where(w == grid[2], level, np.where(w < 50.0, 1.0, 0.1))
    assert lti._bandwidth(notch, grid) == pytest.approx(50.0, abs=0.1)


# -- margins ---------------------------------------------------------------------------------
DT = 1e-3


def test_margins_of_a_delayed_integrator_are_its_closed_forms():
    # L(z) = K / (z (z - 1)) = K / (2 sin(theta/2)) exp(-j (pi/2 + 3 theta/2)), theta = w dt:
    # phase -180 deg at theta = pi/3 where |L| = K (gain margin 1/K); |L| = 1 at
    # theta_c = 2 asin(K/2), phase margin 90 deg - 1.5 theta_c, delay margin PM / w_c
    K = 0.5
    loop = siso_loop([K], [1.0, -1.0, 0.0], DT)
    out = lti.margins(loop)
    theta_c = 2.0 * math.asin(K / 2.0)
    pm = 90.0 - 1.5 * math.degrees(theta_c)
    assert out['gain_margin_db'] == pytest.approx(-20.0 * math.log10(K), abs=1e-6)
    assert out['phase_crossover_rad_s'] == pytest.approx(math.pi / 3.0 / DT, rel=1e-7)
    assert out['phase_margin_deg'] == pytest.approx(pm, abs=1e-5)
    assert out['gain_crossover_rad_s'] == pytest.approx(theta_c / DT, rel=1e-7)
    assert out['delay_margin_s'] == pytest.approx(math.radians(pm) / (theta_c / DT), rel=1e-6)
    theta = np.linspace(1e-5, math.pi * 0.999, 400001)
    z = np.exp(1j * theta)
    dense = np.max(1.0 / np.abs(1.0 + K / (z * (z - 1.0))))
    assert out['sensitivity_peak'] == pytest.approx(dense, rel=1e-6)
    # a grid given is the grid searched: below both crossovers there are none
    low = lti.margins(loop, np.geomspace(0.01, 100.0, 50))
    assert low['gain_margin_db'] is None and low['phase_crossover_rad_s'] is None
    assert low['phase_margin_deg'] is None and low['gain_crossover_rad_s'] is None
    assert low['delay_margin_s'] is None
    assert low['sensitivity_peak'] < 1.0


def test_margins_count_only_the_negative_real_axis_and_none_without_a_gain_crossover():
    # FIR L = 0.12 z^-1 - 0.49 z^-2 + 0.21 z^-3 + 0.34 z^-4 (|L| < 1 everywhere): Im L
    # changes sign at about 631 rad/s (L = -0.40: gain margin 8 dB) and at about 1609 rad/s
    # (L = +0.84: not a phase crossover, though its 1/|L| would be closer to 0 dB)
    import control
    h, z4 = [0.12, -0.49, 0.21, 0.34], [1.0, 0.0, 0.0, 0.0, 0.0]       # h(z) / z^4
    loop = siso_loop(h, z4, DT)
    out = lti.margins(loop)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gm, _, _, w_pc, _, _ = control.stability_margins(control.tf(h, z4, DT))
    assert out['gain_margin_db'] == pytest.approx(20.0 * math.log10(gm), abs=1e-6)
    assert out['phase_crossover_rad_s'] == pytest.approx(w_pc, rel=1e-7)
    assert set(out) == {'gain_margin_db', 'phase_margin_deg', 'delay_margin_s',
                        'sensitivity_peak', 'gain_crossover_rad_s', 'phase_crossover_rad_s'}
    assert out['phase_margin_deg'] is None and out['gain_crossover_rad_s'] is None
    assert out['delay_margin_s'] is None


def test_margins_without_a_phase_crossover_are_none():
    # a first-order lag 1 / (z - 0.5) never reaches -180 deg below Nyquist (|L| = 1 at
    # cos theta = 0.25)
    out = lti.margins(siso_loop([1.0], [1.0, -0.5], DT))
    assert out['gain_margin_db'] is None and out['phase_crossover_rad_s'] is None
    assert out['gain_crossover_rad_s'] == pytest.approx(math.acos(0.25) / DT, rel=1e-7)


# -- sine_phasor, ClosedLoop.response --------------------------------------------------------
def quadrature_phasor(A, b, dt, w):
    """``int_0^dt exp(A (dt - s)) b exp(j w s) ds`` by 24-point Gauss-Legendre."""
    x, weights = np.polynomial.legendre.leggauss(24)
    s = 0.5 * dt * (x + 1.0)
    return 0.5 * dt * sum(wt * expm(A * (dt - si)) @ b * np.exp(1j * w * si)
                          for wt, si in zip(weights, s))


def test_sine_phasor_is_the_integral_of_the_sine_over_one_period():
    A, B = plant_matrices(FORCE.plant)
    b = B[:, 1]
    omega = np.array([0.0, 1.0, 3.0, 500.0, 3000.0])
    out = lti.sine_phasor(A, b, 1e-3, omega)
    assert out.shape == (5, 4) and out.dtype == complex
    for row, w in zip(out, omega):
        expected = quadrature_phasor(A, b, 1e-3, w)
        np.testing.assert_allclose(row, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_response_rows_and_columns_are_the_oracle_loops(force):
    controller, oracle = force['model_eso']
    loop = lti.closed_loop(controller, FORCE.plant)
    omega = np.array([0.0, 3.0, 40.0, 700.0])
    H = loop.response(omega)
    assert H.shape == (4, 3, 4)
    setpoint = oracle_response(oracle, omega, O_SETPOINT)
    load = oracle_sine_load(oracle, FORCE.plant, omega)
    for row, o_row in ((lti.OUTPUT, O_SPRING), (lti.TORQUE, O_TORQUE), (lti.SPRING, O_SPRING)):
        np.testing.assert_allclose(H[:, row, lti.SETPOINT], setpoint[:, o_row], rtol=1e-6)
        np.testing.assert_allclose(H[:, row, lti.LOAD_TORQUE], load[:, o_row], rtol=1e-6,
                                   atol=1e-9 * np.abs(load[:, o_row]).max())
    # measurement noise into the torque, the direct term c_y included
    for col, k in ((lti.NOISE_M, 0), (lti.NOISE_L, 1)):
        noise = np.array([oracle.frequency_response(z, oracle.B_noise[:, [k]],
                                                    oracle.D_noise[:, [k]])[O_TORQUE, 0]
                          for z in z_of(omega, controller.dt)])
        np.testing.assert_allclose(H[:, lti.TORQUE, col], noise, rtol=1e-6)
    # one row and one column asked for: that entry alone
    part = loop.response(omega, [lti.TORQUE], [lti.LOAD_TORQUE])
    assert part.shape == (4, 1, 1)
    np.testing.assert_allclose(part[:, 0, 0], load[:, O_TORQUE], rtol=1e-6,
                               atol=1e-9 * np.abs(load[:, O_TORQUE]).max())


# -- analyze ---------------------------------------------------------------------------------
def oracle_bandwidth(oracle, row):
    def magnitude(w):
        return abs(oracle.frequency_response(np.exp(1j * w * oracle.dt))[row, O_SETPOINT])
    level = magnitude(0.0) / math.sqrt(2.0)
    grid = np.geomspace(0.01, 3000.0, 4000)
    i = next(k for k, w in enumerate(grid) if magnitude(w) < level)
    return brentq(lambda w: magnitude(w) - level, grid[i - 1], grid[i], xtol=1e-12)


def test_analyze_figures_are_the_oracle_loops(force):
    controller, oracle = force['model_eso']
    out = lti.analyze(controller.config, FORCE.plant, NOISE_DEG, 3.0, robustness=False,
                      controller=controller)
    assert set(out) == set(lti.SCALAR_KEYS + lti.FORCE_KEYS) | {'gain_crossover_rad_s',
                                                                'phase_crossover_rad_s'}
    assert out['stable'] is True and out['load_frequency_rad_s'] == 3.0
    assert out['spectral_radius'] == pytest.approx(oracle.spectral_radius(), abs=1e-9)
    assert out['bandwidth_rad_s'] == pytest.approx(oracle_bandwidth(oracle, O_SPRING),
                                                   rel=1e-6)
    # integral action: a constant load torque leaves no spring torque
    dc, at_load = np.abs(oracle_sine_load(oracle, FORCE.plant, [0.0, 3.0])[:, O_SPRING])
    assert out['disturbance_gain_dc'] == pytest.approx(dc, abs=1e-9)
    assert out['disturbance_gain_dc'] < 1e-9
    assert out['disturbance_gain_at_load_frequency'] == pytest.approx(at_load, rel=1e-6)
    assert out['disturbance_gain_at_load_frequency'] > 0.01
    grid = lti.frequency_grid(controller.dt)
    peak = np.max(np.abs(oracle_sine_load(oracle, FORCE.plant, grid)[:, O_SPRING]))
    assert out['disturbance_gain_peak'] == pytest.approx(max(peak, at_load), rel=1e-6)
    assert out['noise_torque_rms'] == pytest.approx(oracle_rms(oracle, O_TORQUE, NOISE_DEG),
                                                    rel=1e-6)
    spring = oracle_rms(oracle, O_SPRING, NOISE_DEG)
    assert out['noise_output_rms'] == pytest.approx(spring, rel=1e-6)
    assert out['noise_spring_torque_rms'] == pytest.approx(spring, rel=1e-6)
    assert spring > 0.0


def test_analyze_without_a_load_frequency_judges_the_rejection_at_dc(force):
    controller, _ = force['model_eso']
    out = lti.analyze(controller.config, FORCE.plant, robustness=False, controller=controller)
    assert out['load_frequency_rad_s'] == 0.0
    assert out['disturbance_gain_at_load_frequency'] == out['disturbance_gain_dc']


def test_analyze_searches_the_grid_it_is_given(force):
    # the loop's gain crossover is near 7 rad/s: on a grid up to 1 rad/s there is none, and
    # the peaks are those of the grid's points (with DC and the load frequency)
    controller, oracle = force['model_eso']
    grid = [0.01, 0.1, 0.5, 1.0]
    out = lti.analyze(controller.config, FORCE.plant, NOISE_DEG, 3.0, robustness=False,
                      grid=grid, controller=controller)
    assert out['phase_margin_deg'] is None and out['gain_crossover_rad_s'] is None
    gains = np.abs(oracle_sine_load(oracle, FORCE.plant, [0.0, 3.0] + grid)[:, O_SPRING])
    assert out['disturbance_gain_peak'] == pytest.approx(np.max(gains), rel=1e-6)
    L = oracle_loop_gain(controller, FORCE.plant, grid)
    assert out['sensitivity_peak'] == pytest.approx(np.max(1.0 / np.abs(1.0 + L)), rel=1e-9)


def test_an_unstable_force_loop_reports_none_for_every_stationary_figure(force):
    # the model's k is 20 times the plant's: beyond the stable k factor range (about 11.4)
    controller, _ = force['model_eso']
    plant = FORCE.plant.replace(k=FORCE.plant.k / 20.0)
    assert oracle_loop(controller, plant).spectral_radius() > 1.0
    out = lti.analyze(controller.config, plant, NOISE_DEG, 3.0, robustness=False,
                      controller=controller)
    assert out['stable'] is False
    for key in ('bandwidth_rad_s', 'disturbance_gain_dc', 'disturbance_gain_at_load_frequency',
                'disturbance_gain_peak', 'noise_torque_rms', 'noise_output_rms',
                'noise_spring_torque_rms'):
        assert key in out and out[key] is None, key


# -- force criteria, locked load, impedance --------------------------------------------------
def heavy_oracle(controller, plant):
    return oracle_loop(controller, plant.replace(I_L=plant.I_L * HEAVY))


def test_locked_torque_response_and_impedance_are_the_heavy_load_limits(force):
    # a motor with 10x the viscous friction, so that C_M matters; the free loop with a 1e9
    # times heavier load: theta_L is almost 0 for tau_d (locked), and tau_spring / theta_L
    # for a load-torque sine is the impedance
    omega = np.array([0.3, 3.0, 30.0, 300.0, 3000.0])
    for variant in FORCE.controllers:
        controller, _ = force[variant]
        plant = FORCE.plant.replace(C_M=FORCE.plant.C_M * 10.0)
        heavy_plant = plant.replace(I_L=plant.I_L * HEAVY)
        oracle = oracle_loop(controller, heavy_plant)
        torque = oracle_response(oracle, omega, O_SETPOINT)[:, O_SPRING]
        np.testing.assert_allclose(lti.torque_response(controller, plant, omega), torque,
                                   rtol=1e-7)
        load = oracle_sine_load(oracle, heavy_plant, omega)
        np.testing.assert_allclose(lti.impedance(controller, plant, omega),
                                   load[:, O_SPRING] / load[:, LOAD_ANGLE], rtol=1e-9)


def oracle_violation(controller, plant, grid):
    heavy_plant = plant.replace(I_L=plant.I_L * HEAVY)
    load = oracle_sine_load(oracle_loop(controller, heavy_plant), heavy_plant, grid)
    return (load[:, O_SPRING] / load[:, LOAD_ANGLE]).imag > 0.0


def test_passivity_and_torque_bandwidth_of_the_locked_load(force):
    controller, _ = force['model_eso']
    grid = lti.frequency_grid(controller.dt, points=60)
    out = lti.analyze(controller.config, FORCE.plant, robustness=False, grid=grid,
                      controller=controller)
    violated = oracle_violation(controller, FORCE.plant, grid)
    assert violated.any() and out['passive'] is False
    for lo, hi in out['passivity_violation_band_rad_s']:
        inside = (grid >= lo) & (grid <= hi)
        assert violated[inside].all()
    assert sum(((grid >= lo) & (grid <= hi)).sum()
               for lo, hi in out['passivity_violation_band_rad_s']) == violated.sum()
    heavy = heavy_oracle(controller, FORCE.plant)
    assert out['torque_bandwidth_rad_s'] == pytest.approx(oracle_bandwidth(heavy, O_SPRING),
                                                          rel=1e-6)
    # the DOB at 10 rad/s (control 1 rad/s, P_F 10 rad/s) is passive on the whole grid
    slow = replace(FORCE, controller=dict(FORCE.controller, observer_bandwidth=10.0,
                                          control_bandwidth=1.0, feedforward_cutoff=10.0,
                                          q_filter_cutoff=10.0))
    config = slow.controller_config('dob')
    out = lti.analyze(config, FORCE.plant, robustness=False, grid=grid)
    assert not oracle_violation(SeaController(config), FORCE.plant, grid).any()
    assert out['passive'] is True and out['passivity_violation_band_rad_s'] == []


def test_the_violation_bands_follow_the_sign_of_im_z_to_the_end_of_the_grid():
    # model_eso with the observer at 10 rad/s, control 1 rad/s, P_F 5 rad/s: Im Z > 0 (with
    # the documented relative tolerance 1e-9 |Z|) from the lowest frequency to about 4 rad/s
    # and from about 490 rad/s to the last point, where Im Z is still 3e-9 |Z| (|Z| = 0.48)
    slow = replace(FORCE, controller=dict(FORCE.controller, observer_bandwidth=10.0,
                                          control_bandwidth=1.0, feedforward_cutoff=5.0))
    config = slow.controller_config('model_eso')
    out = lti.analyze(config, FORCE.plant, robustness=False)
    grid = lti.frequency_grid(config.dt)
    heavy_plant = FORCE.plant.replace(I_L=FORCE.plant.I_L * HEAVY)
    load = oracle_sine_load(oracle_loop(SeaController(config), heavy_plant), heavy_plant, grid)
    Z = load[:, O_SPRING] / load[:, LOAD_ANGLE]
    violated = np.concatenate([[False], Z.imag > 1e-9 * np.abs(Z), [False]])
    starts = np.flatnonzero(~violated[:-1] & violated[1:])
    ends = np.flatnonzero(violated[:-1] & ~violated[1:]) - 1
    expected = [[grid[a], grid[b]] for a, b in zip(starts, ends)]
    assert len(expected) == 2 and expected[0][0] == grid[0] and expected[1][1] == grid[-1]
    assert out['passive'] is False
    assert out['passivity_violation_band_rad_s'] == expected


def test_an_unstable_locked_load_leaves_the_force_criteria_none(force):
    # the plant's spring 30 times stiffer: the free loop is still stable, the locked one
    # is not (oracle: the free loop with the heavy load)
    controller, oracle = force['model_eso']
    plant = FORCE.plant.replace(k=FORCE.plant.k * 30.0)
    assert heavy_oracle(controller, plant).spectral_radius() > 1.0
    assert oracle_loop(controller, plant).spectral_radius() < 1.0
    out = lti.analyze(controller.config, plant, NOISE_DEG, robustness=False,
                      controller=controller)
    assert out['stable'] is True
    for key in ('torque_bandwidth_rad_s', 'passive', 'passivity_violation_band_rad_s'):
        assert key in out and out[key] is None, key
    assert out['noise_spring_torque_rms'] == pytest.approx(
        oracle_rms(oracle_loop(controller, plant), O_SPRING, NOISE_DEG), rel=1e-6)


# -- frequency_responses ---------------------------------------------------------------------
def test_frequency_responses_are_the_oracle_curves(force):
    controller, _ = force['model_eso']
    plant = FORCE.plant.replace(I_L=FORCE.plant.I_L * 2.0)       # not the controller's model
    oracle = oracle_loop(controller, plant)
    omega = np.array([0.5, 5.0, 50.0, 500.0])
    out = lti.frequency_responses(controller.config, plant, grid=omega, controller=controller)
    assert set(out) == {'omega', 'loop_gain', 'sensitivity', 'complementary',
                        'noise_to_torque_m', 'noise_to_torque_l', 'setpoint_to_output',
                        'load_to_output', 'impedance', 'torque_locked'}
    np.testing.assert_array_equal(out['omega'], omega)
    L = oracle_loop_gain(controller, plant, omega)
    np.testing.assert_allclose(out['loop_gain'], L, rtol=1e-6)
    np.testing.assert_allclose(out['sensitivity'], 1.0 / (1.0 + L), rtol=1e-6)
    np.testing.assert_allclose(out['complementary'], L / (1.0 + L), rtol=1e-6)
    for key, k in (('noise_to_torque_m', 0), ('noise_to_torque_l', 1)):
        noise = np.array([oracle.frequency_response(z, oracle.B_noise[:, [k]],
                                                    oracle.D_noise[:, [k]])[O_TORQUE, 0]
                          for z in z_of(omega, controller.dt)])
        np.testing.assert_allclose(out[key], noise, rtol=1e-6)
    np.testing.assert_allclose(out['setpoint_to_output'],
                               oracle_response(oracle, omega, O_SETPOINT)[:, O_SPRING],
                               rtol=1e-6)
    load = oracle_sine_load(oracle, plant, omega)[:, O_SPRING]
    np.testing.assert_allclose(out['load_to_output'], load, rtol=1e-6)
    heavy_plant = plant.replace(I_L=plant.I_L * HEAVY)
    heavy = oracle_loop(controller, heavy_plant)
    np.testing.assert_allclose(out['torque_locked'],
                               oracle_response(heavy, omega, O_SETPOINT)[:, O_SPRING],
                               rtol=1e-7)
    load = oracle_sine_load(heavy, heavy_plant, omega)
    np.testing.assert_allclose(out['impedance'], load[:, O_SPRING] / load[:, LOAD_ANGLE],
                               rtol=1e-9)


def test_frequency_responses_default_grid_and_position_mode():
    sc = load_scenario(SCENARIOS / 'position_nominal.yaml')
    config = sc.controller_config(sc.controllers[0])
    out = lti.frequency_responses(config)
    assert set(out) == {'omega', 'loop_gain', 'sensitivity', 'complementary',
                        'noise_to_torque_m', 'noise_to_torque_l', 'setpoint_to_output',
                        'load_to_output'}
    np.testing.assert_allclose(out['omega'], np.geomspace(0.01, 0.999 * math.pi * config.rate,
                                                          300), rtol=1e-12)
    oracle = oracle_loop(SeaController(config), config.model)
    np.testing.assert_allclose(out['setpoint_to_output'][::60],
                               oracle_response(oracle, out['omega'][::60],
                                               O_SETPOINT)[:, LOAD_ANGLE], rtol=1e-6)


# -- analyze_scenario, design_or_none, profile_load_frequency, _stationary_rms ---------------
def test_analyze_scenario_uses_the_scenario_plant_noise_and_load_and_reports_design_errors():
    # dob's Q-filter beyond Nyquist cannot be designed; model_eso (listed after it) can. The
    # plant's load is twice the model's
    plant = FORCE.plant.replace(I_L=FORCE.plant.I_L * 2.0)
    sc = replace(FORCE, controller=dict(FORCE.controller, q_filter_cutoff=5000.0),
                 controllers=['dob', 'model_eso'], plant=plant, noise_std_deg=NOISE_DEG)
    with pytest.raises(DesignError) as error:
        SeaController(sc.controller_config('dob'))
    out = lti.analyze_scenario(sc, robustness=False)
    assert list(out) == ['dob', 'model_eso']
    assert out['dob'] == {'design_error': str(error.value)}
    result = out['model_eso']
    assert 'stable_k_factor' not in result and 'stable_I_L_factor' not in result
    oracle = oracle_loop(SeaController(sc.controller_config('model_eso')), plant)
    assert result['spectral_radius'] == pytest.approx(oracle.spectral_radius(), abs=1e-9)
    assert result['load_frequency_rad_s'] == 3.0            # the scenario's load sine
    at_load = abs(oracle_sine_load(oracle, plant, [3.0])[0, O_SPRING])
    assert result['disturbance_gain_at_load_frequency'] == pytest.approx(at_load, rel=1e-6)
    assert result['noise_torque_rms'] == pytest.approx(oracle_rms(oracle, O_TORQUE, NOISE_DEG),
                                                       rel=1e-6)
    # the variants asked for, alone
    assert list(lti.analyze_scenario(sc, ['model_eso'], robustness=False)) == ['model_eso']


def test_analyze_scenario_searches_the_robustness_ranges_by_default():
    sc = replace(FORCE, controllers=['model_eso'])
    result = lti.analyze_scenario(sc)['model_eso']
    for key in ('stable_I_L_factor', 'stable_k_factor'):
        lo, hi = result[key]
        assert lo < 1.0 < hi               # the nominal plant is stable: factor 1 is inside


def test_design_or_none_returns_the_controller_or_the_design_error_message():
    config = FORCE.controller_config('model_eso')
    controller, error = lti.design_or_none(config)
    assert isinstance(controller, SeaController) and error is None
    assert controller.config == config
    bad = replace(config, observer_bandwidth=1e5)
    with pytest.raises(DesignError) as raised:
        SeaController(bad)
    assert lti.design_or_none(bad) == (None, str(raised.value))
    assert 'observer_bandwidth' in str(raised.value)


@pytest.mark.parametrize('spec, frequency', [
    (None, 0.0),
    ([{'type': 'sine', 'amplitude': 4.0, 'frequency': 3.0}], 3.0),
    ({'type': 'sine', 'amplitude': 1.0, 'frequency': 7.5}, 7.5),
    ([{'type': 'step', 'time': 1.0, 'final': 2.0},
      {'type': 'sine', 'amplitude': 1.0, 'frequency': 2.5},
      {'type': 'sine', 'amplitude': 1.0, 'frequency': 9.0}], 2.5),
    ({'type': 'step', 'time': 1.0, 'final': 2.0}, 0.0),
    (2.0, 0.0),
])
def test_profile_load_frequency_is_the_first_sine_or_zero(spec, frequency):
    value = lti.profile_load_frequency(spec)
    assert value == frequency and type(value) is float


def test_stationary_rms_without_noise_is_one_zero_per_output_row():
    M = np.diag([0.5, 0.2, 0.1])
    out = lti._stationary_rms(M, np.ones((3, 2)), np.ones((2, 3)), np.zeros((2, 2)),
                              np.zeros(2))
    np.testing.assert_array_equal(out, [0.0, 0.0])


# -- the robustness scan: its ZOH stack and its factor ranges -------------------------------------
# Every plant of the scenarios has four eigenvalues well away from zero, so the branch of
# lti._zoh_stack for |lambda dt| < 1e-8 (a free rigid-body mode, K_L = 0) is tested here:
# diagonal stacks against their closed-form ZOH (Phi = exp(lambda dt), Gamma = b (exp(lambda dt)
# - 1)/lambda, b dt at 0), the free plant against scipy.linalg.expm of the augmented matrix.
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
