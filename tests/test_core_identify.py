"""
Core (no ROS): identification targets of issue 10 on simulated runs of the project's plant.

Every run is ``core.runner.run_closed_loop`` of ``core.plant.SeaPlant`` (the actuator, unlike
Table 1 by 36-88 %) and a ``SeaController``: ``open_loop`` sends a 20 s Schroeder multisine
(0.5-100 Hz, 0.05 N m peak) as the motor torque, or ``model_eso`` holds zero spring torque
with the multisine as ``torque_excitation``. The fit sees only the recorded torque and the
noisy angles, as from a bag. The figures each test checks are in docs/identification.md.
"""
from dataclasses import replace
import json
import math
import re

from closed_loop import discrete_plant
import numpy as np
import pytest
from scipy import signal
from sea_adrc_ros.core import identify as identify_module
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.identify import (equation_error_fit, excitation_band, FitResult,
                                        frequency_response, IdentificationData, identify,
                                        model_frequency_response, motor_velocity_sign,
                                        segments_from_columns, simulate_angles, spring_resonance)
from sea_adrc_ros.core.model import state_space
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_closed_loop, run_scenario
from sea_adrc_ros.core.scenario import load_scenario

TRUTH = SeaParameters(I_M=7.5e-6, I_L=0.035, C_M=8.0e-6, C_L=0.3, K_L=0.3, k=0.8, N=20.0)
SIX = ('I_M', 'C_M', 'k', 'I_L', 'C_L', 'K_L')
MULTISINE = {'type': 'multisine', 'amplitude': 0.05, 'f_min': 0.5, 'f_max': 100.0,
             'lines': 100, 'period': 20.0}
RATE = 1000.0


def record(noise_deg, seed=3, variant='open_loop', duration=20.0, excitation=MULTISINE,
           truth=TRUTH, **plant_options):
    """Run the plant with ``variant`` and return the recording as the fit sees it."""
    if variant == 'open_loop':
        config = ControllerConfig.default('force', variant='open_loop', rate=RATE)
        setpoint = excitation
    else:
        config = ControllerConfig.default('force', variant=variant, rate=RATE,
                                          torque_excitation=excitation)
        setpoint = 0.0
    plant = SeaPlant(truth, 1.0 / RATE, noise_std_deg=(noise_deg, noise_deg), seed=seed,
                     **plant_options)
    columns, _ = run_closed_loop(plant, SeaController(config), setpoint,
                                 int(round(duration * RATE)))
    return segments_from_columns(columns['t'], columns['tau_m'], columns['theta_m_meas'],
                                 columns['theta_l_meas'], label=f'{variant} {noise_deg} deg')


def errors_and_z(fit):
    errors = fit.relative_errors(TRUTH)
    z = {n: (getattr(fit.params, n) - getattr(TRUTH, n)) / fit.standard_errors[n]
         for n in SIX}
    return errors, z


@pytest.fixture(scope='module')
def fit_low_noise():
    return identify(record(0.1))


@pytest.fixture(scope='module')
def fit_paper_noise():
    return identify(record(1.14))


def test_the_actuator_differs_from_table_1_by_30_to_100_percent():
    for name in SIX:
        change = abs(getattr(TRUTH, name) / getattr(SeaParameters(), name) - 1.0)
        assert 0.3 <= change <= 1.0, name


def test_open_loop_multisine_with_0p1_deg_noise_recovers_each_parameter_within_1_percent(
        fit_low_noise):
    errors, _ = errors_and_z(fit_low_noise)
    assert set(fit_low_noise.free) == set(SIX) and fit_low_noise.params.N == 20.0
    assert max(abs(e) for e in errors.values()) < 0.01, errors
    assert fit_low_noise.warnings == []
    assert fit_low_noise.noise_std == pytest.approx(np.deg2rad([0.1, 0.1]), rel=0.05)
    for fit in fit_low_noise.vaf:
        assert fit['theta_m'] > 99.9 and fit['theta_l'] > 99.0


def test_with_1p14_deg_noise_each_parameter_within_3_percent_and_3_standard_errors(
        fit_paper_noise):
    errors, z = errors_and_z(fit_paper_noise)
    assert max(abs(e) for e in errors.values()) < 0.03, errors
    assert max(abs(v) for v in z.values()) < 3.0, z
    assert all(fit_paper_noise.standard_errors[n] > 0 for n in SIX)
    assert fit_paper_noise.standard_errors['N'] == 0.0                  # fixed
    assert np.allclose(np.diag(fit_paper_noise.correlation), 1.0)


def test_standard_errors_scale_with_the_noise(fit_low_noise, fit_paper_noise):
    ratio = [fit_paper_noise.standard_errors[n] / fit_low_noise.standard_errors[n] for n in SIX]
    assert np.allclose(ratio, 11.4, rtol=0.25), ratio


def test_output_error_is_consistent_where_the_equation_error_start_is_biased(fit_paper_noise):
    start = fit_paper_noise.start
    bias = max(abs(getattr(start, n) / getattr(TRUTH, n) - 1.0) for n in SIX)
    assert bias > 0.1                                 # differentiated noise biases the start
    assert max(abs(e) for e in fit_paper_noise.relative_errors(TRUTH).values()) < 0.03


def test_coulomb_friction_the_model_lacks_stays_within_10_percent_but_shows_in_the_residual():
    fit = identify(record(0.1, coulomb_friction=5e-4))   # 1 % of the excitation's peak
    errors, _ = errors_and_z(fit)
    others = {n: e for n, e in errors.items() if n != 'C_M'}
    assert max(abs(e) for e in others.values()) < 0.10, errors
    # C_M absorbs the friction as an equivalent viscous damping (the motor's own C_M is tiny:
    # 8e-6 N m s/rad, 4e-5 N m at 5 rad/s against 5e-4 N m of friction); bounded, reported
    assert 0.0 < errors['C_M'] < 0.5, errors
    noise = np.deg2rad(0.1)
    assert fit.noise_std[0] > 10 * noise               # the misfit the residual plot shows
    spectrum = fit.residual_spectrum
    white = noise ** 2 * 2 / RATE                       # flat PSD of the noise [rad^2/Hz]
    assert np.median(spectrum['theta_m'][1:50]) > 100 * white
    assert any('theta_m is not white' in w for w in fit.warnings), fit.warnings


def test_coulomb_friction_in_the_model_recovers_all_six_and_the_friction_within_1_percent():
    friction = 5e-4
    fit = identify(record(0.1, coulomb_friction=friction), coulomb_friction=True)
    errors, _ = errors_and_z(fit)
    assert max(abs(e) for e in errors.values()) < 0.01, errors
    assert fit.coulomb_friction == pytest.approx(friction, rel=0.01)
    assert fit.noise_std[0] < 3 * np.deg2rad(0.1)      # the misfit above is gone
    assert fit.correlation.shape == (7, 7)              # six parameters and the friction
    assert fit.as_dict()['coulomb_friction'] == fit.coulomb_friction


def test_a_friction_term_on_a_plant_without_friction_finds_none(fit_low_noise):
    fit = identify(fit_low_noise.datasets, coulomb_friction=True)
    assert abs(fit.coulomb_friction) < 4 * fit.coulomb_friction_se < 1e-6
    errors, _ = errors_and_z(fit)
    assert max(abs(e) for e in errors.values()) < 0.01, errors
    assert fit_low_noise.coulomb_friction is None


def test_a_0p3_ms_command_delay_the_model_lacks_stays_within_10_percent():
    fit = identify(record(0.1, command_delay=3e-4))
    errors, _ = errors_and_z(fit)
    assert max(abs(e) for e in errors.values()) < 0.10, errors
    assert fit.noise_std[0] > 3 * np.deg2rad(0.1)      # visible in the residual
    assert any('theta_m is not white' in w for w in fit.warnings), fit.warnings


def test_closed_loop_with_torque_excitation_at_0p1_deg_noise_has_a_bias_below_1_percent():
    fit = identify(record(0.1, variant='model_eso'))
    errors, z = errors_and_z(fit)
    assert max(abs(e) for e in errors.values()) < 0.01, errors
    assert max(abs(v) for v in z.values()) < 4.0, z
    assert fit.warnings == []


def test_closed_loop_at_1p14_deg_noise_is_biased_and_the_fit_says_so():
    # model_eso feeds the angle noise back into the torque (its power then lies at 17-495 Hz,
    # above the resonance) and that torque is correlated with the output noise: the output
    # error fit is biased (this seed: I_M +9 %, k +8 %, I_L -24 %, K_L -8 %, C_M -> 0). The
    # fit must not pass that off as a good model: it warns on both excitation checks.
    fit = identify(record(1.14, variant='model_eso'))
    errors, _ = errors_and_z(fit)
    assert max(abs(e) for e in errors.values()) > 0.05, errors
    assert abs(errors['k']) < 0.15 and abs(errors['I_M']) < 0.15, errors
    poor = re.compile(r'^poor excitation: the condition number of the Jacobian is (\S+) '
                      r'\(> 10000\); some parameters are barely identifiable from this data$')
    matches = [m for m in map(poor.match, fit.warnings) if m]
    assert len(matches) == 1, fit.warnings
    assert float(matches[0].group(1)) == pytest.approx(fit.condition_number, rel=1e-2)
    assert any('does not cover the spring resonance' in w for w in fit.warnings), fit.warnings


def test_several_recordings_give_one_model():
    first = record(1.14, seed=11, duration=10.0)
    second = record(1.14, seed=12, duration=10.0, excitation=dict(MULTISINE, period=10.0))
    fit = identify(first + second)
    assert len(fit.vaf) == 2 and len(fit.initial_states) == 2
    assert max(abs(e) for e in fit.relative_errors(TRUTH).values()) < 0.03


def test_any_parameter_can_be_fixed_and_n_can_be_freed():
    segments = record(0.1, duration=10.0)
    wrong_k = TRUTH.replace(k=0.6)
    fixed = identify(segments, initial=wrong_k, fixed=('N', 'k'))
    assert fixed.params.k == 0.6 and 'k' not in fixed.free
    assert fixed.noise_std[1] > 2 * np.deg2rad(0.1)   # a wrong fixed k cannot fit the data
    free_n = identify(segments, initial=TRUTH.replace(N=18.0), fixed=())
    assert free_n.params.N == pytest.approx(20.0, rel=0.01)


def test_poor_excitation_below_the_resonance_is_warned():
    narrow = {'type': 'multisine', 'amplitude': 0.05, 'f_min': 0.2, 'f_max': 1.0,
              'lines': 8, 'period': 10.0}
    fit = identify(record(1.14, duration=10.0, excitation=narrow))
    assert spring_resonance(TRUTH) == pytest.approx(2.71, abs=0.01)
    assert any('does not cover the spring resonance' in w for w in fit.warnings), fit.warnings


def test_simulation_is_the_exact_zoh_model_and_the_frf_matches_the_data():
    rng = np.random.default_rng(0)
    u = rng.standard_normal(3000) * 0.01
    x0 = [0.01, -0.002, 0.3, 0.0]
    plant = SeaPlant(TRUTH, 1e-3, x0=x0)
    y_plant = []
    for value in u:
        y_plant.append(plant.measure())
        plant.step(value)
    assert np.allclose(simulate_angles(TRUTH, 1e-3, u, x0), y_plant, rtol=1e-9, atol=1e-12)
    u = rng.standard_normal(30000) * 0.01                 # from rest: no free response
    data = IdentificationData(1e-3, u, *simulate_angles(TRUTH, 1e-3, u).T)
    f, H, coherence = frequency_response(data, nperseg=2048)
    for j, high in ((0, 100.0), (1, 20.0)):        # theta_l falls as f^-4: leakage above
        band = (f > 1.0) & (f < high)
        model = model_frequency_response(TRUTH, 1e-3, f[band])[:, j]
        assert np.median(np.abs(H[band, j] / model - 1.0)) < 0.05
        assert np.median(coherence[band, j]) > 0.9


@pytest.mark.parametrize('columns, words', [
    ({'tau_m': np.full(2000, np.nan)}, 'no torque commands'),
    ({'tau_m': np.full(2000, 0.01)}, 'no excitation'),
    ({'t': np.arange(300) * 1e-3}, 'too short'),
])
def test_unsuitable_recordings_end_in_one_clear_error(columns, words):
    n = columns.get('t', np.arange(2000) * 1e-3).size
    data = {'t': np.arange(n) * 1e-3, 'tau_m': np.sin(np.arange(n)), 'theta_m_meas': np.zeros(n),
            'theta_l_meas': np.zeros(n)}
    data.update(columns)
    with pytest.raises(InputError, match=words) as error:
        segments_from_columns(data['t'], data['tau_m'], data['theta_m_meas'],
                              data['theta_l_meas'], label='bag.mcap')
    assert '\n' not in str(error.value) and 'bag.mcap' in str(error.value)


def test_model_eso_on_the_identified_model_matches_its_run_on_the_true_model(fit_paper_noise):
    base = load_scenario('config/scenarios/force_nominal.yaml')
    runs = {}
    for label, model in (('true', TRUTH), ('identified', fit_paper_noise.params),
                         ('table_1', SeaParameters())):
        scenario = replace(base, plant=TRUTH, controller_model=model)
        record_ = run_scenario(scenario, 'model_eso')
        error = record_.output - record_.columns['setpoint']
        runs[label] = float(np.sqrt(np.mean(error ** 2)))
    assert abs(runs['identified'] / runs['true'] - 1.0) < 0.05, runs
    assert abs(runs['table_1'] / runs['true'] - 1.0) > 0.05, runs    # the wrong model differs


# -- frequency and time responses on small synthetic signals (no fit) -----------------------------
# The H1 estimate of a pure gain on a sine (by hand: the gain, coherence 1), its default Welch
# segment and a torque without power (H = 0, not NaN); the model's FRF and the simulated angles
# against an independent discretisation (scipy.signal.cont2discrete, dlsim), with inputs shaped
# or typed other than the plain float vector.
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
def test_spring_resonance_is_the_two_inertia_frequency_by_hand():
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


# -- the plain recursion: a plant whose modal form is defective -----------------------------------
# undamped, no load spring: eigenvalues 0, 0 (a Jordan block: defective) and +-j sqrt(3)
FREE = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.0, C_L=0.0, K_L=0.0, k=3.0, N=2.0)


# -- simulate_angles on the plain recursion -------------------------------------------------
def test_simulate_angles_of_a_defective_plant_against_dlsim():
    dt = 0.01
    m = state_space(FREE)
    assert np.linalg.cond(np.linalg.eig(m.A)[1]) > 1e10      # the modal form is refused
    Phi, Gamma, C, D, _ = signal.cont2discrete((m.A, m.B_u, m.C, np.zeros((2, 1))), dt,
                                               method='zoh')
    t = np.arange(300) * dt
    torque = 0.2 + np.sin(5.0 * t) * np.cos(1.3 * t)          # no zero sample in a row
    x0 = np.array([0.1, -0.2, 0.5, 0.3])
    _, expected, _ = signal.dlsim((Phi, Gamma, C, D, dt), torque, x0=x0)
    y = simulate_angles(FREE, dt, torque, x0)
    assert y.shape == (300, 2) and np.all(np.isfinite(y))
    np.testing.assert_allclose(y, expected, rtol=1e-10, atol=1e-12)
    # and from rest: the rigid-body drift of a mean torque grows like t^2 (0.2 N m)
    _, rest, _ = signal.dlsim((Phi, Gamma, C, D, dt), torque)
    np.testing.assert_allclose(simulate_angles(FREE, dt, torque), rest, rtol=1e-10,
                               atol=1e-12)


# -- the helpers around the fit, on hand-made inputs ----------------------------------------------
# motor_velocity_sign (the friction regressor) against the known sign of a sine's slope, an
# independent Savitzky-Golay derivative (a quadratic numpy.polyfit over each 11 ms window,
# scipy's interp edges) and central differences by hand; segments_from_columns splitting hand-
# made columns at NaNs and time gaps; FitResult.as_dict (the --json fit report) and
# relative_errors of a FitResult built by hand.
def _savgol_slope(x, window, dt):
    """Return the slope of a quadratic least-squares fit over each window (scipy's interp)."""
    half, n = window // 2, x.size
    k = np.arange(window) * dt
    slope = np.empty(n)
    for i in range(half, n - half):             # interior: the fit's slope at its centre
        slope[i] = np.polyval(np.polyder(np.polyfit(k, x[i - half:i + half + 1], 2)), k[half])
    for first, rows in ((0, range(half)), (n - window, range(n - half, n))):   # edges
        poly = np.polyder(np.polyfit(k, x[first:first + window], 2))
        for i in rows:
            slope[i] = np.polyval(poly, k[i - first])
    return slope


def _central_differences(x, dt):
    """Return np.gradient's slope by hand: central inside, one-sided at both ends."""
    slope = np.empty(x.size)
    slope[1:-1] = (x[2:] - x[:-2]) / (2.0 * dt)
    slope[0], slope[-1] = (x[1] - x[0]) / dt, (x[-1] - x[-2]) / dt
    return slope


def _noise(samples, seed=7):
    return np.random.default_rng(seed).standard_normal(samples)


# -- motor_velocity_sign --------------------------------------------------------------------
@pytest.mark.parametrize('smooth', [True, False])
def test_velocity_sign_of_a_sine_is_the_sign_of_its_cosine(smooth):
    # theta = sin(w t + phi): the slope's sign is that of cos(w t + phi). Inside, both
    # derivatives are cos(w t + phi) times a positive factor (antisymmetric weights on a
    # sine); at 3.7 Hz and phase 0.4 no sample is near a turn, nor are the ends
    dt = 1e-3
    t = np.arange(1000) * dt
    phase = 2.0 * math.pi * 3.7 * t + 0.4
    expected = np.sign(np.cos(phase))
    assert set(expected) == {-1.0, 1.0}
    assert np.array_equal(motor_velocity_sign(np.sin(phase), dt, smooth=smooth), expected)


def test_velocity_sign_of_a_standing_motor_by_differences_is_zero():
    # zero velocity gives 0 (no friction torque), not +1 or -1: np.gradient of a constant
    # is exactly 0, for a short record and for the prediction (smooth=False)
    for samples, smooth in ((3, True), (11, True), (200, False)):
        sign = motor_velocity_sign(np.full(samples, 0.25), 1e-3, smooth=smooth)
        assert np.array_equal(sign, np.zeros(samples))


@pytest.mark.parametrize('angle', [0.25, 10.0, -37.3, 1000.0])
def test_a_measured_motor_at_rest_has_no_friction_sign(angle):
    # The Savitzky-Golay derivative of a constant angle is rounding (1e-13 rad/s at 10 rad),
    # whose sign used to come out as a random mix of +1 and -1: an encoder at rest got the
    # full +-F_c friction torque. At rest it is 0, before, between and after motion, while a
    # slow real motion (1e-2 rad/s, the velocity resolution of a 1e-4 rad encoder over the
    # 11 ms window) keeps its sign.
    dt = 1e-3
    t = np.arange(300) * dt
    ramp = np.clip(t - 0.1, 0.0, 0.1) * 1e-2            # rest, 0.1 s at 1e-2 rad/s, rest
    sign = motor_velocity_sign(angle + ramp, dt)
    assert np.array_equal(sign[:90], np.zeros(90))       # the window is 11 samples
    assert np.array_equal(sign[115:195], np.ones(80))
    assert np.array_equal(sign[210:], np.zeros(90))
    assert np.array_equal(motor_velocity_sign(np.full(300, angle), dt), np.zeros(300))


def test_measured_angles_are_differentiated_by_an_11_ms_quadratic_savgol_filter():
    # at 1 kHz the window is 2 round(5) + 1 = 11 samples; on white noise every other window
    # length or polynomial order changes many signs
    dt = 1e-3
    x = _noise(60)
    expected = np.sign(_savgol_slope(x, 11, dt))
    assert np.array_equal(motor_velocity_sign(x, dt), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 9, dt)))
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 13, dt)))


def test_a_slow_sample_rate_keeps_a_five_sample_window():
    # at 100 Hz 0.005/dt rounds to 0 (half to even): the window is the floor of 5 samples
    dt = 0.01
    x = _noise(30, seed=3)
    assert np.array_equal(motor_velocity_sign(x, dt), np.sign(_savgol_slope(x, 5, dt)))
    assert not np.array_equal(np.sign(_savgol_slope(x, 5, dt)),
                              np.sign(_savgol_slope(x, 7, dt)))


def test_a_recording_no_longer_than_the_window_takes_central_differences():
    # 11 samples at 1 kHz: not longer than the 11-sample window, so np.gradient's slope
    dt = 1e-3
    x = _noise(11, seed=5)
    expected = np.sign(_central_differences(x, dt))
    assert np.array_equal(motor_velocity_sign(x, dt), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 11, dt)))


def test_a_short_recording_by_hand_with_a_standstill():
    # slopes (1, 0.5, 0, 1, 2)/dt: the flat middle (0) is no motion
    sign = motor_velocity_sign([0.0, 1.0, 1.0, 1.0, 3.0], 1e-3)
    assert np.array_equal(sign, [1.0, 1.0, 0.0, 1.0, 1.0])


def test_a_noise_free_prediction_takes_central_differences():
    # smooth=False (the model's prediction): np.gradient's slope even on a long record
    dt = 1e-3
    x = _noise(60, seed=11)
    expected = np.sign(_central_differences(x, dt))
    assert np.array_equal(motor_velocity_sign(x, dt, smooth=False), expected)
    assert not np.array_equal(expected, np.sign(_savgol_slope(x, 11, dt)))


# -- segments_from_columns ------------------------------------------------------------------
def test_columns_split_at_unanswered_samples_and_time_gaps():
    # 20 samples 1 ms apart; the step 3 -> 4 is 1.2 ms (20 % off: no gap), 7 -> 8 is 1.3 ms
    # (30 % off: a gap), torque 13 and theta_l 17 are NaN. With min_samples 3 the segments
    # are 0-7, 8-12 and 14-16; 18-19 is too short
    steps = np.full(19, 1e-3)
    steps[3], steps[7] = 1.2e-3, 1.3e-3
    t = np.concatenate([[0.0], np.cumsum(steps)])
    u = np.sin(np.arange(20.0))
    ym, yl = 0.1 * np.arange(20.0), -0.2 * np.arange(20.0)
    u[13], yl[17] = np.nan, np.nan
    segments = segments_from_columns(t, u, ym, yl, label='bag', min_samples=3)
    assert [s.samples for s in segments] == [8, 5, 3]
    for s, (a, b) in zip(segments, ((0, 8), (8, 13), (14, 17))):
        assert isinstance(s, IdentificationData) and s.label == 'bag'
        assert s.dt == pytest.approx(1e-3, rel=1e-9)            # the median step
        assert np.array_equal(s.torque, u[a:b]) and np.array_equal(s.theta_m, ym[a:b])
        assert np.array_equal(s.theta_l, yl[a:b])


def test_a_step_exactly_a_quarter_period_off_is_no_gap_and_a_last_step_gap_ends_a_segment():
    # period 1 s (the median; binary-exact times): a step of 1.25 s is exactly 25 % off, the
    # limit of "more than 25 %", so no gap; a gap in the very last step still ends the
    # segment before it (the last sample alone is too short and dropped)
    t = np.array([0.0, 1.0, 2.0, 3.25, 4.25, 5.25, 6.25, 7.25, 8.25, 20.0])
    u = np.sin(np.arange(10.0))
    ym, yl = 0.1 * np.arange(10.0), -0.2 * np.arange(10.0)
    segments = segments_from_columns(t, u, ym, yl, label='bag', min_samples=3)
    assert [s.samples for s in segments] == [9]
    assert np.array_equal(segments[0].torque, u[:9])


def test_no_long_enough_stretch_is_refused_with_its_length_in_seconds():
    # min_samples 4 at a 10 ms period: 0.04 s, named in the message (each stretch has 3)
    t = np.arange(7) * 0.01
    u = np.array([0.0, 1.0, 0.5, np.nan, 0.2, 0.1, 0.3])
    with pytest.raises(InputError) as error:
        segments_from_columns(t, u, np.zeros(7), np.zeros(7), label='run.mcap', min_samples=4)
    assert str(error.value) == ('run.mcap: too short to identify: no contiguous stretch of '
                                '4 answered samples (0.04 s)')


def test_two_samples_are_enough_when_min_samples_allows_and_the_label_defaults_to_empty():
    segments = segments_from_columns([0.0, 0.01], [0.0, 1.0], [0.0, 0.5], [0.0, 0.1],
                                     min_samples=2)
    assert len(segments) == 1
    s = segments[0]
    assert s.samples == 2 and s.dt == 0.01 and s.label == ''
    assert np.array_equal(s.torque, [0.0, 1.0])


def test_a_single_sample_is_refused_with_its_count():
    with pytest.raises(InputError) as error:
        segments_from_columns([0.0], [1.0], [0.0], [0.0], label='bag.mcap')
    assert str(error.value) == 'bag.mcap: 1 samples, too short to identify (at least 500)'


def test_sample_times_that_stand_still_are_refused():
    # a median step of 0 s is no sample period: refused here, not as a 0 s IdentificationData
    n = 600
    with pytest.raises(InputError) as error:
        segments_from_columns(np.zeros(n), np.sin(np.arange(n)), np.zeros(n), np.zeros(n),
                              label='bag.mcap')
    assert str(error.value) == 'bag.mcap: sample times do not increase'


def test_a_recording_without_commands_says_which_topic_may_be_missing():
    n = 600
    with pytest.raises(InputError) as error:
        segments_from_columns(np.arange(n) * 1e-3, np.full(n, np.nan), np.zeros(n),
                              np.zeros(n), label='bag.mcap')
    assert str(error.value) == ('bag.mcap: no torque commands answering the measurements '
                                '(no command topic?)')


# -- FitResult ------------------------------------------------------------------------------
# powers of two, so that the ratios below are exact
PARAMS = SeaParameters(I_M=0.5, I_L=2.0, C_M=0.25, C_L=0.125, K_L=1.0, k=4.0, N=2.0)


START = SeaParameters(I_M=1.0, I_L=1.0, C_M=0.5, C_L=0.5, K_L=2.0, k=8.0, N=2.0)


def _fit(**changes):
    data = IdentificationData(0.002, np.sin(np.arange(6.0)), np.zeros(6), np.zeros(6), 'a.mcap')
    values = {
        'params': PARAMS, 'free': ('I_M', 'k'),
        'standard_errors': {'I_M': 0.0625, 'I_L': 0.0, 'C_M': 0.0, 'C_L': 0.0, 'K_L': 0.0,
                            'k': 1.0, 'N': 0.0},
        'correlation': np.array([[1.0, -0.5], [-0.5, 1.0]]),
        'nrmse': [{'theta_m': 0.01, 'theta_l': 0.02}],
        'vaf': [{'theta_m': 99.99, 'theta_l': 99.96}],
        'noise_std': np.array([math.pi / 180.0, math.pi / 90.0]),
        'condition_number': 12.5, 'warnings': ['w1', 'w2'],
        'residual_spectrum': {'f': np.zeros(3), 'theta_m': np.zeros(3),
                              'theta_l': np.zeros(3)},
        'predictions': [np.zeros((6, 2))], 'initial_states': [np.zeros(4)],
        'offsets': [np.zeros(2)], 'band': (0.5, 40.0), 'resonance': 7.25, 'start': START,
        'cost': 0.375, 'evaluations': 42, 'datasets': [data], 'coulomb_friction': 0.03,
        'coulomb_friction_se': 0.004}
    values.update(changes)
    return FitResult(**values)


def test_as_dict_is_the_json_fit_report_with_its_keys_and_units():
    d = _fit().as_dict()
    noise_deg = d.pop('noise_std_deg')                      # rad -> deg: 1 and 2 degrees
    assert noise_deg == pytest.approx([1.0, 2.0], rel=1e-12)
    assert d == {
        'parameters': {'I_M': 0.5, 'I_L': 2.0, 'C_M': 0.25, 'C_L': 0.125, 'K_L': 1.0,
                       'k': 4.0, 'N': 2.0},
        'free': ['I_M', 'k'],
        'standard_errors': {'I_M': 0.0625, 'I_L': 0.0, 'C_M': 0.0, 'C_L': 0.0, 'K_L': 0.0,
                            'k': 1.0, 'N': 0.0},
        'relative_standard_errors': {'I_M': 0.125, 'k': 0.25},     # SE / estimate
        'start': {'I_M': 1.0, 'I_L': 1.0, 'C_M': 0.5, 'C_L': 0.5, 'K_L': 2.0, 'k': 8.0,
                  'N': 2.0},
        'nrmse': [{'theta_m': 0.01, 'theta_l': 0.02}],
        'vaf_percent': [{'theta_m': 99.99, 'theta_l': 99.96}],
        'condition_number': 12.5,
        'excitation_band_hz': [0.5, 40.0],
        'spring_resonance_hz': 7.25,
        'correlation': [[1.0, -0.5], [-0.5, 1.0]],
        'warnings': ['w1', 'w2'],
        'cost': 0.375, 'evaluations': 42,
        'recordings': [{'label': 'a.mcap', 'samples': 6, 'dt': 0.002}],
        'coulomb_friction': 0.03,
        'coulomb_friction_standard_error': 0.004,
    }
    assert json.loads(json.dumps(_fit().as_dict())) == _fit().as_dict()   # JSON-ready


def test_as_dict_without_friction_reports_none():
    d = _fit(coulomb_friction=None, coulomb_friction_se=None).as_dict()
    assert d['coulomb_friction'] is None and d['coulomb_friction_standard_error'] is None


def test_relative_errors_are_of_the_free_parameters_against_the_truth():
    # (0.5 - 0.4)/0.4 = 0.25 and (4 - 5)/5 = -0.2; the fixed ones are not reported
    truth = SeaParameters(I_M=0.4, I_L=2.0, C_M=0.25, C_L=0.125, K_L=1.0, k=5.0, N=2.0)
    errors = _fit().relative_errors(truth)
    assert set(errors) == {'I_M', 'k'}
    assert errors['I_M'] == pytest.approx(0.25, rel=1e-12)
    assert errors['k'] == pytest.approx(-0.2, rel=1e-12)


@pytest.mark.parametrize('dt', [0.0, -1e-3, math.nan, math.inf, '0.001'])
def test_a_sample_period_that_is_not_a_positive_number_is_refused_by_name(dt):
    # each of the three conditions on its own refuses (a negative period is a finite float,
    # zero is not > 0), and the message names the recording, or "data" without a label
    samples = np.zeros(3)
    with pytest.raises(InputError) as error:
        IdentificationData(dt, samples, samples, samples, 'run.mcap')
    assert str(error.value) == f'run.mcap: sample period must be > 0 s, got {dt!r}'
    with pytest.raises(InputError) as error:
        IdentificationData(dt, samples, samples, samples)
    assert str(error.value) == f'data: sample period must be > 0 s, got {dt!r}'


def test_identification_data_stores_flat_float_columns_and_a_float_period():
    # a (3, 1) column of integers becomes a flat float64 array; an integer period a float
    data = IdentificationData(1, [[1], [2], [3]], [0, 1, 2], np.array([[0], [0], [1]]), 'a')
    for column in (data.torque, data.theta_m, data.theta_l):
        assert column.shape == (3,) and column.dtype == np.float64
    assert type(data.dt) is float and data.dt == 1.0
    assert np.array_equal(data.torque, [1.0, 2.0, 3.0])


@pytest.mark.parametrize('label, who', [('run.mcap', 'run.mcap'), ('', 'data')])
def test_identification_data_names_a_length_mismatch_and_a_non_finite_column(label, who):
    ok, short = np.zeros(3), np.zeros(2)
    with pytest.raises(InputError) as error:
        IdentificationData(1e-3, ok, short, ok, label)
    assert str(error.value) == f'{who}: torque and angles differ in length'
    for name in ('torque', 'theta_m', 'theta_l'):
        columns = {'torque': ok, 'theta_m': ok, 'theta_l': ok, name: np.array([0.0, np.nan, 0.0])}
        with pytest.raises(InputError) as error:
            IdentificationData(1e-3, columns['torque'], columns['theta_m'], columns['theta_l'],
                               label)
        assert str(error.value) == f'{who}: {name} holds non-finite values'


# -- the fit on recordings simulated by cont2discrete (tests/closed_loop.py) ----------------------
TRUE = SeaParameters()


def angles_from_rest(params, dt, torque):
    """Return ``[theta_M, theta_L]`` [rad] at each sample, from rest, by the ZOH recursion."""
    Phi, Gamma = discrete_plant(params, dt)
    x, theta = np.zeros(4), np.empty((len(torque), 2))
    for i, u in enumerate(torque):
        theta[i] = x[:2]
        x = Phi @ x + Gamma[:, 0] * u
    return theta


def run_of(torque, dt):
    """Return the open-loop run of the Table 1 plant under ``torque`` [N m]."""
    theta = angles_from_rest(TRUE, dt, torque)
    return IdentificationData(dt, torque, theta[:, 0], theta[:, 1])


def recording(dt, seconds=2.0):
    """Simulate an open-loop run at period ``dt`` [s]: torque [N m], the two angles [rad]."""
    t = np.arange(int(round(seconds / dt))) * dt
    return run_of(0.02 * (np.sin(2 * np.pi * 1.3 * t) + 0.6 * np.sin(2 * np.pi * 4.1 * t)
                          + 0.3 * np.sin(2 * np.pi * 9.7 * t)), dt)


@pytest.mark.parametrize('rate, cutoff', [(500.0, 50.0), (1000.0, 100.0), (2000.0, 100.0)])
def test_equation_error_fit_low_pass_defaults_to_a_tenth_of_the_rate_at_most_100_hz(
        rate, cutoff):
    data = recording(1.0 / rate)
    start = TRUE.replace(I_L=2 * TRUE.I_L, C_L=0.5 * TRUE.C_L, k=1.5 * TRUE.k)
    free = ('I_L', 'C_L', 'k', 'K_L')
    default = equation_error_fit([data], start, free).as_dict()
    explicit = equation_error_fit([data], start, free, cutoff=cutoff).as_dict()
    assert default == explicit
    # the estimates moved from the start, so the low pass did shape them
    for name in free:
        assert default[name] != start.as_dict()[name]
    other = equation_error_fit([data], start, free, cutoff=0.8 * cutoff).as_dict()
    assert other != default


def test_equation_error_fit_recovers_a_noise_free_plant_from_a_wrong_start():
    # noise-free, 1 kHz, every parameter free and started 0.5-2x off: the regressions on the
    # filtered derivatives land within 0.1 % for k and the load (0.02 % seen), 0.5 % for
    # I_M (0.14 % seen) and 10 % for the tiny motor damping C_M (4.3 % seen: the filter's
    # bias on w_M)
    start = TRUE.replace(I_M=2 * TRUE.I_M, C_M=2 * TRUE.C_M, I_L=2 * TRUE.I_L,
                         C_L=0.5 * TRUE.C_L, k=1.5 * TRUE.k, K_L=0.5 * TRUE.K_L)
    free = ('I_M', 'C_M', 'k', 'I_L', 'C_L', 'K_L')
    estimate = equation_error_fit([recording(1e-3)], start, free).as_dict()
    tolerance = {'I_M': 5e-3, 'C_M': 0.1, 'k': 1e-3, 'I_L': 1e-3, 'C_L': 1e-3, 'K_L': 1e-3}
    for name in free:
        assert estimate[name] == pytest.approx(TRUE.as_dict()[name], rel=tolerance[name]), name


@pytest.mark.parametrize('samples', [40, 76, 499])
def test_equation_error_fit_takes_a_short_recording(samples):
    # under 76 samples the filter's padding shrinks to the data (samples - 1); under 500
    # the trim is a tenth of the samples at each end
    data = recording(1e-3, seconds=samples * 1e-3)
    assert data.samples == samples
    estimate = equation_error_fit([data], TRUE, ('I_L', 'C_L', 'k', 'K_L')).as_dict()
    assert all(np.isfinite(v) and v > 0 for v in estimate.values())


def test_equation_error_fit_subtracts_the_known_parameters():
    # the motor's I_M and C_M known (true), the rest free from a 0.5-2x start: the known
    # terms are moved to the right-hand side, and the free ones land as in the all-free fit
    start = TRUE.replace(I_L=2 * TRUE.I_L, C_L=0.5 * TRUE.C_L, k=1.5 * TRUE.k,
                         K_L=0.5 * TRUE.K_L)
    free = ('k', 'I_L', 'C_L', 'K_L')
    estimate = equation_error_fit([recording(1e-3)], start, free).as_dict()
    assert estimate['I_M'] == TRUE.I_M and estimate['C_M'] == TRUE.C_M
    for name in free:
        assert estimate[name] == pytest.approx(TRUE.as_dict()[name], rel=1e-3), name


def test_equation_error_fit_keeps_the_start_of_a_regressor_that_is_all_zero():
    # a locked motor (theta_M = 0): the I_M and C_M columns are zero and keep their start
    # values; the spring column alone gives k from u = -k theta_L / N (the load equation
    # has no free parameter here)
    t = np.arange(2000) * 1e-3
    theta_l = 0.05 * np.sin(2 * np.pi * 2.0 * t) + 0.02 * np.sin(2 * np.pi * 7.0 * t)
    data = IdentificationData(1e-3, -TRUE.k * theta_l / TRUE.N, np.zeros_like(t), theta_l)
    start = TRUE.replace(I_M=2 * TRUE.I_M, C_M=2 * TRUE.C_M, k=1.5 * TRUE.k)
    estimate = equation_error_fit([data], start, ('I_M', 'C_M', 'k')).as_dict()
    assert estimate['I_M'] == start.I_M and estimate['C_M'] == start.C_M
    assert estimate['k'] == pytest.approx(TRUE.k, rel=1e-6)


def test_identify_recovers_the_angle_offsets_of_each_encoder():
    # noise-free run with the encoders' zeros off by +0.3 rad (motor) and -0.1 rad (load):
    # each offset is its own regressor, weighted like its own angle
    d = recording(1e-3)
    shifted = IdentificationData(d.dt, d.torque, d.theta_m + 0.3, d.theta_l - 0.1)
    result = identify([shifted], TRUE.replace(I_L=1.3 * TRUE.I_L, k=0.8 * TRUE.k),
                      fixed=('N', 'I_M', 'C_M'))
    data = shifted
    np.testing.assert_allclose(result.offsets[0], [0.3, -0.1], rtol=0, atol=1e-9)
    for name in ('I_L', 'C_L', 'K_L', 'k'):
        assert getattr(result.params, name) == pytest.approx(getattr(TRUE, name), rel=1e-6)
    # what the report says of it: the plant started at rest (4 states, no offsets in them),
    # a perfect fit (NRMSE ~0, VAF ~100 %), a finite cost (in the reweighted units: about
    # half the number of residuals) and a finite condition number
    assert result.initial_states[0].shape == (4,)
    np.testing.assert_allclose(result.initial_states[0], 0.0, rtol=0, atol=1e-9)
    assert set(result.nrmse[0]) == {'theta_m', 'theta_l'}
    assert all(0.0 <= v < 1e-6 for v in result.nrmse[0].values())
    assert all(99.9999 < v <= 100.0 for v in result.vaf[0].values())
    assert 0.0 < result.cost < 2 * data.samples
    assert 1.0 <= result.condition_number < 1e6


def test_identify_with_coulomb_friction_takes_a_motor_at_rest():
    # the first 0.3 s without torque: the motor stands still, sign(omega_M) is 0 there and
    # the friction regressor must be 0, not a division; friction-free data give ~0 friction
    d = recording(1e-3)
    torque = d.torque.copy()
    rest = 300
    torque[:rest] = 0.0
    data = run_of(torque, d.dt)
    with np.errstate(divide='raise', invalid='raise'):
        result = identify([data], TRUE.replace(I_L=1.3 * TRUE.I_L, k=0.8 * TRUE.k),
                          fixed=('N', 'I_M', 'C_M'), coulomb_friction=True)
    assert abs(result.coulomb_friction) < 1e-6 * np.std(torque)
    for name in ('I_L', 'C_L', 'K_L', 'k'):
        assert getattr(result.params, name) == pytest.approx(getattr(TRUE, name), rel=1e-5)


def test_fit_statistics_are_the_nrmse_and_vaf_by_hand():
    # y = [sin, 2 + cos] over whole periods, y_hat off by 0.1 sin and by a constant 0.2
    t = np.linspace(0.0, 2 * np.pi, 1000, endpoint=False)
    y = np.column_stack([np.sin(t), 2.0 + np.cos(t)])
    y_hat = np.column_stack([0.9 * np.sin(t), 2.2 + np.cos(t)])
    nrmse, vaf = identify_module._fit_statistics(y, y_hat)
    # NRMSE = |e| / |y - mean y|: 0.1 for the sine, 0.2 sqrt(1000) / sqrt(500) for the cosine
    assert nrmse['theta_m'] == pytest.approx(0.1, rel=1e-12)
    assert nrmse['theta_l'] == pytest.approx(0.2 * np.sqrt(2.0), rel=1e-12)
    # VAF = 100 (1 - var e / var y): var e = 0.01 * 0.5 of var y = 0.5; a constant error has
    # no variance
    assert vaf['theta_m'] == pytest.approx(99.0, rel=1e-12)
    assert vaf['theta_l'] == pytest.approx(100.0, rel=1e-12)
    flat = np.ones((10, 2))
    nrmse, vaf = identify_module._fit_statistics(flat, flat)
    assert nrmse == {'theta_m': np.inf, 'theta_l': np.inf}
    assert vaf == {'theta_m': -np.inf, 'theta_l': -np.inf}


def test_identify_names_an_empty_list_of_recordings():
    with pytest.raises(InputError, match=r'^no recordings to identify from$'):
        identify([])


def test_identify_starts_from_the_initial_values_alone_without_the_equation_error_start():
    data = recording(1e-3)
    start = TRUE.replace(I_L=1.3 * TRUE.I_L, k=0.8 * TRUE.k)
    fixed = ('N', 'I_M', 'C_M')
    alone = identify([data], start, fixed=fixed, equation_error_start=False)
    assert alone.start is start
    both = identify([data], start, fixed=fixed)
    # noise-free: the equation-error start already explains the data, so it is the one used
    assert both.start == equation_error_fit([data], start, ('I_L', 'C_L', 'K_L', 'k'))
    assert both.start != start


def test_residuals_of_an_invalid_parameter_vector_are_a_flat_1e6_of_full_length():
    # exp(800) overflows and exp(-800) is 0: not valid SeaParameters; the optimiser gets a
    # flat residual of the usual length (2 angles x samples, all recordings) and steps back
    data = recording(1e-3, seconds=0.5)
    problem = identify_module._Problem([data, data], TRUE, ('I_L', 'k'), True)
    for vector in ([800.0, 0.0], [-800.0, 0.0]):
        with np.errstate(over='ignore'):
            r = problem.residuals(np.array(vector))
        np.testing.assert_array_equal(r, np.full(2 * 2 * 500, 1e6))


def test_simulate_angles_of_a_plant_with_a_free_rigid_body_mode_matches_the_recursion():
    # K_L = 0: the load is not tied to ground, one eigenvalue is exactly 0 (its hold is dt)
    free = TRUE.replace(K_L=0.0)
    dt = 1e-3
    torque = recording(dt, seconds=0.5).torque
    expected = angles_from_rest(free, dt, torque)
    with np.errstate(divide='raise', invalid='raise'):     # the zero mode divides nothing
        angles = identify_module.simulate_angles(free, dt, torque)
    np.testing.assert_allclose(angles, expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_identify_counts_the_evaluations_of_the_reweighted_refit_too():
    data = recording(1e-3)
    start = TRUE.replace(I_L=1.3 * TRUE.I_L, k=0.8 * TRUE.k)
    fixed = ('N', 'I_M', 'C_M')
    once = identify([data], start, fixed=fixed, reweight=False)
    refit = identify([data], start, fixed=fixed)
    assert once.evaluations > 0
    assert refit.evaluations > once.evaluations
    assert once.coulomb_friction is None and once.coulomb_friction_se is None


def test_identify_warns_of_a_band_below_the_resonance_with_both_band_edges():
    # sines at 0.3 and 0.6 Hz, far below the spring resonance (2.52 Hz for Table 1)
    dt = 1e-3
    t = np.arange(4000) * dt
    torque = 0.02 * (np.sin(2 * np.pi * 0.3 * t) + np.sin(2 * np.pi * 0.6 * t))
    result = identify([run_of(torque, dt)], TRUE, fixed=('N', 'I_M', 'C_M'))
    low, high = identify_module.excitation_band(torque, dt)
    assert 0.0 <= low < high < 2.0
    assert (f'the excitation band {low:.3g}-{high:.3g} Hz does not cover the spring '
            f'resonance at 2.52 Hz: excite across it') in result.warnings


def test_identify_names_a_fit_with_nothing_free_and_a_recording_without_excitation():
    data = recording(1e-3, seconds=0.2)
    with pytest.raises(InputError, match=r'^every parameter is fixed: nothing to identify$'):
        identify([data], TRUE, fixed=tuple(TRUE.as_dict()))
    still = IdentificationData(1e-3, np.full(200, 0.1), data.theta_m, data.theta_l)
    with pytest.raises(InputError, match=r'^a recording: no excitation: the motor torque '
                                         r'is constant$'):
        identify([still], TRUE)


def test_excitation_band_of_white_noise_leaves_1_percent_of_the_power_at_each_end():
    # a flat spectrum up to the Nyquist frequency (500 Hz): the 98 % band is 5-495 Hz;
    # 2^17 samples average the Welch spectrum's scatter down to about 0.2 Hz at the edges
    torque = np.random.default_rng(3).standard_normal(2 ** 17)
    low, high = identify_module.excitation_band(torque, 1e-3)
    assert low == pytest.approx(5.0, abs=1.0)
    assert high == pytest.approx(495.0, abs=1.0)
    low, high = identify_module.excitation_band(torque, 1e-3, fraction=0.5)
    assert low == pytest.approx(125.0, abs=5.0) and high == pytest.approx(375.0, abs=5.0)
