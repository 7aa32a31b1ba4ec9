"""
Time profiles: constant, step, sine, piecewise, excitation signals and sums of them.

Used for setpoints, for external torques on the simulated plant and for the torque
excitation of identification runs (``chirp``, ``multisine``, ``prbs``;
docs/identification.md). A profile is a pure function of time ``t`` [s]; nothing here reads
a clock.
"""
from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Mapping, Optional

import numpy as np

__all__ = ['Profile', 'Constant', 'Step', 'Sine', 'Piecewise', 'Sum', 'Chirp', 'Multisine',
           'Prbs', 'PRBS_TAPS', 'prbs_sequence', 'multisine_harmonics', 'profile_from_spec']


class Profile(ABC):
    """A scalar signal of time. Subclasses implement :meth:`value`."""

    @abstractmethod
    def value(self, t: float) -> float:
        """Return the value at time ``t`` [s]."""

    def __call__(self, t):
        return self.value(t)

    def sample(self, times) -> np.ndarray:
        """Evaluate at an array of times [s]."""
        return np.array([self.value(float(t)) for t in np.asarray(times, dtype=float)])

    def breakpoints(self) -> list:
        """Return the times [s] where the profile jumps (used for exact plant integration)."""
        return []

    def constant_part(self, t: float) -> float:
        """Return the piecewise-constant part of the value at ``t`` (sines excluded)."""
        return self.value(t)

    def sines(self) -> list:
        """Return the :class:`Sine` components of this profile."""
        return []


def _finite(name, value):
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'profile field {name} must be finite, got {value!r}')
    return value


@dataclass(frozen=True)
class Constant(Profile):
    """``value`` for all ``t``."""

    level: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, 'level', _finite('value', self.level))

    def value(self, t):
        return self.level


@dataclass(frozen=True)
class Step(Profile):
    """``initial`` before ``time`` [s], ``final`` from ``time`` on (right-continuous)."""

    time: float = 0.0
    initial: float = 0.0
    final: float = 1.0

    def __post_init__(self):
        for name in ('time', 'initial', 'final'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))

    def value(self, t):
        return self.final if t >= self.time else self.initial

    def breakpoints(self):
        return [self.time]


@dataclass(frozen=True)
class Sine(Profile):
    """
    ``offset + amplitude * sin(frequency * (t - start) + phase)`` for ``t >= start``.

    ``frequency`` is in rad/s. Before ``start`` the value is ``offset``.
    """

    amplitude: float = 1.0
    frequency: float = 1.0
    phase: float = 0.0
    offset: float = 0.0
    start: float = 0.0

    def __post_init__(self):
        for name in ('amplitude', 'frequency', 'phase', 'offset', 'start'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        if self.frequency < 0:
            raise ValueError(f'sine frequency must be >= 0 rad/s, got {self.frequency}')

    def value(self, t):
        if t < self.start:
            return self.offset
        return self.offset + self.amplitude * math.sin(
            self.frequency * (t - self.start) + self.phase)

    def breakpoints(self):
        return [self.start] if self.start > 0 else []

    def constant_part(self, t):
        return self.offset

    def sines(self):
        return [self]


@dataclass(frozen=True)
class Piecewise(Profile):
    """
    Piecewise profile through ``(time, value)`` points.

    ``interpolation='hold'`` holds each value until the next time (a staircase, the
    default); ``'linear'`` interpolates. Before the first time the first value holds.
    """

    points: tuple = ((0.0, 0.0),)
    interpolation: str = 'hold'

    def __post_init__(self):
        pts = tuple((_finite('time', t), _finite('value', v)) for t, v in self.points)
        if not pts:
            raise ValueError('piecewise profile needs at least one (time, value) point')
        times = [p[0] for p in pts]
        if any(b <= a for a, b in zip(times, times[1:])):
            raise ValueError(f'piecewise times must increase strictly, got {times}')
        if self.interpolation not in ('hold', 'linear'):
            raise ValueError(f"interpolation must be 'hold' or 'linear', "
                             f'got {self.interpolation!r}')
        object.__setattr__(self, 'points', pts)

    def value(self, t):
        times = [p[0] for p in self.points]
        i = int(np.searchsorted(times, t, side='right')) - 1
        if i < 0:
            return self.points[0][1]
        if self.interpolation == 'hold' or i == len(self.points) - 1:
            return self.points[i][1]
        (t0, v0), (t1, v1) = self.points[i], self.points[i + 1]
        return v0 + (v1 - v0) * (t - t0) / (t1 - t0)

    def breakpoints(self):
        return [p[0] for p in self.points] if self.interpolation == 'hold' else []


@dataclass(frozen=True)
class Sum(Profile):
    """The sum of several profiles."""

    terms: tuple = ()

    def value(self, t):
        return sum(term.value(t) for term in self.terms)

    def sample(self, times):
        """Evaluate at an array of times [s] (each term's own :meth:`sample`)."""
        times = np.asarray(times, dtype=float)
        return sum((term.sample(times) for term in self.terms), np.zeros(times.shape))

    def breakpoints(self):
        return sorted({b for term in self.terms for b in term.breakpoints()})

    def constant_part(self, t):
        return sum(term.constant_part(t) for term in self.terms)

    def sines(self):
        return [s for term in self.terms for s in term.sines()]


def _choice(name, value, choices):
    if value not in choices:
        raise ValueError(f'profile field {name} must be one of {list(choices)}, got {value!r}')
    return value


def _count(name, value, low, high):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) \
            or not low <= int(value) <= high:
        raise ValueError(f'profile field {name} must be an integer in [{low}, {high}], '
                         f'got {value!r}')
    return int(value)


@dataclass(frozen=True)
class Chirp(Profile):
    """
    A swept sine ``offset + amplitude * sin(phase(t - start))`` over ``[start, start + duration)``.

    The instantaneous frequency goes from ``f0`` to ``f1`` [Hz], linearly in time
    (``method='linear'``: ``f = f0 + (f1 - f0) tau/duration``) or geometrically
    (``'logarithmic'``: ``f = f0 (f1/f0)^(tau/duration)``, ``f0, f1 > 0``); the phase is the
    exact integral of that frequency, starting at 0. Outside the sweep the value is
    ``offset``. On the simulated plant a chirp is held at the middle of each period (it is
    neither piecewise constant nor a sum of sines).

    Parameters
    ----------
    amplitude : float
        Peak of the sweep [unit of the signal, e.g. N m].
    f0, f1 : float >= 0
        Start and end frequency [Hz].
    duration : float > 0
        Sweep time [s].
    method : {'linear', 'logarithmic'}
    start : float
        Start time [s].
    offset : float
        Value outside the sweep and centre of the sweep.

    """

    amplitude: float = 1.0
    f0: float = 0.1
    f1: float = 10.0
    duration: float = 10.0
    method: str = 'linear'
    start: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        for name in ('amplitude', 'f0', 'f1', 'duration', 'start', 'offset'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        _choice('method', self.method, ('linear', 'logarithmic'))
        if self.duration <= 0:
            raise ValueError(f'chirp duration must be > 0 s, got {self.duration}')
        low = 0.0 if self.method == 'linear' else None
        for name in ('f0', 'f1'):
            value = getattr(self, name)
            if (low is not None and value < low) or (low is None and value <= 0):
                bound = '>= 0' if low is not None else '> 0 (logarithmic)'
                raise ValueError(f'chirp {name} must be {bound} Hz, got {value}')

    def phase(self, tau):
        """Return the sweep's phase [rad] at ``tau`` [s] after its start (array or float)."""
        tau = np.asarray(tau, dtype=float)
        f0, f1, d = self.f0, self.f1, self.duration
        if self.method == 'linear':
            return 2.0 * np.pi * (f0 * tau + 0.5 * (f1 - f0) * tau ** 2 / d)
        if f0 == f1:
            return 2.0 * np.pi * f0 * tau
        ratio = f1 / f0
        return 2.0 * np.pi * f0 * d / math.log(ratio) * (ratio ** (tau / d) - 1.0)

    def frequency_at(self, tau):
        """Return the instantaneous frequency [Hz] ``tau`` [s] after the start."""
        tau = np.asarray(tau, dtype=float)
        if self.method == 'linear':
            return self.f0 + (self.f1 - self.f0) * tau / self.duration
        return self.f0 * (self.f1 / self.f0) ** (tau / self.duration)

    def sample(self, times):
        """Evaluate at an array of times [s] (vectorised)."""
        tau = np.asarray(times, dtype=float) - self.start
        inside = (tau >= 0) & (tau < self.duration)
        return self.offset + np.where(inside, self.amplitude * np.sin(
            self.phase(np.clip(tau, 0.0, self.duration))), 0.0)

    def value(self, t):
        return float(self.sample(np.array([float(t)]))[0])


def multisine_harmonics(f_min, f_max, lines, period, spacing='log'):
    """
    Pick the harmonics of a multisine: ``lines`` integers ``h`` with ``h/period`` in the band.

    Parameters
    ----------
    f_min, f_max : float > 0
        Band [Hz]; every line lies in ``[f_min, f_max]``.
    lines : int >= 1
        Number of lines.
    period : float > 0
        Period of the signal [s]; the lines are multiples of ``1/period`` Hz.
    spacing : {'log', 'linear'}
        Lines spread geometrically (more lines per octave at low frequency) or evenly.

    Returns
    -------
    ndarray of int
        Strictly increasing harmonic numbers.

    Raises
    ------
    ValueError
        If the band holds fewer than ``lines`` harmonics of ``1/period``.

    """
    low, high = math.ceil(f_min * period - 1e-9), math.floor(f_max * period + 1e-9)
    low = max(low, 1)
    if high - low + 1 < lines:
        raise ValueError(f'multisine band [{f_min:g}, {f_max:g}] Hz holds '
                         f'{max(high - low + 1, 0)} '
                         f'harmonics of 1/period = {1.0 / period:g} Hz, fewer than the '
                         f'{lines} lines asked for (lengthen the period or widen the band)')
    if lines == 1:
        return np.array([low])
    grid = np.geomspace(low, high, lines) if spacing == 'log' else np.linspace(low, high, lines)
    h = np.round(grid).astype(int)
    for i in range(1, lines):                 # strictly increasing, ...
        h[i] = max(h[i], h[i - 1] + 1)
    for i in range(lines - 2, -1, -1):        # ... and inside the band
        h[i] = min(h[i], h[i + 1] - 1)
    h[-1] = min(h[-1], high)
    return h


@dataclass(frozen=True)
class Multisine(Profile):
    """
    A periodic sum of equal sines with Schroeder phases, scaled to a given peak.

    ``offset + a * sum_i sin(2 pi f_i (t - start) + phi_i)`` for ``t >= start``, with
    ``f_i = h_i/period`` (:func:`multisine_harmonics`), Schroeder's phases for equal powers
    ``phi_i = -2 pi sum_{l<i} (h_i - h_l)/lines`` (``-pi i (i - 1)/lines`` for consecutive
    harmonics; a low crest factor) and the line amplitude ``a`` chosen so
    that the peak of ``|value - offset|`` is ``amplitude`` (on a grid of at least 16 samples per
    period of the highest line). Every line is an exact :class:`Sine` (:meth:`sines`), so the
    simulated plant integrates a multisine disturbance exactly.

    Parameters
    ----------
    amplitude : float > 0
        Peak [unit of the signal, e.g. N m].
    f_min, f_max : float > 0
        Band [Hz].
    lines : int >= 1
        Number of sines.
    period : float > 0
        Period [s]: the frequency resolution ``1/period`` [Hz].
    spacing : {'log', 'linear'}
        How the lines spread over the band.
    start : float
        Start time [s] (``offset`` before).
    offset : float
        Mean value.

    References
    ----------
    M. R. Schroeder, "Synthesis of low-peak-factor signals and binary sequences with low
    autocorrelation", IEEE Trans. Inf. Theory 16(1), 1970.

    """

    amplitude: float = 1.0
    f_min: float = 0.5
    f_max: float = 100.0
    lines: int = 100
    period: float = 20.0
    spacing: str = 'log'
    start: float = 0.0
    offset: float = 0.0

    def __post_init__(self):
        for name in ('amplitude', 'f_min', 'f_max', 'period', 'start', 'offset'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, 'lines', _count('lines', self.lines, 1, 100000))
        _choice('spacing', self.spacing, ('log', 'linear'))
        if self.period <= 0:
            raise ValueError(f'multisine period must be > 0 s, got {self.period}')
        if not 0 < self.f_min <= self.f_max:
            raise ValueError(f'multisine band needs 0 < f_min <= f_max [Hz], '
                             f'got [{self.f_min}, {self.f_max}]')
        harmonics = multisine_harmonics(self.f_min, self.f_max, self.lines, self.period,
                                        self.spacing)
        # Schroeder: phi_i = -2 pi sum_{l<i} (h_i - h_l) p_l with equal powers p_l = 1/lines
        before = np.cumsum(np.concatenate([[0], harmonics[:-1]]))
        index = np.arange(self.lines)
        phases = -2.0 * np.pi * (index * harmonics - before) / self.lines
        phases = np.mod(phases, 2.0 * np.pi)
        n = int(2 ** math.ceil(math.log2(max(16 * int(harmonics[-1]), 4096))))
        spectrum = np.zeros(n, dtype=complex)
        spectrum[harmonics] = np.exp(1j * phases)
        unit_peak = float(np.max(np.abs(np.imag(np.fft.ifft(spectrum) * n))))
        object.__setattr__(self, '_harmonics', harmonics)
        object.__setattr__(self, '_phases', phases)
        object.__setattr__(self, '_line_amplitude', abs(self.amplitude) / unit_peak
                           * math.copysign(1.0, self.amplitude))

    @property
    def frequencies(self) -> np.ndarray:
        """Return the line frequencies [Hz]."""
        return self._harmonics / self.period

    @property
    def phases(self) -> np.ndarray:
        """Return the line phases [rad] (Schroeder's)."""
        return self._phases.copy()

    @property
    def line_amplitude(self) -> float:
        """Return the amplitude of each line [unit of the signal]."""
        return self._line_amplitude

    def sample(self, times):
        """Evaluate at an array of times [s] (vectorised, in blocks)."""
        t = np.asarray(times, dtype=float)
        out = np.full(t.shape, self.offset)
        tau = t - self.start
        omega = 2.0 * np.pi * self.frequencies
        flat_tau, flat_out = tau.reshape(-1), out.reshape(-1)
        block = max(1, 2_000_000 // self.lines)
        for lo in range(0, flat_tau.size, block):
            part = flat_tau[lo:lo + block]
            waves = np.sin(np.outer(part, omega) + self._phases).sum(axis=1)
            flat_out[lo:lo + block] += np.where(part >= 0, self._line_amplitude * waves, 0.0)
        return flat_out.reshape(t.shape)

    def value(self, t):
        if t < self.start:
            return self.offset
        tau = t - self.start
        return self.offset + self._line_amplitude * float(np.sum(np.sin(
            2.0 * np.pi * self.frequencies * tau + self._phases)))

    def breakpoints(self):
        return [self.start] if self.start > 0 else []

    def constant_part(self, t):
        return self.offset

    def sines(self):
        return [Sine(self._line_amplitude, 2.0 * np.pi * f, phi, 0.0, self.start)
                for f, phi in zip(self.frequencies, self._phases)]


PRBS_TAPS = {2: (2, 1), 3: (3, 2), 4: (4, 3), 5: (5, 3), 6: (6, 5), 7: (7, 6),
             8: (8, 6, 5, 4), 9: (9, 5), 10: (10, 7), 11: (11, 9), 12: (12, 11, 10, 4),
             13: (13, 12, 11, 8), 14: (14, 13, 12, 2), 15: (15, 14), 16: (16, 15, 13, 4),
             17: (17, 14), 18: (18, 11), 19: (19, 18, 17, 14), 20: (20, 17)}
"""Feedback taps of a maximal-length Fibonacci LFSR per order (period ``2**order - 1``)."""


def prbs_sequence(order: int) -> np.ndarray:
    """
    Return one period of the maximal-length binary sequence of ``order`` as ``+1/-1``.

    Parameters
    ----------
    order : int in [2, 20]
        Register length; the period is ``2**order - 1`` clock periods.

    Returns
    -------
    ndarray of float, shape (2**order - 1,)

    """
    order = _count('order', order, 2, 20)
    taps = PRBS_TAPS[order]
    length = 2 ** order - 1
    state = [1] * order
    bits = np.empty(length)
    for i in range(length):
        bit = 0
        for tap in taps:
            bit ^= state[tap - 1]
        bits[i] = state[-1]
        state = [bit] + state[:-1]
    return 2.0 * bits - 1.0


@dataclass(frozen=True)
class Prbs(Profile):
    """
    A pseudo-random binary sequence: ``offset +/- amplitude``, switching on a clock.

    A maximal-length LFSR sequence (:func:`prbs_sequence`) of ``order``, each bit held for
    ``clock_period`` [s] from ``start``; it repeats every ``(2**order - 1) clock_period`` and
    stops (``offset``) after ``duration`` (default: one period). Its power is flat to within
    3 dB up to about ``0.44/clock_period`` Hz. The switching times are breakpoints, so the
    simulated plant integrates it exactly.

    Parameters
    ----------
    amplitude : float
        Level [unit of the signal, e.g. N m].
    clock_period : float > 0
        Bit time [s] (a multiple of the control period for a clean staircase).
    order : int in [2, 20]
        Register length.
    start : float
        Start time [s].
    offset : float
        Mean level.
    duration : float > 0, optional
        How long it runs [s] (default one period of the sequence).

    """

    amplitude: float = 1.0
    clock_period: float = 0.01
    order: int = 10
    start: float = 0.0
    offset: float = 0.0
    duration: Optional[float] = None

    def __post_init__(self):
        for name in ('amplitude', 'clock_period', 'start', 'offset'):
            object.__setattr__(self, name, _finite(name, getattr(self, name)))
        object.__setattr__(self, 'order', _count('order', self.order, 2, 20))
        if self.clock_period <= 0:
            raise ValueError(f'prbs clock_period must be > 0 s, got {self.clock_period}')
        bits = prbs_sequence(self.order)
        duration = bits.size * self.clock_period if self.duration is None \
            else _finite('duration', self.duration)
        if duration <= 0:
            raise ValueError(f'prbs duration must be > 0 s, got {duration}')
        object.__setattr__(self, 'duration', duration)
        object.__setattr__(self, '_bits', bits)

    def _index(self, tau):
        return np.floor(np.asarray(tau, dtype=float) / self.clock_period + 1e-9).astype(np.int64)

    def sample(self, times):
        """Evaluate at an array of times [s] (vectorised)."""
        tau = np.asarray(times, dtype=float) - self.start
        inside = (tau >= 0) & (tau < self.duration - 1e-12)
        index = self._index(np.where(inside, tau, 0.0)) % self._bits.size
        return self.offset + np.where(inside, self.amplitude * self._bits[index], 0.0)

    def value(self, t):
        return float(self.sample(np.array([float(t)]))[0])

    def breakpoints(self):
        edges = np.arange(self._index(self.duration) + 1)
        bits = self._bits[edges % self._bits.size]
        changes = edges[1:][bits[1:] != bits[:-1]]
        times = [self.start + self.clock_period * float(j) for j in changes
                 if self.clock_period * j < self.duration]
        return sorted({self.start, self.start + self.duration, *times})


_KINDS = {
    'constant': lambda spec: Constant(spec.get('value', 0.0)),
    'step': lambda spec: Step(spec.get('time', 0.0), spec.get('initial', 0.0),
                              spec.get('final', 1.0)),
    'sine': lambda spec: Sine(spec.get('amplitude', 1.0), spec.get('frequency', 1.0),
                              spec.get('phase', 0.0), spec.get('offset', 0.0),
                              spec.get('start', 0.0)),
    'piecewise': lambda spec: Piecewise(tuple(tuple(p) for p in spec.get('points', ())),
                                        spec.get('interpolation', 'hold')),
    'chirp': lambda spec: Chirp(**spec),
    'multisine': lambda spec: Multisine(**spec),
    'prbs': lambda spec: Prbs(**spec),
}
_EXCITATIONS = ('chirp', 'multisine', 'prbs')
_FIELDS = {
    'constant': {'value'},
    'step': {'time', 'initial', 'final'},
    'sine': {'amplitude', 'frequency', 'phase', 'offset', 'start'},
    'piecewise': {'points', 'interpolation'},
    'chirp': {'amplitude', 'f0', 'f1', 'duration', 'method', 'start', 'offset'},
    'multisine': {'amplitude', 'f_min', 'f_max', 'lines', 'period', 'spacing', 'start',
                  'offset'},
    'prbs': {'amplitude', 'clock_period', 'order', 'start', 'offset', 'duration'},
}


def profile_from_spec(spec) -> Profile:
    """
    Build a profile from a YAML-style spec.

    ``spec`` is ``None`` (zero), a number (constant), a mapping with ``type`` in
    ``constant | step | sine | piecewise | chirp | multisine | prbs`` and that type's fields
    (the dataclass fields of :class:`Chirp`, :class:`Multisine`, :class:`Prbs`), or a list of
    those (a sum).

    Examples
    --------
    >>> profile_from_spec([{'type': 'sine', 'amplitude': 4, 'frequency': 3},
    ...                    {'type': 'step', 'time': 5, 'final': 1}]).value(5.0)  # doctest: +SKIP

    """
    if spec is None:
        return Constant(0.0)
    if isinstance(spec, (int, float)) and not isinstance(spec, bool):
        return Constant(spec)
    if isinstance(spec, Mapping):
        kind = spec.get('type')
        if kind not in _KINDS:
            basic = sorted(set(_KINDS) - set(_EXCITATIONS))
            raise ValueError(f'profile type must be one of {basic}, got {kind!r} (or an '
                             f'excitation: {", ".join(_EXCITATIONS)})')
        unknown = set(spec) - _FIELDS[kind] - {'type'}
        if unknown:
            raise ValueError(f'unknown field(s) {sorted(unknown)} for a {kind} profile; '
                             f'known: {sorted(_FIELDS[kind])}')
        fields_ = {k: v for k, v in spec.items() if k != 'type'}
        return _KINDS[kind](fields_ if kind in _EXCITATIONS else spec)
    if isinstance(spec, (list, tuple)):
        return Sum(tuple(profile_from_spec(item) for item in spec))
    raise ValueError(f'cannot build a profile from {spec!r}')
