"""
Design-time pieces of the control laws.

State feedback, disturbance compensation u_d, reference scaling N_x/N_u, the force feedforward
filter P_F and the DOB baseline.

Every quantity is computed numerically from the controller's model, so it follows any
parameter set (not only Table 1) and any mismatch between controller and plant.
"""
import math

import numpy as np
from scipy.signal import cont2discrete

from .design import acker, DesignError, zoh

__all__ = ['chain_gains', 'state_feedback', 'disturbance_compensation', 'reference_scaling',
           'butterworth2', 'feedforward_filter', 'discretize_filter', 'DobDesign', 'design_dob']


def chain_gains(order, omega_c):
    """
    Gains ``[k1, ..., k_order]`` placing a chain of ``order`` integrators at ``-omega_c``.

    ``u0 = k1 (r - x1) - k2 x2 - ...`` gives ``(s + omega_c)^order`` (eqs 12, 29): for order
    2 ``[omega_c^2, 2 omega_c]``, for order 4 ``[omega_c^4, 4 omega_c^3, 6 omega_c^2, 4 omega_c]``.
    Computed by Ackermann on the chain, not typed in.
    """
    A = np.eye(order, k=1)
    B = np.zeros((order, 1))
    B[-1, 0] = 1.0
    return acker(A, B, [-omega_c] * order)[0]


def state_feedback(A, B_u, omega_c):
    """``K_x`` (1 x n) with every eigenvalue of ``A + B_u K_x`` at ``-omega_c`` (eq 31-32)."""
    return -acker(A, B_u, [-omega_c] * np.asarray(A).shape[0])


def disturbance_compensation(A, B_u, B_f, C, K_x):
    """
    Coefficients of ``u_d`` that remove the disturbances from the output (eqs 32-36).

    With ``A_bar = A + B_u K_x`` and ``n`` states, the ``n``-th derivative of ``y`` is
    (eq 33) ``C A_bar^n x + H_u [u_d ...] + H_f [f; f'; ...]``; eliminating ``x`` with the
    first ``n - 1`` derivatives (eqs 34-35) leaves eq 36, whose disturbance terms vanish when
    ``(C A_bar^(n-1) B_u) u_d = -(H_f - C A_bar^n O^-1 T_f) [f; f'; ...; f^(n-1)]``.
    That needs the input's relative degree to be ``n`` (true for the SEA's load angle);
    otherwise ``u_d`` would obey a differential equation and a ``DesignError`` is raised.

    Returns
    -------
    ndarray, shape (n_f, n)
        ``D[j, i]`` multiplies ``f_j^(i)``: ``u_d = sum_ij D[j, i] f_j^(i)`` [N m per rad/s^(2+i)].

    """
    A = np.asarray(A, float)
    n = A.shape[0]
    B_u = np.asarray(B_u, float).reshape(n, 1)
    B_f = np.asarray(B_f, float).reshape(n, -1)
    C = np.asarray(C, float).reshape(1, n)
    A_bar = A + B_u @ np.asarray(K_x, float).reshape(1, n)
    powers = [np.linalg.matrix_power(A_bar, i) for i in range(n + 1)]
    markov_u = [float((C @ powers[i] @ B_u)[0, 0]) for i in range(n)]
    scale = max(abs(m) for m in markov_u)
    if any(abs(m) > 1e-12 * scale for m in markov_u[:n - 1]):
        raise DesignError(f'u_d of eq 36 needs the input relative degree to equal the order '
                          f'{n}; Markov parameters C A^i B_u = {markov_u}')
    obs = np.vstack([C @ powers[i] for i in range(n)])            # eq 34's observability O
    n_f = B_f.shape[1]
    # T_f: row i (derivative i of y) holds C A^(i-1-l) B_f on the block of f^(l), l < i.
    T_f = np.zeros((n, n * n_f))
    H_f = np.zeros((1, n * n_f))
    for i in range(n + 1):
        for lag in range(i):
            block = C @ powers[i - 1 - lag] @ B_f
            if i < n:
                T_f[i, lag * n_f:(lag + 1) * n_f] = block
            else:
                H_f[0, lag * n_f:(lag + 1) * n_f] = block
    G_f = H_f - C @ powers[n] @ np.linalg.solve(obs, T_f)
    coefficients = -G_f[0] / markov_u[n - 1]
    return coefficients.reshape(n, n_f).T


def reference_scaling(A, B_u, C):
    """
    ``(N_x, N_u)`` of eqs 40-43: steady state ``x_ss = N_x r``, ``u_ss = N_u r + u_d``.

    Solves ``[[A, B_u], [C, 0]] [N_x; N_u] = [0; 1]`` (with ``B_u u_d + B_f f`` cancelled).
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    M = np.block([[A, np.asarray(B_u, float).reshape(n, 1)],
                  [np.asarray(C, float).reshape(1, n), np.zeros((1, 1))]])
    rhs = np.zeros(n + 1)
    rhs[-1] = 1.0
    solution = np.linalg.solve(M, rhs)
    return solution[:n], float(solution[n])


def butterworth2(omega):
    """Numerator and denominator of a 2nd-order Butterworth low-pass at ``omega`` [rad/s]."""
    return np.array([omega ** 2]), np.array([1.0, math.sqrt(2.0) * omega, omega ** 2])


def feedforward_filter(k1, k2, omega_f):
    """
    ``P_F(s)`` of eq 46: inverse nominal closed loop times a Butterworth (num, den).

    The nominal closed loop from ``r`` to ``theta_M`` is ``k1/(s^2 + k2 s + k1)`` for every
    force variant (eqs 11-12; the DOB's PD is placed the same way).
    """
    num_b, den_b = butterworth2(omega_f)
    num = np.polymul([1.0, k2, k1], num_b) / k1
    return num, den_b


def discretize_filter(num, den, dt, method='foh'):
    """
    Discretize a SISO transfer function into state space ``(A, B, C, D)``.

    ``foh`` (triangle hold) treats the sampled input as piecewise linear, so a smooth input
    is filtered without the half-sample lag that ZOH adds; P_F's high-frequency gain
    (``(omega_f/omega_c)^2``, 400 in the paper's case) would amplify that lag.
    """
    from scipy.signal import tf2ss
    A, B, C, D = tf2ss(num, den)
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), dt, method=method)
    return Ad, Bd, Cd, Dd


class DobDesign:
    """
    A discrete disturbance observer (DOB) on the motor-side nominal model, with a PD.

    Reconstruction of the paper's ref 22 (DOB-based robust force control of an SEA; the
    paper's §5.1 sets its PD by pole placement at ``omega_c`` and its Q-filter at 40 rad/s).
    The nominal model is the motor channel of eq 13 with the measured load angle as a known
    input::

        I_M th_M'' + C_M th_M' + k/N^2 th_M - k/N th_L = u + d

    The disturbance estimate is ``d_hat = Q (P_n^-1 [th_M, th_L] - u)`` with ``Q`` a
    2nd-order Butterworth at ``omega_q`` (relative degree 2, so ``Q P_n^-1`` is proper);
    the velocity is ``s Q th_M``. The law ``u = I_M (k1 (r - th_M) - k2 w_hat) + C_M w_hat +
    k/N^2 th_M - k/N th_L - d_hat`` gives the nominal closed loop ``k1/(s^2 + k2 s + k1)``.

    Realization: one 2-state Q-filter per input (``th_M, th_L, u``), ZOH discretized; all
    outputs are linear in the filter states and this step's inputs (``C_q B_q = 0``).
    """

    state_names = ('q_theta_m', "q_theta_m'", 'q_theta_l', "q_theta_l'", 'q_u', "q_u'")
    estimate_names = ('d_hat', 'omega_m')

    def __init__(self, params, omega_q, dt):
        wq = float(omega_q)
        A_q = np.array([[0.0, 1.0], [-wq ** 2, -math.sqrt(2.0) * wq]])
        B_q = np.array([[0.0], [wq ** 2]])
        C_q = np.array([[1.0, 0.0]])                     # Q(s) = wq^2/(s^2 + sqrt2 wq s + wq^2)
        Phi_q, Gamma_q = zoh(A_q, B_q, dt)
        # Filtered derivatives of an input x through Q (C_q B_q = 0):
        #   Q x = C_q w,  s Q x = C_q A_q w,  s^2 Q x = C_q A_q^2 w + C_q A_q B_q x
        q0, q1 = C_q, C_q @ A_q
        q2, q2x = C_q @ A_q @ A_q, float((C_q @ A_q @ B_q)[0, 0])
        p = params
        # d_hat = I_M s^2Q th_M + C_M sQ th_M + k/N^2 Q th_M - k/N Q th_L - Q u
        Z = np.zeros((1, 2))
        self.E_s = np.vstack([
            np.hstack([p.I_M * q2 + p.C_M * q1 + p.k / p.N ** 2 * q0, -p.k / p.N * q0, -q0]),
            np.hstack([q1, Z, Z]),
        ])
        self.E_g = np.array([[p.I_M * q2x, 0.0, 0.0], [0.0, 0.0, 0.0]])
        self.P_s = np.kron(np.eye(3), Phi_q)
        self.P_g = np.zeros((6, 3))
        self.P_g[0:2, 0] = Gamma_q[:, 0]
        self.P_g[2:4, 1] = Gamma_q[:, 0]
        self.P_u = np.zeros((6, 1))
        self.P_u[4:6, 0] = Gamma_q[:, 0]
        self.omega_q = wq


def design_dob(params, omega_q, dt):
    """Build the :class:`DobDesign` after checking the Q-filter cutoff against the rate."""
    if not (math.isfinite(omega_q) and omega_q > 0):
        raise DesignError(f'Q-filter cutoff must be > 0 rad/s, got {omega_q!r}')
    if omega_q * dt >= math.pi:
        raise DesignError(f'Q-filter cutoff {omega_q} rad/s is beyond the Nyquist frequency '
                          f'{math.pi / dt:.1f} rad/s of the {1 / dt:g} Hz rate')
    return DobDesign(params, omega_q, dt)
