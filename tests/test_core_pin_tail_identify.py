"""
Core (no ROS): the identification's expensive end, pinned (mutation survivors, docs/testing.md).

The recordings are simulated here, independently of the package's plant: eqs 1-2 written out
in ``tests/closed_loop.py`` and discretized by ``scipy.signal.cont2discrete``, driven by a
sum of sines.
"""
from closed_loop import discrete_plant
import numpy as np
import pytest
from sea_adrc_ros.core import identify as identify_module
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.identify import equation_error_fit, IdentificationData, identify
from sea_adrc_ros.core.model import SeaParameters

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


def test_fit_statistics_by_hand():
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
