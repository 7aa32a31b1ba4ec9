"""
Identify the SEA's parameters from recorded torque commands and the two measured angles.

An output-error fit through the exact zero-order-hold discretisation of the model of eqs 1-2
(:func:`~sea_adrc_ros.core.model.state_space`): for a parameter vector the recorded torque
``u_k`` (held over ``[t_k, t_k + dt)``, the sample it answers) drives ``x+ = Phi x + Gamma u``
and the simulated angles ``C x_k`` are compared with the measured ones. The simulation is
modal (one first-order complex recursion per eigenvalue, ``scipy.signal.lfilter``); the
initial state and constant angle offsets of each recording enter linearly and are
eliminated by linear least squares at every evaluation (variable projection), so
``scipy.optimize.least_squares`` only sees the physical parameters, in logarithms.
Measurement noise only enters the residual, so the fit is consistent; the equation-error
fit on filtered derivatives (biased under noise) only gives the starting point.

The result carries standard errors from the Jacobian, NRMSE and VAF per output, the
residual spectrum and warnings on the excitation (docs/identification.md).
"""
from dataclasses import dataclass, field
import math
from typing import Dict, List, Optional, Sequence

import numpy as np
from scipy import linalg, signal
from scipy.optimize import least_squares

from .design import zoh
from .errors import InputError
from .model import state_space
from .params import SEA_FIELDS, SeaParameters

__all__ = ['IdentificationData', 'FitResult', 'identify', 'simulate_angles',
           'equation_error_fit', 'frequency_response', 'model_frequency_response',
           'spring_resonance', 'excitation_band', 'DEFAULT_FIXED', 'MIN_SAMPLES',
           'CONDITION_WARNING', 'WHITENESS_WARNING', 'segments_from_columns',
           'motor_velocity_sign']

DEFAULT_FIXED = ('N',)
"""Parameters held at their initial value unless asked otherwise (N: the gear datasheet)."""

MIN_SAMPLES = 500
"""Fewest samples of one contiguous recording segment the fit uses."""

CONDITION_WARNING = 1e4
"""Condition number of the column-normalised Jacobian above which the fit warns."""

WHITENESS_WARNING = 30.0
"""Ratio of the residual's low- to high-frequency PSD above which the fit warns."""

MIN_TORQUE_STD = 1e-9
"""Torque standard deviation [N m] below which a recording counts as not excited."""


@dataclass(frozen=True)
class IdentificationData:
    """
    One contiguous recording: torque commands and measured angles at a fixed period.

    Parameters
    ----------
    dt : float > 0
        Sample period [s].
    torque : ndarray, shape (T,)
        Motor torque ``u_k`` [N m] applied (held) over ``[t_k, t_k + dt)``.
    theta_m, theta_l : ndarray, shape (T,)
        Measured motor angle (motor side of the gearbox) and load angle at ``t_k`` [rad].
    label : str
        Where it comes from (a bag's path), for messages.

    """

    dt: float
    torque: np.ndarray
    theta_m: np.ndarray
    theta_l: np.ndarray
    label: str = ''

    def __post_init__(self):
        if not (isinstance(self.dt, (int, float)) and math.isfinite(self.dt) and self.dt > 0):
            raise InputError(f'{self.label or "data"}: sample period must be > 0 s, '
                             f'got {self.dt!r}')
        arrays = [np.asarray(getattr(self, n), dtype=float).reshape(-1)
                  for n in ('torque', 'theta_m', 'theta_l')]
        if len({a.size for a in arrays}) != 1:
            raise InputError(f'{self.label or "data"}: torque and angles differ in length')
        for name, a in zip(('torque', 'theta_m', 'theta_l'), arrays):
            if not np.all(np.isfinite(a)):
                raise InputError(f'{self.label or "data"}: {name} holds non-finite values')
            object.__setattr__(self, name, a)
        object.__setattr__(self, 'dt', float(self.dt))

    @property
    def samples(self) -> int:
        """Return the number of samples ``T``."""
        return self.torque.size

    @property
    def outputs(self) -> np.ndarray:
        """Return the measured angles as a ``(T, 2)`` array ``[theta_m, theta_l]`` [rad]."""
        return np.column_stack([self.theta_m, self.theta_l])


def _not_finite_text(columns, sources):
    """Say which measured columns are not finite and in how many samples ('' if none)."""
    parts = []
    for key, name, values in columns:
        bad = int(np.count_nonzero(~np.isfinite(values)))
        if bad:
            where = f' ({sources[key]})' if key in sources else ''
            parts.append(f'the {name} {key}{where} is not finite (NaN or inf) in {bad} of '
                         f'{values.size} samples')
    return ', '.join(parts)


def segments_from_columns(t, torque, theta_m, theta_l, label='', min_samples=MIN_SAMPLES,
                          sources=None):
    """
    Split a recording into contiguous, fully answered segments.

    A segment ends at a sample without a torque command (NaN) or at a gap in time (a step
    more than 25 % off the median period).

    Parameters
    ----------
    t : ndarray
        Sample times [s].
    torque, theta_m, theta_l : ndarray
        The columns ``tau_m`` [N m], ``theta_m_meas`` and ``theta_l_meas`` [rad].
    label : str
        Name used in messages.
    min_samples : int
        Shorter segments are dropped.
    sources : dict, optional
        Where each column comes from, for messages: ``{'torque': ..., 'theta_m': ...,
        'theta_l': ...}`` (a bag's topic names).

    Returns
    -------
    list of IdentificationData

    Raises
    ------
    InputError
        If no segment is long enough (the message names a column that is not finite, with
        its count of samples), or the torque does not vary (no excitation).

    """
    t, u = np.asarray(t, dtype=float), np.asarray(torque, dtype=float)
    ym, yl = np.asarray(theta_m, dtype=float), np.asarray(theta_l, dtype=float)
    if t.size < 2:
        raise InputError(f'{label}: {t.size} samples, too short to identify (at least '
                         f'{min_samples})')
    period = float(np.median(np.diff(t)))
    if not period > 0:
        raise InputError(f'{label}: sample times do not increase')
    good = np.isfinite(u) & np.isfinite(ym) & np.isfinite(yl)
    angles = _not_finite_text((('theta_m', 'motor angle', ym), ('theta_l', 'load angle', yl)),
                              sources or {})
    if not good.any():
        if angles:
            commands = '' if np.isfinite(u).any() else \
                '; and no torque command answers the measurements'
            raise InputError(f'{label}: no sample to identify from: {angles}{commands}')
        raise InputError(f'{label}: no torque commands answering the measurements '
                         '(no command topic?)')
    breaks = np.abs(np.diff(t) - period) > 0.25 * period
    segments, start = [], None
    for i in range(t.size):
        if good[i] and start is None:
            start = i
        ends = not good[i] or (i < t.size - 1 and breaks[i]) or i == t.size - 1
        if start is not None and ends:
            stop = i + 1 if good[i] else i
            if stop - start >= min_samples:
                segments.append(IdentificationData(period, u[start:stop], ym[start:stop],
                                                   yl[start:stop], label))
            start = None
    if not segments:
        why = f' ({angles})' if angles else ''
        raise InputError(f'{label}: too short to identify: no contiguous stretch of '
                         f'{min_samples} answered samples ({min_samples * period:g} s){why}')
    if max(float(np.std(s.torque)) for s in segments) < MIN_TORQUE_STD:
        raise InputError(f'{label}: no excitation: the motor torque is constant '
                         f'({float(np.mean(u[good])):g} N m)')
    return segments


# -- simulation ---------------------------------------------------------------------------
def _modes(params: SeaParameters, dt):
    """
    Return the modal form ``(lam dt, g, CV, Vinv)`` of the exact ZOH model (or Nones).

    With ``A = V diag(lam) V^-1``: ``Phi = V diag(exp(lam dt)) V^-1`` and
    ``Gamma = V diag((exp(lam dt) - 1)/lam) V^-1 B_u`` (``dt`` for ``lam = 0``); ``g`` is the
    modal input ``V^-1 Gamma`` and ``CV`` the modal output map. Nones when ``V`` is too
    ill-conditioned (a repeated eigenvalue): the caller then uses ``Phi, Gamma`` by ``expm``.
    """
    m = state_space(params)
    lam_c, V = np.linalg.eig(m.A)
    if not np.all(np.isfinite(lam_c)) or np.linalg.cond(V) > 1e10:
        return None, None, None, None
    Vinv = np.linalg.inv(V)
    lam_dt = lam_c * dt
    small = np.abs(lam_dt) < 1e-12
    hold = np.where(small, dt, np.expm1(lam_dt) / np.where(small, 1.0, lam_c))
    return lam_dt, hold * (Vinv @ m.B_u[:, 0]), m.C @ V, Vinv


def _loop_simulation(Phi, Gamma, C, u, x0):
    x = np.array(x0, dtype=float)
    y = np.empty((u.size, 2))
    for k in range(u.size):                    # x+ = Phi x + Gamma u, y = C x
        y[k] = C @ x
        x = Phi @ x + Gamma[:, 0] * u[k]
    return y


def _responses(params, dt, u):
    """
    Return the forced response ``(T, 2)`` and the free-response basis ``(T, 2, 4)``.

    ``y_k = forced_k + basis_k @ x0``: the angles for zero initial state, and the angles
    for each unit initial state.
    """
    lam_dt, g, CV, Vinv = _modes(params, dt)
    T = u.size
    if lam_dt is None:                         # defective eigenvectors: plain recursion
        m = state_space(params)
        Phi, Gamma = zoh(m.A, m.B_u, dt)
        C = m.C
        forced = _loop_simulation(Phi, Gamma, C, u, np.zeros(4))
        basis = np.stack([_loop_simulation(Phi, Gamma, C, np.zeros(T), e)
                          for e in np.eye(4)], axis=2)
        return forced, basis
    z = np.empty((4, T), dtype=complex)
    for i in range(4):                         # z_i+ = lam_i z_i + g_i u
        z[i] = signal.lfilter([0.0, g[i]], [1.0, -np.exp(lam_dt[i])], u)
    forced = (CV.real @ z.real - CV.imag @ z.imag).T        # Re(CV z)
    powers = np.exp(np.arange(T)[:, None] * lam_dt[None, :])  # (T, 4): exp(lam dt)^k
    W = (CV.T[:, :, None] * Vinv[:, None, :]).reshape(4, 8)     # W[i, (o, j)] = CV_oi Vinv_ij
    basis = (powers.real @ W.real - powers.imag @ W.imag).reshape(T, 2, 4)   # C V D^k V^-1
    return forced, basis


def simulate_angles(params: SeaParameters, dt, torque, x0=None) -> np.ndarray:
    """
    Simulate the angles ``[theta_m, theta_l]`` [rad] of the exact ZOH model.

    Parameters
    ----------
    params : SeaParameters
        The model.
    dt : float > 0
        Sample period [s].
    torque : ndarray, shape (T,)
        Torque ``u_k`` [N m] held over ``[t_k, t_k + dt)``.
    x0 : sequence of 4 floats, optional
        State at ``t_0`` ``[theta_M, theta_L, omega_M, omega_L]`` (default 0).

    Returns
    -------
    ndarray, shape (T, 2)
        ``y_k = C x_k``; ``y_0`` is the initial state's angles.

    """
    u = np.asarray(torque, dtype=float).reshape(-1)
    forced, basis = _responses(params, dt, u)
    x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float).reshape(4)
    return forced + basis @ x0


# -- frequency domain ---------------------------------------------------------------------
def spring_resonance(params: SeaParameters) -> float:
    """
    Return the spring's resonance ``sqrt(k (1/(N^2 I_M) + 1/I_L))/(2 pi)`` [Hz].

    The free-free resonance of the two inertias on the spring (about 2.5 Hz for Table 1),
    which the excitation must cover for ``k`` and the inertias to be told apart.
    """
    p = params
    return math.sqrt(p.k * (1.0 / (p.N ** 2 * p.I_M) + 1.0 / p.I_L)) / (2.0 * math.pi)


def excitation_band(torque, dt, fraction=0.98):
    """
    Return the band ``(f_low, f_high)`` [Hz] holding ``fraction`` of the torque's power.

    From the Welch spectrum of the torque, its mean removed; the band leaves
    ``(1 - fraction)/2`` of the power below ``f_low`` and above ``f_high``.
    """
    u = np.asarray(torque, dtype=float)
    f, p = signal.welch(u - u.mean(), fs=1.0 / dt, nperseg=min(u.size, 8192))
    cumulative = np.cumsum(p)
    if cumulative[-1] <= 0:
        return 0.0, 0.0
    cumulative /= cumulative[-1]
    tail = 0.5 * (1.0 - fraction)
    return (float(f[np.searchsorted(cumulative, tail)]),
            float(f[min(np.searchsorted(cumulative, 1.0 - tail), f.size - 1)]))


def frequency_response(data: IdentificationData, nperseg=None):
    """
    Estimate the FRF from torque to each angle from data: ``H = P_uy/P_uu`` (H1 estimator).

    Parameters
    ----------
    data : IdentificationData
        The recording.
    nperseg : int, optional
        Welch segment length (default ``min(T, 4096)``).

    Returns
    -------
    f : ndarray
        Frequencies [Hz].
    H : ndarray, complex, shape (F, 2)
        ``theta_m/u`` and ``theta_l/u`` [rad/(N m)].
    coherence : ndarray, shape (F, 2)
        Magnitude-squared coherence of each output with the torque.

    """
    fs = 1.0 / data.dt
    nperseg = nperseg or min(data.samples, 4096)
    u = data.torque - data.torque.mean()
    f, p_uu = signal.welch(u, fs=fs, nperseg=nperseg)
    H, coherence = [], []
    for y in (data.theta_m, data.theta_l):
        y = y - y.mean()
        _, p_uy = signal.csd(u, y, fs=fs, nperseg=nperseg)
        H.append(p_uy / np.where(p_uu > 0, p_uu, np.inf))
        _, c = signal.coherence(u, y, fs=fs, nperseg=nperseg)
        coherence.append(c)
    return f, np.column_stack(H), np.column_stack(coherence)


def model_frequency_response(params: SeaParameters, dt, frequencies):
    """
    Return the ZOH model's FRF ``C (z I - Phi)^-1 Gamma`` at ``z = exp(j 2 pi f dt)``.

    Parameters
    ----------
    params : SeaParameters
        The model.
    dt : float
        Sample period [s].
    frequencies : ndarray
        [Hz].

    Returns
    -------
    ndarray, complex, shape (F, 2)
        ``theta_m/u`` and ``theta_l/u`` [rad/(N m)].

    """
    m = state_space(params)
    Phi, Gamma = zoh(m.A, m.B_u, dt)
    out = np.empty((len(frequencies), 2), dtype=complex)
    for i, f in enumerate(np.asarray(frequencies, dtype=float)):
        z = np.exp(2j * np.pi * f * dt)
        out[i] = (m.C @ np.linalg.solve(z * np.eye(4) - Phi, Gamma))[:, 0]
    return out


# -- equation error -----------------------------------------------------------------------
def equation_error_fit(datasets: Sequence[IdentificationData], initial: SeaParameters,
                       free: Sequence[str], cutoff: Optional[float] = None) -> SeaParameters:
    """
    Fit eqs 1-2 as linear regressions on low-pass filtered derivatives (a starting point).

    Motor: ``u = I_M a_M + C_M w_M + k (theta_M/N^2 - theta_L/N)``; load:
    ``k (theta_M/N - theta_L) = I_L a_L + C_L w_L + K_L theta_L``, with ``k`` from the motor
    equation. Every signal goes through the same zero-phase 4th-order Butterworth low pass
    before differentiating. Biased under measurement noise (the regressors are noisy), so
    only used to start the output-error fit. A negative or non-finite estimate keeps the
    initial value.

    Parameters
    ----------
    datasets : sequence of IdentificationData
        The recordings.
    initial : SeaParameters
        Values of the fixed parameters and fallback values.
    free : sequence of str
        Parameters to estimate (the others keep ``initial``).
    cutoff : float, optional
        Low-pass cutoff [Hz] (default a tenth of the sample rate, at most 100 Hz).

    Returns
    -------
    SeaParameters

    """
    rows_m, rows_l = [], []
    N = initial.N
    for d in datasets:
        fs = 1.0 / d.dt
        fc = cutoff or min(0.1 * fs, 100.0)
        sos = signal.butter(4, fc, fs=fs, output='sos')
        pad = min(3 * 25, d.samples - 1)
        u, ym, yl = (signal.sosfiltfilt(sos, v, padlen=pad)
                     for v in (d.torque, d.theta_m, d.theta_l))
        wm, wl = np.gradient(ym, d.dt), np.gradient(yl, d.dt)
        am, al = np.gradient(wm, d.dt), np.gradient(wl, d.dt)
        trim = slice(min(50, d.samples // 10), d.samples - min(50, d.samples // 10))
        rows_m.append(np.column_stack([am, wm, ym / N ** 2 - yl / N, u])[trim])
        rows_l.append(np.column_stack([al, wl, yl, ym / N - yl])[trim])
    motor, load = np.vstack(rows_m), np.vstack(rows_l)
    values = initial.as_dict()

    def regress(columns, names, target):
        known = [i for i, n in enumerate(names) if n not in free]
        unknown = [i for i, n in enumerate(names) if n in free]
        rhs = target - sum((columns[:, i] * values[names[i]] for i in known),
                           np.zeros(columns.shape[0]))
        if not unknown:
            return
        scale = np.linalg.norm(columns[:, unknown], axis=0)
        scale[scale == 0] = 1.0
        solution = np.linalg.lstsq(columns[:, unknown] / scale, rhs, rcond=None)[0] / scale
        for i, v in zip(unknown, solution):
            if math.isfinite(v) and v > 0:
                values[names[i]] = float(v)

    regress(motor[:, :3], ('I_M', 'C_M', 'k'), motor[:, 3])
    load_target = load[:, 3] * values['k']
    regress(load[:, :3], ('I_L', 'C_L', 'K_L'), load_target)
    return SeaParameters.from_mapping(values)


# -- output error -------------------------------------------------------------------------
@dataclass
class FitResult:
    """
    An identified model with its uncertainty and its fit to the data.

    Attributes
    ----------
    params : SeaParameters
        The identified model (fixed parameters at their given value).
    free : tuple of str
        The estimated parameters.
    standard_errors : dict
        ``{name: standard error}`` of each free parameter (SI units), from the Jacobian
        (``s^2 (J^T J)^-1`` in log-parameters, ``s^2`` the residual variance of the
        weighted fit); 0 for a fixed parameter.
    correlation : ndarray
        Correlation matrix of the free parameters' estimates (order of ``free``).
    nrmse : list of dict
        Per recording: ``{'theta_m': ..., 'theta_l': ...}``,
        ``||y - y_hat||/||y - mean(y)||`` [-] (0 is perfect).
    vaf : list of dict
        Per recording, variance accounted for ``100 (1 - var(y - y_hat)/var(y))`` [%].
    noise_std : ndarray, shape (2,)
        Residual standard deviation of each angle [rad].
    condition_number : float
        Of the column-normalised Jacobian.
    warnings : list of str
        Poor excitation (condition number, band vs. the spring resonance), a residual that
        is not white (unmodelled dynamics), a poor fit.
    residual_spectrum : dict
        ``{'f': Hz, 'theta_m': rad^2/Hz, 'theta_l': rad^2/Hz}``: Welch PSD of the residuals
        (flat for white measurement noise; a bump shows unmodelled dynamics).
    predictions : list of ndarray
        Simulated angles ``(T, 2)`` per recording.
    initial_states : list of ndarray
        Estimated ``x0`` per recording; ``offsets`` the constant angle offsets [rad].
    band : tuple
        The excitation band ``(f_low, f_high)`` [Hz]; ``resonance`` the identified spring
        resonance [Hz].
    coulomb_friction, coulomb_friction_se : float or None
        The estimated Coulomb friction torque on the motor and its standard error [N m]
        (``identify(coulomb_friction=True)``; else None). ``correlation`` then has one more
        row and column, last, for it.

    """

    params: SeaParameters
    free: tuple
    standard_errors: Dict[str, float]
    correlation: np.ndarray
    nrmse: List[dict]
    vaf: List[dict]
    noise_std: np.ndarray
    condition_number: float
    warnings: List[str]
    residual_spectrum: dict
    predictions: List[np.ndarray]
    initial_states: List[np.ndarray]
    offsets: List[np.ndarray]
    band: tuple
    resonance: float
    start: SeaParameters
    cost: float
    evaluations: int
    datasets: list = field(default_factory=list, repr=False)
    coulomb_friction: Optional[float] = None
    coulomb_friction_se: Optional[float] = None

    def relative_errors(self, truth: SeaParameters) -> Dict[str, float]:
        """Return ``(estimate - truth)/truth`` of each free parameter [-]."""
        return {n: (getattr(self.params, n) - getattr(truth, n)) / getattr(truth, n)
                for n in self.free}

    def as_dict(self) -> dict:
        """Return a JSON-ready summary (parameters, standard errors, fit, warnings)."""
        return {
            'parameters': self.params.as_dict(),
            'free': list(self.free),
            'standard_errors': dict(self.standard_errors),
            'relative_standard_errors': {n: self.standard_errors[n] / getattr(self.params, n)
                                         for n in self.free},
            'start': self.start.as_dict(),
            'nrmse': self.nrmse, 'vaf_percent': self.vaf,
            'noise_std_deg': [float(np.rad2deg(s)) for s in self.noise_std],
            'condition_number': self.condition_number,
            'excitation_band_hz': list(self.band),
            'spring_resonance_hz': self.resonance,
            'correlation': self.correlation.tolist(),
            'warnings': list(self.warnings),
            'cost': self.cost, 'evaluations': self.evaluations,
            'recordings': [{'label': d.label, 'samples': d.samples, 'dt': d.dt}
                           for d in self.datasets],
            'coulomb_friction': self.coulomb_friction,
            'coulomb_friction_standard_error': self.coulomb_friction_se,
        }


class _Problem:
    """
    The separable least-squares problem: log-parameters in, weighted residuals out.

    With ``friction`` the last entry of the vector is the Coulomb friction torque on the
    motor in units of the torque's standard deviation (linear, not a logarithm: it may be
    0): its regressor is the forced response to ``-sign(omega_M)``, held like the command.
    """

    def __init__(self, datasets, base, free, offsets, friction=False):
        self.datasets, self.base, self.free, self.offsets = datasets, base, tuple(free), offsets
        self.weights = np.array([1.0 / max(np.std(np.concatenate(
            [getattr(d, n) for d in datasets])), 1e-12) for n in ('theta_m', 'theta_l')])
        self.friction = friction
        self.torque_scale = float(np.std(np.concatenate([d.torque for d in datasets])))
        self.signs = [motor_velocity_sign(d.theta_m, d.dt) for d in datasets] \
            if friction else None

    def params(self, values):
        log_values = values[:len(self.free)]
        values = dict(zip(self.free, np.exp(log_values)))
        return SeaParameters.from_mapping(values, base=self.base)

    def coulomb(self, values) -> float:
        """Return the Coulomb friction torque [N m] of the vector (0 without friction)."""
        return float(values[-1]) * self.torque_scale if self.friction else 0.0

    def fit_one(self, p, i, friction=0.0):
        """Return recording ``i``'s prediction, ``x0`` (and offsets) by linear least squares."""
        d = self.datasets[i]
        torque = d.torque
        if self.friction:
            torque = torque - friction * self.signs[i]
        forced, basis = _responses(p, d.dt, torque)
        T, w = d.samples, self.weights
        n_lin = 6 if self.offsets else 4
        M = np.zeros((T, 2, n_lin))                          # weighted linear regressors
        M[:, :, :4] = basis * w[None, :, None]
        if self.offsets:
            M[:, 0, 4], M[:, 1, 5] = w[0], w[1]
        target = (d.outputs - forced) * w[None, :]
        M = M.reshape(2 * T, n_lin)
        scale = np.linalg.norm(M, axis=0)
        scale[scale == 0] = 1.0
        theta = linalg.lstsq(M / scale, target.reshape(-1), lapack_driver='gelsy',
                             check_finite=False)[0] / scale
        y_hat = forced + basis @ theta[:4]
        if self.offsets:
            y_hat = y_hat + theta[4:6][None, :]
        return y_hat, theta

    def update_signs(self, values):
        """Take ``sign(omega_M)`` from the model's noise-free prediction at ``values``."""
        p, friction = self.params(values), self.coulomb(values)
        self.signs = [motor_velocity_sign(self.fit_one(p, i, friction)[0][:, 0], d.dt,
                                          smooth=False)
                      for i, d in enumerate(self.datasets)]

    def residuals(self, values):
        try:
            p = self.params(values)
        except ValueError:
            return np.full(sum(2 * d.samples for d in self.datasets), 1e6)
        friction = self.coulomb(values)
        out = []
        for i, d in enumerate(self.datasets):
            y_hat, _ = self.fit_one(p, i, friction)
            r = ((d.outputs - y_hat) * self.weights[None, :]).reshape(-1)
            out.append(np.where(np.isfinite(r), r, 1e6))
        return np.concatenate(out)


def motor_velocity_sign(theta_m, dt, smooth=True) -> np.ndarray:
    """
    Return ``sign(omega_M)`` at each sample from motor angles [rad] (the friction regressor).

    ``smooth``: measured angles, differentiated by a Savitzky-Golay filter (quadratic,
    11 ms window); else a noise-free prediction, by central differences. A motor that stands
    still gives 0 (no friction torque) in both.
    """
    theta_m = np.asarray(theta_m, dtype=float)
    if smooth:
        window = max(5, 2 * int(round(0.005 / dt)) + 1)
        if theta_m.size <= window:
            return np.sign(np.gradient(theta_m, dt))
        omega = signal.savgol_filter(theta_m, window, 2, deriv=1, delta=dt)
        # The filter of a constant angle leaves rounding (~1e-13 rad/s at 10 rad, 1 kHz), whose
        # sign is random; below 1e3 eps |theta|/dt it is rounding, far below any encoder's
        # velocity resolution (1e-4 rad over the 11 ms window is 1e-2 rad/s).
        rounding = 1e3 * np.finfo(float).eps * np.max(np.abs(theta_m)) / dt
        omega[np.abs(omega) <= rounding] = 0.0
    else:
        omega = np.gradient(theta_m, dt)
    return np.sign(omega)


def _fit_statistics(y, y_hat):
    nrmse, vaf = {}, {}
    for j, name in enumerate(('theta_m', 'theta_l')):
        e = y[:, j] - y_hat[:, j]
        spread = np.linalg.norm(y[:, j] - y[:, j].mean())
        nrmse[name] = float(np.linalg.norm(e) / spread) if spread > 0 else math.inf
        var = float(np.var(y[:, j]))
        vaf[name] = float(100.0 * (1.0 - np.var(e) / var)) if var > 0 else -math.inf
    return nrmse, vaf


def identify(datasets: Sequence[IdentificationData], initial: Optional[SeaParameters] = None,
             fixed: Sequence[str] = DEFAULT_FIXED, offsets: bool = True,
             equation_error_start: bool = True, reweight: bool = True,
             coulomb_friction: bool = False) -> FitResult:
    """
    Fit one SEA model to one or more recordings by output error (see the module docstring).

    Parameters
    ----------
    datasets : sequence of IdentificationData
        The recordings; each gets its own initial state (and angle offsets).
    initial : SeaParameters, optional
        Starting values and the values of the fixed parameters (default Table 1).
    fixed : sequence of str
        Parameters held at ``initial`` (default ``('N',)``); any of
        ``I_M, I_L, C_M, C_L, K_L, k, N``.
    offsets : bool
        Estimate a constant offset of each measured angle per recording (an encoder zero).
    equation_error_start : bool
        Start from :func:`equation_error_fit` (else from ``initial``); the fit also tries
        ``initial`` and keeps the better one if the first fit explains the data poorly.
    reweight : bool
        Refit once with each angle weighted by its residual standard deviation (near
        maximum likelihood for white measurement noise).
    coulomb_friction : bool
        Also estimate a Coulomb friction torque ``F_c`` [N m] on the motor shaft: the
        torque ``u_k - F_c sign(omega_M,k)`` drives the model (held over the period, as
        the plant's friction). ``sign(omega_M)`` comes first from the measured motor angle
        (Savitzky-Golay derivative), then from the fitted model's prediction, and the fit
        is refined once with it. Without it a linear model absorbs the friction as
        viscous damping in ``C_M``.

    Returns
    -------
    FitResult

    Raises
    ------
    InputError
        If no data is given, a name in ``fixed`` is not a parameter, or every parameter is
        fixed.

    """
    datasets = list(datasets)
    if not datasets:
        raise InputError('no recordings to identify from')
    initial = initial or SeaParameters()
    unknown = sorted(set(fixed) - set(SEA_FIELDS))
    if unknown:
        raise InputError(f'cannot fix {unknown}: not a parameter; choose from {list(SEA_FIELDS)}')
    free = tuple(n for n in ('I_M', 'C_M', 'k', 'I_L', 'C_L', 'K_L', 'N') if n not in fixed)
    if not free:
        raise InputError('every parameter is fixed: nothing to identify')
    for d in datasets:
        if float(np.std(d.torque)) < MIN_TORQUE_STD:
            raise InputError(f'{d.label or "a recording"}: no excitation: the motor torque '
                             'is constant')
    problem = _Problem(datasets, initial, free, offsets, friction=coulomb_friction)
    starts = [equation_error_fit(datasets, initial, free)] if equation_error_start else []
    starts.append(initial)

    def solve(start):
        x0 = np.log([getattr(start, n) for n in free])
        if coulomb_friction:
            x0 = np.append(x0, 0.0)
        return least_squares(problem.residuals, x0, method='lm', xtol=1e-8, ftol=1e-10)

    best, start_used, evaluations = None, None, 0
    for start in starts:
        result = solve(start)
        evaluations += result.nfev
        if best is None or result.cost < best.cost:
            best, start_used = result, start
        y = np.vstack([d.outputs for d in datasets])
        if 2 * best.cost / y.size < 0.05:           # explains > 95 % of the weighted variance
            break
    if coulomb_friction:
        problem.update_signs(best.x)
    if reweight:
        p, friction = problem.params(best.x), problem.coulomb(best.x)
        residual = np.vstack([d.outputs - problem.fit_one(p, i, friction)[0]
                              for i, d in enumerate(datasets)])
        problem.weights = 1.0 / np.maximum(residual.std(axis=0), 1e-15)
    if reweight or coulomb_friction:
        best = least_squares(problem.residuals, best.x, method='lm', xtol=1e-8, ftol=1e-10)
        evaluations += best.nfev
    params, friction = problem.params(best.x), problem.coulomb(best.x)
    J = best.jac
    n_obs, n_lin = J.shape[0], len(datasets) * (6 if offsets else 4)
    s2 = 2.0 * best.cost / max(n_obs - best.x.size - n_lin, 1)
    norms = np.linalg.norm(J, axis=0)
    norms[norms == 0] = 1.0
    singular = np.linalg.svd(J / norms, compute_uv=False)
    condition = float(singular[0] / singular[-1]) if singular[-1] > 0 else math.inf
    try:
        cov = s2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        cov = np.full((len(free), len(free)), math.inf)
    sd_log = np.sqrt(np.abs(np.diag(cov)))       # the friction's entry: linear, scaled
    standard_errors = {n: float(getattr(params, n) * s) for n, s in zip(free, sd_log)}
    friction_se = float(sd_log[-1] * problem.torque_scale) if coulomb_friction else None
    for n in SEA_FIELDS:
        standard_errors.setdefault(n, 0.0)
    with np.errstate(invalid='ignore', divide='ignore'):
        correlation = cov / np.outer(sd_log, sd_log)

    predictions, states, offs, nrmse, vaf, residuals = [], [], [], [], [], []
    for i, d in enumerate(datasets):
        y_hat, theta = problem.fit_one(params, i, friction)
        predictions.append(y_hat)
        states.append(theta[:4])
        offs.append(theta[4:6] if offsets else np.zeros(2))
        a, b = _fit_statistics(d.outputs, y_hat)
        nrmse.append(a)
        vaf.append(b)
        residuals.append(d.outputs - y_hat)
    residual = np.vstack(residuals)
    dt = datasets[0].dt
    nperseg = min(min(d.samples for d in datasets), 4096)
    spectrum = {'f': None}
    for j, name in enumerate(('theta_m', 'theta_l')):
        psds = [signal.welch(r[:, j], fs=1.0 / d.dt, nperseg=nperseg) for r, d in
                zip(residuals, datasets) if abs(d.dt - dt) < 1e-9 * dt]
        spectrum['f'] = psds[0][0]
        spectrum[name] = np.mean([p for _, p in psds], axis=0)

    warnings = []
    if condition > CONDITION_WARNING:
        warnings.append('poor excitation: the condition number of the Jacobian is '
                        f'{condition:.3g} (> {CONDITION_WARNING:g}); some parameters are '
                        'barely identifiable from this data')
    band = excitation_band(np.concatenate([d.torque for d in datasets]), dt)
    resonance = spring_resonance(params)
    if not band[0] <= resonance <= band[1]:
        warnings.append(f'the excitation band {band[0]:.3g}-{band[1]:.3g} Hz does not cover '
                        f'the spring resonance at {resonance:.3g} Hz: excite across it')
    f = spectrum['f']
    low, high = (f > 0) & (f <= max(band[1], f[1]) / 10.0), f >= 0.25 / dt
    for name in ('theta_m', 'theta_l'):
        if low.any() and high.any():
            floor = max(float(np.median(spectrum[name][high])), 1e-300)
            ratio = float(np.median(spectrum[name][low])) / floor
            if ratio > WHITENESS_WARNING:
                warnings.append(f'the residual of {name} is not white (its spectrum below '
                                f'{f[low][-1]:.3g} Hz is {ratio:.3g}x its level above '
                                f'{0.25 / dt:.3g} Hz): dynamics the model lacks (friction, '
                                'delay, backlash?)')
    for i, fit in enumerate(vaf):
        for name, value in fit.items():
            if value < 90.0:
                warnings.append(f'recording {i} ({datasets[i].label}): the model explains only '
                                f'{value:.1f} % of the variance of {name}')
    return FitResult(params=params, free=free, standard_errors=standard_errors,
                     correlation=correlation, nrmse=nrmse, vaf=vaf,
                     noise_std=residual.std(axis=0), condition_number=condition,
                     warnings=warnings, residual_spectrum=spectrum, predictions=predictions,
                     initial_states=states, offsets=offs, band=band, resonance=resonance,
                     start=start_used, cost=float(best.cost), evaluations=int(evaluations),
                     datasets=datasets,
                     coulomb_friction=friction if coulomb_friction else None,
                     coulomb_friction_se=friction_se)
