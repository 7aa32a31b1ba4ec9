"""Discretization and pole-placement helpers shared by every observer and control law."""
import math

import numpy as np
from scipy.linalg import expm, matrix_balance
from scipy.optimize import least_squares

__all__ = ['DesignError', 'zoh', 'zoh_delta', 'acker', 'place_observer', 'place_observer_structured',
           'check_poles', 'char_poly']


class DesignError(ValueError):
    """A controller or observer design failed (placement, stability, rate, ...)."""


def zoh(A, B, dt):
    """Exact zero-order-hold discretization ``(Phi, Gamma)`` of ``x' = A x + B u``.

    Computed with one matrix exponential of the block matrix ``[[A, B], [0, 0]] dt``
    (what ``scipy.signal.cont2discrete(..., method='zoh')`` does, without its C/D overhead).
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = A
    block[:n, n:] = B
    M = expm(block * dt)
    return M[:n, :n], M[:n, n:]


def zoh_delta(A, B, dt):
    """ZOH discretization in delta-operator form: ``(Delta, Gamma)`` with ``Phi = I + dt Delta``.

    ``Delta = A S / dt`` and ``Gamma = S B`` where ``S = int_0^dt exp(A t) dt`` comes from one
    Van Loan exponential, so ``Delta`` is accurate even where ``Phi - I`` would cancel digits.
    Pole placement on ``Delta`` is as well conditioned as in continuous time, while on ``Phi``
    (all eigenvalues near 1 at a fast rate) the observability matrix is numerically singular.

    References
    ----------
    Middleton & Goodwin (1990), *Digital Control and Estimation: A Unified Approach*.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.asarray(B, dtype=float).reshape(A.shape[0], -1)
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = A
    block[:n, n:] = np.eye(n)
    S = expm(block * dt)[:n, n:]
    return A @ S / dt, S @ B


def acker(A, B, poles):
    """Single-input pole placement (Ackermann): ``K`` with ``eig(A - B K) = poles``.

    Uses :func:`control.acker` (imported here, not at module import: ``import control``
    costs over a second). scipy's ``place_poles`` cannot place a pole of multiplicity
    greater than ``rank(B)``, and every design here puts all poles at one place.
    """
    import control  # noqa: PLC0415 - slow import, only at design time

    try:
        K = control.acker(np.asarray(A, float), np.asarray(B, float).reshape(-1, 1),
                          np.asarray(poles))
    except ValueError as error:  # python-control: 'System not reachable'
        raise DesignError(f'pole placement failed: {error}') from error
    return np.asarray(K, dtype=float).reshape(1, -1)


def place_observer(A, C, poles):
    """Single-output observer gain ``L`` (n x 1) with ``eig(A - L C) = poles`` (closed form)."""
    return acker(np.asarray(A).T, np.asarray(C).reshape(1, -1).T, poles).T


def char_poly(M):
    """Characteristic polynomial coefficients of ``M`` (highest power first)."""
    return np.real(np.poly(M))


def place_observer_structured(Phi, C, poles, free, L0):
    """Multi-output observer gain with a prescribed pattern, solved numerically.

    Finds ``L`` with ``L[~free] = L0[~free]`` and ``char_poly(Phi - L C) = prod(z - poles)``
    by least squares on the polynomial coefficients (the paper solved the same
    equations with Matlab's ``vpasolve``), starting from ``L0``. The system is underdetermined
    when ``free`` has more entries than states; the solver then stays close to ``L0``.

    Parameters
    ----------
    Phi : ndarray (n, n)
        State matrix of the (discrete or continuous) model.
    C : ndarray (p, n)
    poles : array_like (n,)
    free : bool ndarray (n, p)
        Entries of ``L`` the solver may change.
    L0 : ndarray (n, p)
        Initial gain; also the value of the fixed entries.

    Raises
    ------
    DesignError
        If the solver does not reach the target polynomial.
    """
    # Work on M / |pole| so that the target polynomial has binomial-sized coefficients.
    radius = float(np.max(np.abs(poles)))
    target = np.real(np.poly(np.asarray(poles) / radius))
    scale = np.where(np.abs(L0[free]) > 0, np.abs(L0[free]), 1.0)

    def gains(theta):
        L = L0.copy()
        L[free] = theta * scale
        return L

    def residual(theta):
        return char_poly((Phi - gains(theta) @ C) / radius)[1:] - target[1:]

    square = int(free.sum()) == len(target) - 1
    solution = least_squares(residual, L0[free] / scale, method='lm' if square else 'trf',
                             xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=5000)
    L = gains(solution.x)
    error = np.max(np.abs(residual(solution.x)))
    if not np.isfinite(error) or error > 1e-9:
        raise DesignError(f'structured observer placement did not converge: largest '
                          f'normalized '
                          f'polynomial coefficient error {error:.3g} (solver: {solution.message})')
    return L


def check_poles(M, poles, what, dt=None):
    """Verify that ``eig(M)`` are the placed ``poles``; raise :class:`DesignError` otherwise.

    ``M`` is a continuous state matrix, or with ``dt`` a delta-operator matrix ``(Phi - I)/dt``
    whose poles ``(z - 1)/dt`` stand for ``z``; stability is then ``|1 + dt lambda| < 1``.

    All designs here place a pole of multiplicity ``n``, whose computed eigenvalues split by
    about ``(eps ||M||)^(1/n)`` even for an exact matrix. So the check is twofold: the
    characteristic polynomial must match to 1e-7 (relative, per coefficient), and every
    eigenvalue must lie within that splitting radius of its target (and be stable).

    Returns
    -------
    ndarray
        The computed eigenvalues.
    """
    M = np.asarray(M, dtype=float)
    poles = np.asarray(poles, dtype=complex)
    n = M.shape[0]
    eig = np.linalg.eigvals(M)
    target = np.real(np.poly(poles))
    got = char_poly(M)
    coefficient_error = np.max(np.abs(got - target) / np.maximum(1.0, np.abs(target)))
    if not np.isfinite(coefficient_error) or coefficient_error > 1e-7:
        raise DesignError(f'{what}: characteristic polynomial off by {coefficient_error:.3g} '
                          f'(relative); eigenvalues {np.sort_complex(eig)} instead of {poles}')
    radius = np.max(np.abs(poles))
    balanced_norm = np.linalg.norm(matrix_balance(M, permute=False)[0]) / max(radius, 1e-300)
    tolerance = radius * (1e-9 + 20.0 * (np.finfo(float).eps * max(1.0, balanced_norm))
                          ** (1.0 / n))
    far = max(np.min(np.abs(e - poles)) for e in eig)
    if far > tolerance:
        raise DesignError(f'{what}: eigenvalue {far:.3g} away from its target '
                          f'(tolerance {tolerance:.3g}); eigenvalues {np.sort_complex(eig)}')
    unstable = (np.any(np.abs(1.0 + dt * eig) >= 1.0) if dt is not None
                else np.any(eig.real >= 0.0))
    if unstable:
        raise DesignError(f'{what}: unstable eigenvalues {np.sort_complex(eig)}')
    return eig


def discrete_pole(omega, dt):
    """Discrete image ``exp(-omega dt)`` of a continuous pole at ``-omega`` [rad/s]."""
    return math.exp(-omega * dt)


def delta_pole(omega, dt):
    """Delta-operator image ``(exp(-omega dt) - 1)/dt`` [1/s] of a pole at ``-omega``."""
    return math.expm1(-omega * dt) / dt
