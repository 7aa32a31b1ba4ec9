"""
Core (no ROS): identification targets of issue 10 on simulated runs of the project's plant.

Every run is ``core.runner.run_closed_loop`` of ``core.plant.SeaPlant`` (the actuator, unlike
Table 1 by 36-88 %) and a ``SeaController``: ``open_loop`` sends a 20 s Schroeder multisine
(0.5-100 Hz, 0.05 N m peak) as the motor torque, or ``model_eso`` holds zero spring torque
with the multisine as ``torque_excitation``. The fit sees only the recorded torque and the
noisy angles, as from a bag. The figures each test checks are in docs/identification.md.
"""
from dataclasses import replace
import re

import numpy as np
import pytest
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import SeaController
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.identify import (frequency_response, IdentificationData, identify,
                                        model_frequency_response, segments_from_columns,
                                        simulate_angles, spring_resonance)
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
