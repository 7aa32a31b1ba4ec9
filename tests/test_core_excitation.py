"""Core (no ROS): the excitation profiles' spectra, sweeps and sequences (issue 10)."""
import math

import numpy as np
import pytest
from scipy import signal
from sea_adrc_ros.core.errors import InputError
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.profiles import (Chirp, Multisine, Prbs, prbs_sequence, PRBS_TAPS,
                                        profile_from_spec)
from sea_adrc_ros.core.scenario import scenario_from_dict


@pytest.mark.parametrize('spacing', ['log', 'linear'])
def test_multisine_lines_carry_the_designed_amplitude_and_nothing_else(spacing):
    m = profile_from_spec({'type': 'multisine', 'amplitude': 0.05, 'f_min': 0.5,
                           'f_max': 100.0, 'lines': 60, 'period': 4.0, 'spacing': spacing})
    t = np.arange(8000) * 1e-3                              # two periods at 1 kHz
    x = m.sample(t)
    spectrum = np.abs(np.fft.rfft(x)) / x.size * 2.0        # one-sided amplitude per bin
    bins = np.round(m.frequencies * t.size * 1e-3).astype(int)
    assert np.allclose(spectrum[bins], m.line_amplitude, rtol=1e-9)
    others = np.delete(spectrum, bins)
    assert others.max() < 1e-9 * m.line_amplitude
    assert np.all((m.frequencies >= 0.5) & (m.frequencies <= 100.0))
    assert len(set(m.frequencies)) == 60
    assert np.max(np.abs(x)) == pytest.approx(0.05, rel=0.02)    # the peak asked for
    assert x.std() * 3.5 > np.max(np.abs(x))               # crest factor below 3.5


def test_multisine_has_schroeder_phases_and_a_lower_crest_factor_than_zero_phases():
    m = Multisine(amplitude=1.0, f_min=0.25, f_max=50.0, lines=200, period=4.0,
                  spacing='linear')
    h = np.round(m.frequencies * 4.0).astype(int)
    expected = np.mod(-2 * np.pi * np.array([sum(h[i] - h[:i]) for i in range(200)]) / 200,
                      2 * np.pi)
    assert np.allclose(m.phases, expected)
    t = np.arange(4000) * 1e-3
    crest = np.max(np.abs(m.sample(t))) / m.sample(t).std()
    zero_phase = np.sin(np.outer(t, 2 * np.pi * m.frequencies)).sum(axis=1)
    assert crest < 0.5 * np.max(np.abs(zero_phase)) / zero_phase.std()


def test_multisine_is_exact_sines_on_the_plant():
    m = Multisine(amplitude=0.01, f_min=1.0, f_max=20.0, lines=5, period=2.0, start=0.1)
    assert sum(s.value(0.7) for s in m.sines()) == pytest.approx(m.value(0.7), abs=1e-15)
    assert m.value(0.05) == 0.0 and m.breakpoints() == [0.1] and m.constant_part(3.0) == 0.0
    plant = SeaPlant(SeaParameters(), 1e-3, load_torque=m)   # integrated by the Van Loan path
    for _ in range(50):
        plant.step(0.0)
    assert np.all(np.isfinite(plant.x))


def test_multisine_refuses_a_band_with_too_few_harmonics():
    with pytest.raises(ValueError, match='holds 3 harmonics'):
        Multisine(f_min=1.0, f_max=2.0, lines=10, period=2.0)


@pytest.mark.parametrize('method', ['linear', 'logarithmic'])
def test_chirp_instantaneous_frequency_follows_the_sweep(method):
    c = Chirp(amplitude=2.0, f0=1.0, f1=40.0, duration=4.0, method=method, start=0.5)
    fs = 5000.0
    t = np.arange(int(5.0 * fs)) / fs
    x = c.sample(t)
    assert x[t < 0.5].tolist() == [0.0] * int(0.5 * fs)            # zero before the start
    assert np.all(x[t >= 4.5] == 0.0)                              # and after the sweep
    inside = (t >= 0.5) & (t < 4.5)
    oracle = 2.0 * signal.chirp(t[inside] - 0.5, 1.0, 4.0, 40.0, method=method, phi=-90.0)
    assert np.allclose(x[inside], oracle, atol=1e-9)               # scipy's sweep, as a sine
    f = c.frequency_at(np.array([0.0, 2.0, 4.0]))
    middle = 20.5 if method == 'linear' else math.sqrt(40.0)
    assert f == pytest.approx([1.0, middle, 40.0])
    assert np.max(np.abs(x)) == pytest.approx(2.0, rel=1e-3)
    assert c.value(0.5) == 0.0                                     # phase 0 at the start


def test_chirp_rejects_a_zero_frequency_on_a_log_sweep():
    with pytest.raises(ValueError, match='f0 must be > 0'):
        Chirp(f0=0.0, method='logarithmic')


@pytest.mark.parametrize('order', sorted(PRBS_TAPS))
def test_prbs_sequences_are_maximal_length(order):
    bits = prbs_sequence(order)
    length = 2 ** order - 1
    assert bits.size == length and bits.sum() == 1.0            # 2^(n-1) ones, one fewer zeros
    for divisor in range(1, length):
        if length % divisor == 0:
            assert not np.array_equal(bits, np.roll(bits, divisor)), divisor
    if order <= 12:                                             # two-valued autocorrelation
        circular = np.real(np.fft.ifft(np.abs(np.fft.fft(bits)) ** 2))
        assert np.allclose(circular[1:], -1.0)


def test_prbs_holds_each_bit_for_a_clock_period_and_stops_after_its_duration():
    p = Prbs(amplitude=0.2, clock_period=0.004, order=5, start=1.0, offset=0.05)
    bits = prbs_sequence(5)
    t = 1.0 + np.arange(31 * 4) * 1e-3                           # control period 1 ms
    assert np.allclose(p.sample(t), 0.05 + 0.2 * np.repeat(bits, 4))
    assert p.value(0.99) == 0.05 and p.value(1.0 + 31 * 0.004) == 0.05
    changes = [1.0 + 0.004 * j for j in range(1, 31) if bits[j] != bits[j - 1]]
    assert p.breakpoints() == pytest.approx(sorted({1.0, 1.124, *changes}))


def test_prbs_power_is_flat_below_its_clock_band():
    p = Prbs(amplitude=1.0, clock_period=0.002, order=12)
    x = p.sample(np.arange(int(p.duration * 1e3)) * 1e-3)
    f, power = signal.welch(x, fs=1000.0, nperseg=1024)
    band = (f > 5) & (f < 0.25 / 0.002)
    assert power[band].max() / power[band].min() < 10 ** 0.6   # within 6 dB (Welch ripple)


@pytest.mark.parametrize('spec', [
    {'type': 'chirp', 'f0': 1, 'f1': 10, 'duration': 2, 'amplitude': 0.01},
    {'type': 'multisine', 'amplitude': 0.02, 'f_min': 1, 'f_max': 10, 'lines': 5, 'period': 2},
    {'type': 'prbs', 'amplitude': 0.01, 'clock_period': 0.01, 'order': 6},
])
def test_excitations_are_accepted_wherever_a_profile_is(spec):
    data = {'name': 'x', 'mode': 'force', 'duration': 0.5, 'setpoint': spec,
            'motor_torque': spec, 'load_torque': [spec, {'type': 'constant', 'value': 0.1}]}
    scenario = scenario_from_dict(data)
    profile = profile_from_spec(scenario.setpoint)
    assert math.isfinite(profile.value(0.3))
    with pytest.raises(InputError, match='unknown field'):
        scenario_from_dict(dict(data, setpoint=dict(spec, frequency=3)))
