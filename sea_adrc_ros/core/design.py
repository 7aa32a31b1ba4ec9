"""Discretization and pole-placement helpers shared by every observer and control law."""
import math

import numpy as np
from scipy.linalg import expm, matrix_balance

__all__ = ['DesignError', 'zoh', 'zoh_delta', 'acker', 'place_observer',
           'place_observer_structured', 'check_poles', 'char_poly']


class DesignError(ValueError):
    """A controller or observer design failed (placement, stability, rate, ...)."""


def zoh(A, B, dt):
    """
    Exact zero-order-hold discretization ``(Phi, Gamma)`` of ``x' = A x + B u``.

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
    """
    ZOH discretization in delta-operator form: ``(Delta, Gamma)`` with ``Phi = I + dt Delta``.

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
    """
    Single-input pole placement (Ackermann): ``K`` with ``eig(A - B K) = poles``.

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


def _faddeev_leverrier(M):
    """
    Characteristic polynomial coefficients of ``M`` by the Faddeev-LeVerrier recursion.

    Written here rather than ``numpy.poly`` on purpose: ``numpy.poly`` goes through the
    eigenvalues, which near a pole of multiplicity ``n`` carry noise of order
    ``eps^(1/n)``; that noise stalls a least-squares solver. The recursion uses products and
    traces only (a polynomial in the entries), accurate for the small, scaled matrices here.
    """
    n = M.shape[0]
    coefficients = np.zeros(n + 1)
    coefficients[0] = 1.0
    B = np.eye(n)
    for k in range(1, n + 1):
        AB = M @ B
        coefficients[k] = -np.trace(AB) / k
        B = AB + coefficients[k] * np.eye(n)
    return coefficients


def place_observer_structured(Phi, C, poles, free, L0, max_iterations=50):
    """
    Multi-output observer gain with a prescribed pattern, solved numerically.

    Finds ``L`` with ``L[~free] = L0[~free]`` and ``char_poly(Phi - L C) = prod(z - poles)``
    (the paper solved the same equations with Matlab's ``vpasolve``), starting from ``L0``.

    The solver is written here: minimum-norm Gauss-Newton steps (``lstsq`` on a central
    difference Jacobian) on the characteristic polynomial of the balanced matrix scaled to
    unit pole radius. The system is underdetermined (``2n`` gains, ``n`` coefficients);
    minimum-norm steps stay close to the Remark-1 initial guess and converge quadratically,
    where ``scipy.optimize.least_squares`` ('trf') stalled on a quarter of the cases tried.

    Parameters
    ----------
    Phi : ndarray (n, n)
        State matrix of the (continuous or delta-operator) model.
    C : ndarray (p, n)
        Output matrix.
    poles : array_like (n,)
        Target poles of ``Phi - L C`` (same domain as ``Phi``).
    free : bool ndarray (n, p)
        Entries of ``L`` the solver may change.
    L0 : ndarray (n, p)
        Initial gain; also the value of the fixed entries.
    max_iterations : int
        Maximum number of Gauss-Newton steps.

    Raises
    ------
    DesignError
        If the solver does not reach the target polynomial.

    """
    poles = np.asarray(poles)
    radius = float(np.max(np.abs(poles)))
    target = np.real(np.poly(poles / radius))
    # Balanced, radius-scaled coordinates: M = T^-1 (Phi - L C) T / radius.
    _, (scaling, _) = matrix_balance((Phi - L0 @ C) / radius, permute=False, separate=True)
    Phi_b = Phi / radius * (1.0 / scaling)[:, None] * scaling[None, :]
    C_b = C * scaling[None, :]
    L_b = (L0 * (1.0 / scaling)[:, None] / radius).ravel()
    index = np.flatnonzero(np.asarray(free).ravel())
    shape = L0.shape

    def residual(flat):
        return _faddeev_leverrier(Phi_b - flat.reshape(shape) @ C_b)[1:] - target[1:]

    r = residual(L_b)
    for _ in range(max_iterations):
        if np.max(np.abs(r)) < 1e-13:
            break
        J = np.empty((r.size, index.size))
        for column, i in enumerate(index):
            h = 1e-7 * max(1.0, abs(L_b[i]))
            up, down = L_b.copy(), L_b.copy()
            up[i] += h
            down[i] -= h
            J[:, column] = (residual(up) - residual(down)) / (2.0 * h)
        L_b[index] -= np.linalg.lstsq(J, r, rcond=None)[0]
        r = residual(L_b)
    L = L_b.reshape(shape) * scaling[:, None] * radius
    error = np.max(np.abs(char_poly((Phi - L @ C) / radius) - target))
    if not np.isfinite(error) or error > 1e-8:
        raise DesignError(f'structured observer placement did not converge: normalized '
                          f'characteristic polynomial off by {error:.3g}')
    return L


def check_poles(M, poles, what, dt=None):
    """
    Verify that ``eig(M)`` are the placed ``poles``; raise :class:`DesignError` otherwise.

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


def delta_pole(omega, dt):
    """Delta-operator image ``(exp(-omega dt) - 1)/dt`` [1/s] of a pole at ``-omega``."""
    return math.expm1(-omega * dt) / dt
