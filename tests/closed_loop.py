"""
Closed loops for the core tests, assembled without the controller's internal matrices.

The plant is written here from eqs 1-2 and discretized with ``scipy.signal.cont2discrete``
(not with :func:`sea_adrc_ros.core.design.zoh`); a controller is a black box whose linear
maps are probed through :meth:`SeaController.step` alone. The loops built here are the
oracles of ``tests/test_core_closed_loop.py``.
"""
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm
from scipy.signal import cont2discrete
from sea_adrc_ros.core.pieces import LinearMaps

SPRING, LOAD_ANGLE, TORQUE, MOTOR_ANGLE = range(4)
"""Rows of :attr:`Loop.C`: spring torque [N m], theta_L [rad], tau_M [N m], theta_M [rad]."""
SETPOINT, LOAD_TORQUE, MOTOR_TORQUE = range(3)
"""Columns of :attr:`Loop.B`: setpoint, external load torque, motor-side torque [N m]."""


def plant_matrices(p):
    """
    Continuous SEA of eqs 1-2, written out here: ``x = [th_M, th_L, w_M, w_L]``.

    Returns ``A`` (4x4) and the input columns ``B`` (4x3) of ``[tau_M, tau_L, tau_1]``
    (motor torque, external load torque, external motor-side torque) [N m].
    """
    A = np.zeros((4, 4))
    A[0, 2] = A[1, 3] = 1.0
    # I_M th_M'' = -C_M w_M - k/N^2 th_M + k/N th_L + tau_M + tau_1
    A[2] = [-p.k / p.N ** 2 / p.I_M, p.k / p.N / p.I_M, -p.C_M / p.I_M, 0.0]
    # I_L th_L'' = -C_L w_L - (K_L + k) th_L + k/N th_M + tau_L
    A[3] = [p.k / p.N / p.I_L, -(p.K_L + p.k) / p.I_L, 0.0, -p.C_L / p.I_L]
    B = np.zeros((4, 3))
    B[2, 0] = B[2, 2] = 1.0 / p.I_M
    B[3, 1] = 1.0 / p.I_L
    return A, B


def discrete_plant(p, dt):
    """Exact ZOH of :func:`plant_matrices` by ``scipy.signal.cont2discrete``: ``(Phi, Gamma)``."""
    A, B = plant_matrices(p)
    Phi, Gamma, *_ = cont2discrete((A, B, np.eye(4), np.zeros((4, 3))), dt, method='zoh')
    return Phi, Gamma


def sine_input_phasor(p, dt, omega, column):
    """
    Exact per-step effect of a continuous input ``exp(j omega t)`` on the sampled plant.

    Over one period from ``t_k`` the input adds ``exp(j omega t_k) g`` to the state, with
    ``g = (j omega I - A)^-1 (exp(j omega dt) I - exp(A dt)) b`` (the integral of
    ``exp(A (dt - s)) b exp(j omega s)``); ``column`` picks ``b`` from :func:`plant_matrices`.
    """
    A, B = plant_matrices(p)
    Phi = expm(A * dt)
    rhs = (np.exp(1j * omega * dt) * np.eye(4) - Phi) @ B[:, column]
    return np.linalg.solve(1j * omega * np.eye(4) - A, rhs)


ControllerMaps = LinearMaps
"""A controller's linear maps, found by probing (the core's container, filled from ``step``).

``u = c_z z + c_g g``; ``xhat = E_z z + E_g g``; ``z+ = A_z z + B_g g + B_u u`` with
``g = [th_M, th_L, setpoint]``.
"""


def probe(controller):
    """Probe ``controller`` (no torque or rate limit) through ``step`` and its ``state``."""
    n = len(controller.state)

    def one(z, g, applied):
        controller.reset()
        controller.state = z
        u = controller.step((g[0], g[1]), g[2], applied=applied)
        return u, controller.state, controller.estimates()

    zero_z, zero_g = np.zeros(n), np.zeros(3)
    u0, z0, e0 = one(zero_z, zero_g, 0.0)
    assert u0 == 0.0 and not z0.any() and not e0.any()
    cols_z = [one(np.eye(n)[i], zero_g, 0.0) for i in range(n)]
    cols_g = [one(zero_z, np.eye(3)[j], 0.0) for j in range(3)]
    _, b_u, _ = one(zero_z, zero_g, 1.0)
    controller.reset()
    return ControllerMaps(
        A_z=np.column_stack([c[1] for c in cols_z]) if n else np.zeros((0, 0)),
        B_g=np.column_stack([c[1] for c in cols_g]),
        B_u=b_u.reshape(n, 1),
        c_z=np.array([c[0] for c in cols_z]),
        c_g=np.array([c[0] for c in cols_g]),
        E_z=np.column_stack([c[2] for c in cols_z]),
        E_g=np.column_stack([c[2] for c in cols_g]))


@dataclass
class Loop:
    """
    A discrete closed loop ``X+ = M X + B w + B_noise n``, ``y = C X + D w + D_noise n``.

    ``X = [plant state; controller state]``, ``w = [setpoint, tau_L, tau_1]`` held over a
    period, ``n`` the measurement noise on ``[th_M, th_L]`` [rad]; the rows of ``y`` are
    named by :data:`SPRING` etc., then the estimates.
    """

    M: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    B_noise: np.ndarray = None
    D_noise: np.ndarray = None

    def spectral_radius(self):
        """Largest eigenvalue modulus of ``M``."""
        return float(np.max(np.abs(np.linalg.eigvals(self.M))))

    def frequency_response(self, z, B=None, D=None):
        """``C (z I - M)^-1 B + D`` at the complex point ``z`` (all outputs x all inputs)."""
        B = self.B if B is None else B
        D = self.D if D is None else D
        return self.C @ np.linalg.solve(z * np.eye(self.M.shape[0]) - self.M, B) + D

    def noise_autocovariance(self, row, lags, std):
        """
        Autocovariance ``E[y_k+l y_k]`` of output ``row`` driven by white measurement noise.

        ``std`` is the noise standard deviation on ``[th_M, th_L]`` [rad]; the stationary
        state covariance comes from the discrete Lyapunov equation
        ``P = M P M' + B_n S B_n'``. Returns the values for ``l = 0 .. lags - 1``.
        """
        from scipy.linalg import matrix_balance, solve_discrete_lyapunov
        S = np.diag(np.square(std))
        # balanced (M_b = T^-1 M T): the loop's states span radians to N m per rad
        M_b, T = matrix_balance(self.M, permute=False)
        B_b = np.linalg.solve(T, self.B_noise)
        P = T @ solve_discrete_lyapunov(M_b, B_b @ S @ B_b.T) @ T.T
        c, d = self.C[row], self.D_noise[row]
        gamma = np.empty(lags)
        gamma[0] = c @ P @ c + d @ S @ d
        v = self.M @ P @ c + self.B_noise @ S @ d        # E[X_k+1 y_k]
        for lag in range(1, lags):
            gamma[lag] = c @ v
            v = self.M @ v
        return gamma

    def dc_gain(self):
        """Steady-state gain from held inputs to outputs (the loop must be stable)."""
        return self.frequency_response(1.0)


def closed_loop(controller, plant_params, dt=None):
    """Close ``controller`` (probed) around the independently discretized true plant."""
    dt = controller.dt if dt is None else dt
    p = plant_params
    maps = probe(controller)
    Phi, Gamma = discrete_plant(p, dt)
    n_x, n_z = 4, maps.A_z.shape[0]
    C_y = np.zeros((3, 4))                     # g = C_y x + e_sp * setpoint
    C_y[0, 0] = C_y[1, 1] = 1.0
    e_sp = np.array([0.0, 0.0, 1.0])
    u_x = maps.c_g @ C_y                       # u = u_x x + c_z z + u_r r
    u_r = float(maps.c_g @ e_sp)
    g_u = Gamma[:, [0]]
    M = np.block([[Phi + g_u @ u_x[None, :], g_u @ maps.c_z[None, :]],
                  [maps.B_g @ C_y + maps.B_u @ u_x[None, :],
                   maps.A_z + maps.B_u @ maps.c_z[None, :]]])
    B = np.zeros((n_x + n_z, 3))
    B[:n_x, SETPOINT] = g_u[:, 0] * u_r
    B[:n_x, LOAD_TORQUE] = Gamma[:, 1]
    B[:n_x, MOTOR_TORQUE] = Gamma[:, 2]
    B[n_x:, SETPOINT] = maps.B_g @ e_sp + maps.B_u[:, 0] * u_r
    n_e = maps.E_z.shape[0]
    C = np.zeros((4 + n_e, n_x + n_z))
    D = np.zeros((4 + n_e, 3))
    C[SPRING, :2] = [p.k / p.N, -p.k]
    C[LOAD_ANGLE, 1] = 1.0
    C[TORQUE, :n_x], C[TORQUE, n_x:], D[TORQUE, SETPOINT] = u_x, maps.c_z, u_r
    C[MOTOR_ANGLE, 0] = 1.0
    C[4:, :n_x] = maps.E_g @ C_y
    C[4:, n_x:] = maps.E_z
    D[4:, SETPOINT] = maps.E_g @ e_sp
    # noise n on the measured angles enters the controller only: g = C_y x + [n; 0]
    c_n = maps.c_g[:2]
    B_noise = np.vstack([g_u @ c_n[None, :], maps.B_g[:, :2] + maps.B_u @ c_n[None, :]])
    D_noise = np.zeros((4 + n_e, 2))
    D_noise[TORQUE] = c_n
    D_noise[4:] = maps.E_g[:, :2]
    return Loop(M, B, C, D, dt, B_noise, D_noise)


def characteristic_ratio(M, expected, points=None):
    """
    Largest ``|det(z I - M) / prod(z - expected) - 1|`` over points ``z`` near ``z = 1``.

    For clustered (repeated) eigenvalues this is well conditioned where comparing the
    eigenvalues one by one is not (an ``n``-fold pole splits by ``eps^(1/n)``): LU gives the
    determinant with a relative error of about ``eps |M| / distance``. The points lie on
    circles of radius 0.004 to 0.6 around 1, where the slow closed-loop poles are, and keep
    at least half their radius away from every expected eigenvalue: a perturbation that only
    reshuffles eigenvalues within a cluster is invisible from far away.
    """
    expected = np.asarray(expected, complex)
    if M.shape[0] != expected.size:
        return np.inf
    if points is None:
        points = [1.0 + r * np.exp(1j * a) for r in (0.004, 0.015, 0.05, 0.2, 0.6)
                  for a in np.linspace(0.0, 2.0 * np.pi, 9)[:-1]
                  if np.min(np.abs(1.0 + r * np.exp(1j * a) - expected)) > 0.5 * r]
    worst = 0.0
    for z in points:
        sign, logdet = np.linalg.slogdet(z * np.eye(M.shape[0]) - M)
        ratio = sign * np.exp(logdet - np.sum(np.log(z - expected)))
        worst = max(worst, abs(ratio - 1.0))
    return worst
