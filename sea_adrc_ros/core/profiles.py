"""
Time profiles: constant, step, sine, piecewise-linear and sums of them.

Used for setpoints and for external torques on the simulated plant. A profile is a pure
function of time ``t`` [s]; nothing here reads a clock.
"""
from abc import ABC, abstractmethod
from dataclasses import dataclass
import math
from typing import Mapping

import numpy as np

__all__ = ['Profile', 'Constant', 'Step', 'Sine', 'Piecewise', 'Sum', 'profile_from_spec']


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

    def breakpoints(self):
        return sorted({b for term in self.terms for b in term.breakpoints()})

    def constant_part(self, t):
        return sum(term.constant_part(t) for term in self.terms)

    def sines(self):
        return [s for term in self.terms for s in term.sines()]


_KINDS = {
    'constant': lambda spec: Constant(spec.get('value', 0.0)),
    'step': lambda spec: Step(spec.get('time', 0.0), spec.get('initial', 0.0),
                              spec.get('final', 1.0)),
    'sine': lambda spec: Sine(spec.get('amplitude', 1.0), spec.get('frequency', 1.0),
                              spec.get('phase', 0.0), spec.get('offset', 0.0),
                              spec.get('start', 0.0)),
    'piecewise': lambda spec: Piecewise(tuple(tuple(p) for p in spec.get('points', ())),
                                        spec.get('interpolation', 'hold')),
}
_FIELDS = {
    'constant': {'value'},
    'step': {'time', 'initial', 'final'},
    'sine': {'amplitude', 'frequency', 'phase', 'offset', 'start'},
    'piecewise': {'points', 'interpolation'},
}


def profile_from_spec(spec) -> Profile:
    """
    Build a profile from a YAML-style spec.

    ``spec`` is ``None`` (zero), a number (constant), a mapping with ``type`` in
    ``constant | step | sine | piecewise`` and that type's fields, or a list of those (a sum).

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
            raise ValueError(f'profile type must be one of {sorted(_KINDS)}, got {kind!r}')
        unknown = set(spec) - _FIELDS[kind] - {'type'}
        if unknown:
            raise ValueError(f'unknown field(s) {sorted(unknown)} for a {kind} profile; '
                             f'known: {sorted(_FIELDS[kind])}')
        return _KINDS[kind](spec)
    if isinstance(spec, (list, tuple)):
        return Sum(tuple(profile_from_spec(item) for item in spec))
    raise ValueError(f'cannot build a profile from {spec!r}')
