"""Linear SEA model: state space (eqs 13-15, 30) and the canonical 4th-order form (eq 25)."""
from typing import NamedTuple

import numpy as np

from .params import SeaParameters

__all__ = ['StateSpace', 'STATE_NAMES', 'state_space', 'canonical_form', 'spring_torque',
           'load_torque_input', 'motor_torque_input']

STATE_NAMES = ('theta_m', 'theta_l', 'omega_m', 'omega_l')
"""Plant state order: motor angle, load angle [rad], motor and load velocity [rad/s]."""


class StateSpace(NamedTuple):
    """
    Continuous-time SEA model ``x' = A x + B_u u + B_f f``, ``y = C x`` (eq 15 / eq 30).

    ``x = [theta_M, theta_L, dtheta_M, dtheta_L]``, ``u = tau_M`` [N m] and the lumped
    disturbances ``f = [f1, f2]`` enter as accelerations [rad/s^2] of the motor and the load.
    ``C`` measures both angles (eq 15); eq 30's position output is row 1 of ``C``.
    """

    A: np.ndarray
    B_u: np.ndarray
    B_f: np.ndarray
    C: np.ndarray


def state_space(p: SeaParameters) -> StateSpace:
    """
    Return the SEA state-space model of eqs 13-15 (and 30).

    The paper's printed ``B_u`` of eq 15 is garbled; the one here follows from eq 13:
    ``B_u = [0, 0, 1/I_M, 0]^T``, ``B_f = [[0, 0], [0, 0], [1, 0], [0, 1]]``, ``C = [I_2, 0]``.

    Parameters
    ----------
    p : SeaParameters
        Physical parameters.

    Returns
    -------
    StateSpace
        ``A`` (4x4), ``B_u`` (4x1), ``B_f`` (4x2), ``C`` (2x4).

    """
    A = np.array([
        [0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
        [-p.k / (p.N ** 2 * p.I_M), p.k / (p.N * p.I_M), -p.C_M / p.I_M, 0.0],
        [p.k / (p.N * p.I_L), -(p.K_L + p.k) / p.I_L, 0.0, -p.C_L / p.I_L],
    ])
    B_u = np.array([[0.0], [0.0], [1.0 / p.I_M], [0.0]])
    B_f = np.array([[0.0, 0.0], [0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    return StateSpace(A, B_u, B_f, C)


def load_torque_input(p: SeaParameters) -> np.ndarray:
    """Input column of an external load torque ``tau_L`` [N m] (eq 2): ``f2 = tau_L/I_L``."""
    return np.array([[0.0], [0.0], [0.0], [1.0 / p.I_L]])


def motor_torque_input(p: SeaParameters) -> np.ndarray:
    """Input column of a motor-side disturbance torque [N m]: ``f1 = tau_1/I_M``."""
    return np.array([[0.0], [0.0], [1.0 / p.I_M], [0.0]])


def canonical_form(p: SeaParameters):
    """
    Coefficients of the canonical 4th-order form of eq 25.

    ``theta_L'''' + a3 theta_L''' + a2 theta_L'' + a1 theta_L' + a0 theta_L = b u``.

    The printed right-hand side of eq 25, ``k/(I_L I_M N^2) u``, has one ``N`` too many:
    eliminating ``theta_M`` from eqs 1-2 gives ``b = k/(N I_L I_M)`` (= 203174.6 for Table 1,
    the value §5.2 uses), which is what this returns.

    Returns
    -------
    a : ndarray, shape (4,)
        ``[a0, a1, a2, a3]`` [1/s^4, 1/s^3, 1/s^2, 1/s].
    b : float
        Input gain [rad/(N m s^4)].

    """
    IL, IM, CL, CM, KL, k, N = p.I_L, p.I_M, p.C_L, p.C_M, p.K_L, p.k, p.N
    den = IL * IM * N ** 2
    a3 = (CL * IM + CM * IL) / (IL * IM)
    a2 = ((CL * CM + IM * KL + IM * k) * N ** 2 + k * IL) / den
    a1 = (CM * (k + KL) * N ** 2 + k * CL) / den
    a0 = k * KL / den
    return np.array([a0, a1, a2, a3]), k / (N * IL * IM)


def spring_torque(p: SeaParameters, theta_m, theta_l):
    """Interaction (spring) torque ``k (theta_M/N - theta_L)`` [N m], eq 3."""
    return p.k * (np.asarray(theta_m) / p.N - np.asarray(theta_l))
