"""
Predict before running: the discrete closed loop of the exact-ZOH plant and a controller.

Every controller here is linear below its limits (:class:`~sea_adrc_ros.core.pieces.
LinearMaps`), and the plant is linear, so plant (exact zero-order hold at the control rate)
plus controller (as designed: same ESO form, same ``P_F``, same ``u_d`` and ``N_x/N_u``,
limits off) is one LTI system ``X+ = M X + B w``, ``X = [x; z]`` (plant state
``[theta_M, theta_L, omega_M, omega_L]``, controller state ``z``). From it, in milliseconds:

- stability and the spectral radius of ``M`` (plant plus controller only: the disturbance
  generators an ESO assumes are not part of the loop, so their modes at ``z = 1`` are not);
- the loop broken at the motor-torque input: gain, phase and delay margins and the peak of the
  sensitivity ``S = 1/(1 + L)``;
- the -3 dB bandwidth from setpoint to the controlled output;
- the rejection of the external load torque, ``|output / tau_L|``, at the scenario's load
  frequency and at DC (a continuous sine input, exact at the sampling instants);
- the stationary RMS of the torque and the output due to white measurement noise (discrete
  Lyapunov equation);
- the connected range of the controller-model/plant ratio of ``I_L`` and ``k`` around 1 for
  which the loop stays stable;
- in force mode, the criteria SEA torque control is judged by: the torque bandwidth with the
  load locked, the impedance ``Z = tau_spring / theta_L`` the load sees (``tau_d = 0``) and its
  passivity.

numpy and scipy only (no python-control, no rclpy, no clock).

References
----------
Chen, Hu & Gao (2021), *On practical solutions of series elastic actuator control in the
context of active disturbance rejection* (the controllers, eqs 1-2, 15).
Calanca, Muradore & Fiorini (2016), *A review of algorithms for compliant control of stiff
and fixed-compliance robots*; arXiv 2201.00583 (a unified comparison of SEA torque
controllers: torque bandwidth, impedance, passivity).

"""
from dataclasses import dataclass
import math
from typing import Optional, Sequence

import numpy as np
from scipy.linalg import expm, matrix_balance, solve_discrete_lyapunov

from .config import ControllerConfig
from .controllers import SeaController
from .design import DesignError
from .model import load_torque_input, state_space
from .params import SeaParameters

__all__ = ['ClosedLoop', 'closed_loop', 'analyze', 'frequency_responses', 'FACTOR_RANGE',
           'SCALAR_KEYS', 'FORCE_KEYS', 'spectral_radius', 'frequency_grid',
           'stable_factor_range', 'stable_factor_ranges', 'factor_radii', 'margins',
           'profile_load_frequency', 'impedance', 'analyze_scenario', 'torque_response',
           'design_or_none', 'locked_load_loop', 'sine_phasor']

FACTOR_RANGE = (1e-2, 1e3)
"""Search range of the controller-model/plant ratios ``stable_I_L_factor``, ``stable_k_factor``."""

SCALAR_KEYS = ('stable', 'spectral_radius', 'gain_margin_db', 'phase_margin_deg',
               'delay_margin_s', 'sensitivity_peak', 'bandwidth_rad_s', 'load_frequency_rad_s',
               'disturbance_gain_at_load_frequency', 'disturbance_gain_dc',
               'disturbance_gain_peak', 'noise_torque_rms', 'noise_output_rms')
"""Keys of :func:`analyze` that every variant has (a number, a bool or None)."""

FORCE_KEYS = ('torque_bandwidth_rad_s', 'passive', 'passivity_violation_band_rad_s',
              'noise_spring_torque_rms')
"""Keys :func:`analyze` adds in force mode."""

# Rows of ClosedLoop.C and columns of ClosedLoop.B
OUTPUT, TORQUE, SPRING = range(3)
SETPOINT, LOAD_TORQUE, NOISE_M, NOISE_L = range(4)


@dataclass
class ClosedLoop:
    """
    A discrete closed loop ``X+ = M X + B w``, ``y = C X + D w`` (period ``dt`` [s]).

    ``w = [setpoint, tau_L, n_M, n_L]``: the setpoint (N m or rad), the external load torque
    [N m] held over the period, the measurement noise on ``theta_M`` and ``theta_L`` [rad].
    The rows of ``y`` are the controlled output (spring torque [N m] or ``theta_L`` [rad]),
    the motor torque [N m] and the spring torque [N m]. The loop broken at the motor-torque
    input is ``L = C_L (z I - M_open)^-1 B_L`` (negative feedback: ``M = M_open - B_L C_L``).

    """

    mode: str
    dt: float
    M: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    M_open: np.ndarray
    B_L: np.ndarray
    C_L: np.ndarray
    A_plant: np.ndarray
    b_load: np.ndarray

    def response(self, omega, rows=None, cols=None):
        """
        Return ``C (z I - M)^-1 B + D`` at ``z = exp(j omega dt)``, shape ``(nf, rows, cols)``.

        The load-torque column is the response to the continuous input ``exp(j omega t)``
        sampled at the instants ``t_k`` (exact: the plant integrates it over each period).
        """
        omega = np.atleast_1d(np.asarray(omega, float))
        rows = list(range(3)) if rows is None else list(rows)
        cols = list(range(4)) if cols is None else list(cols)
        shape = (omega.size, self.B.shape[0], len(cols))
        B = np.array(np.broadcast_to(self.B[:, cols], shape), complex)
        if LOAD_TORQUE in cols:
            B[:, :4, cols.index(LOAD_TORQUE)] = sine_phasor(self.A_plant, self.b_load,
                                                            self.dt, omega)
        return _resolvent(self.M, omega, self.dt, B, self.C[rows]) + self.D[rows][:, cols]

    def loop_gain(self, omega):
        """Return ``L(exp(j omega dt))``, the loop broken at the motor-torque input."""
        omega = np.atleast_1d(np.asarray(omega, float))
        B = np.broadcast_to(self.B_L, (omega.size,) + self.B_L.shape)
        return _resolvent(self.M_open, omega, self.dt, B, self.C_L)[:, 0, 0]


def _resolvent(M, omega, dt, B, C):
    """``C (z I - M)^-1 B`` for every ``z = exp(j omega dt)``; ``B`` is ``(nf, n, m)``."""
    n = M.shape[0]
    z = np.exp(1j * omega * dt)
    A = z[:, None, None] * np.eye(n) - M
    return C @ np.linalg.solve(A, B)


def sine_phasor(A, b, dt, omega):
    """
    Return the per-period effect of ``exp(j omega t)`` through ``x' = A x + b u``, ``(nf, n)``.

    Over ``[t_k, t_k + dt]`` the input adds ``exp(j omega t_k) g`` to the state, with
    ``g = (j omega I - A)^-1 (exp(j omega dt) I - exp(A dt)) b`` (at ``omega = 0`` the ZOH
    column ``int_0^dt exp(A s) ds b``).
    """
    omega = np.atleast_1d(np.asarray(omega, float))
    n = A.shape[0]
    block = np.zeros((n + 1, n + 1))
    block[:n, :n], block[:n, n] = A, b
    E = expm(block * dt)
    Phi, zoh_column = E[:n, :n], E[:n, n]
    out = np.empty((omega.size, n), complex)
    zero = omega == 0.0
    out[zero] = zoh_column
    w = omega[~zero]
    if w.size:
        lhs = 1j * w[:, None, None] * np.eye(n) - A
        rhs = (np.exp(1j * w * dt)[:, None, None] * np.eye(n) - Phi) @ b
        out[~zero] = np.linalg.solve(lhs, rhs[..., None])[..., 0]
    return out


def _zoh(A, B, dt):
    n, m = B.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = A, B
    E = expm(block * dt)
    return E[:n, :n], E[:n, n:]


def closed_loop(controller: SeaController, plant: SeaParameters) -> ClosedLoop:
    """
    Close ``controller`` (limits off) around the exact-ZOH ``plant``.

    Parameters
    ----------
    controller : SeaController
        A designed controller; its :attr:`~SeaController.linear` maps are used, so the loop is
        the one the controller runs (ESO form, ``P_F``, ``u_d``, ``N_x/N_u``).
    plant : SeaParameters
        The true plant (Table 1 by default; differs from the controller's model in a
        mismatch case).

    Returns
    -------
    ClosedLoop

    """
    lin = controller.linear
    m = state_space(plant)
    b_load = load_torque_input(plant)[:, 0]
    Phi, Gamma = _zoh(m.A, np.column_stack([m.B_u[:, 0], b_load]), controller.dt)
    g_u, g_l = Gamma[:, [0]], Gamma[:, [1]]
    n_x, n_z = 4, lin.A_z.shape[0]
    C_y = np.zeros((2, n_x))
    C_y[0, 0] = C_y[1, 1] = 1.0
    c_y, c_r = lin.c_g[:2], float(lin.c_g[2])          # u = c_z z + c_y (C_y x + n) + c_r r
    B_gy, b_gr = lin.B_g[:, :2], lin.B_g[:, 2]
    u_x = c_y @ C_y
    # open loop at the torque input v: x+ = Phi x + g_u v, z+ = A_z z + B_gy C_y x + B_u v
    M_open = np.block([[Phi, np.zeros((n_x, n_z))], [B_gy @ C_y, lin.A_z]])
    B_L = np.vstack([g_u, lin.B_u])
    C_L = -np.concatenate([u_x, lin.c_z])[None, :]         # L = -u / v
    M = M_open - B_L @ C_L
    B = np.zeros((n_x + n_z, 4))
    B[:n_x, SETPOINT] = g_u[:, 0] * c_r
    B[n_x:, SETPOINT] = b_gr + lin.B_u[:, 0] * c_r
    B[:n_x, LOAD_TORQUE] = g_l[:, 0]
    B[:, NOISE_M:] = np.vstack([g_u @ c_y[None, :], B_gy + lin.B_u @ c_y[None, :]])
    C = np.zeros((3, n_x + n_z))
    D = np.zeros((3, 4))
    spring = np.array([plant.k / plant.N, -plant.k, 0.0, 0.0])
    C[OUTPUT, :n_x] = spring if controller.config.mode == 'force' else [0.0, 1.0, 0.0, 0.0]
    C[TORQUE] = -C_L[0]
    D[TORQUE, SETPOINT] = c_r
    D[TORQUE, NOISE_M:] = c_y
    C[SPRING, :n_x] = spring
    return ClosedLoop(controller.config.mode, controller.dt, M, B, C, D, M_open, B_L, C_L,
                      m.A, b_load)


def locked_load_loop(controller: SeaController, plant: SeaParameters):
    """
    Return ``(M, B, C, D, A, b)``: the force loop with ``theta_L`` imposed by the load.

    Motor state ``[theta_M, omega_M]`` (eq 1 with ``theta_L`` an input); ``w = [tau_d,
    theta_L]``, ``y = [tau_spring]``. ``theta_L`` reaches the motor through the spring (the
    sine phasor of ``A``, ``b``) and the controller through its measurement.
    """
    lin = controller.linear
    p = plant
    A = np.array([[0.0, 1.0], [-p.k / p.N ** 2 / p.I_M, -p.C_M / p.I_M]])
    B_c = np.array([[0.0, 0.0, 0.0], [1.0 / p.I_M, p.k / p.N / p.I_M, 0.0]])
    Phi, Gamma = _zoh(A, B_c[:, :2], controller.dt)
    g_u = Gamma[:, [0]]
    n_z = lin.A_z.shape[0]
    c_m, c_l, c_r = (float(v) for v in lin.c_g)
    Cm = np.array([[1.0, 0.0]])
    u_x = c_m * Cm
    M = np.block([[Phi + g_u @ u_x, g_u @ lin.c_z[None, :]],
                  [lin.B_g[:, [0]] @ Cm + lin.B_u @ u_x, lin.A_z + lin.B_u @ lin.c_z[None, :]]])
    B = np.zeros((2 + n_z, 2))
    B[:2, 0] = g_u[:, 0] * c_r
    B[2:, 0] = lin.B_g[:, 2] + lin.B_u[:, 0] * c_r
    B[:2, 1] = g_u[:, 0] * c_l                       # theta_L seen by the controller
    B[2:, 1] = lin.B_g[:, 1] + lin.B_u[:, 0] * c_l
    C = np.zeros((1, 2 + n_z))
    C[0, 0] = p.k / p.N
    D = np.array([[0.0, -p.k]])
    return M, B, C, D, A, B_c[:, 1]


def spectral_radius(M) -> float:
    """Return the largest eigenvalue modulus of ``M``."""
    if not np.all(np.isfinite(M)):
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(M))))


def frequency_grid(dt, points=300, lowest=1e-2):
    """Return ``points`` log-spaced frequencies [rad/s] from ``lowest`` to just below Nyquist."""
    return np.logspace(math.log10(lowest), math.log10(math.pi / dt * 0.999), points)


def _root(f, lo, hi, rounds=2, points=16):
    """
    Return the root of ``f`` (vectorised over frequency) in ``[lo, hi]`` where it changes sign.

    Nested log grids of ``points`` inside the bracket (one batched call each), then linear
    interpolation: after two rounds the bracket is ``(hi/lo)^(1/17^2)`` (1.5e-4 relative on
    the default grid), and the interpolation within it is good to about 1e-8.
    """
    f_lo = f(np.array([lo]))[0]
    for _ in range(rounds):
        grid = np.concatenate([[lo], np.geomspace(lo, hi, points + 2)[1:-1], [hi]])
        values = f(grid)
        values[0] = f_lo
        change = np.flatnonzero(np.sign(values[:-1]) * np.sign(values[1:]) <= 0)
        i = int(change[0]) if change.size else len(grid) - 2
        lo, hi, f_lo, f_hi = grid[i], grid[i + 1], values[i], values[i + 1]
    if f_hi == f_lo:
        return float(lo)
    return float(lo + (hi - lo) * f_lo / (f_lo - f_hi))


def _crossings(f, grid, values):
    """
    Return the roots of ``f`` where ``values = f(grid)`` changes sign (refined), in order.

    Crossings are sign changes between consecutive non-zero values: between neighbours the
    root is refined, across exact zeros at grid points (``-, 0, +`` or ``-, 0, 0, +``) it is
    the middle zero (the first of an even run). Zeros that the values on both sides do not
    change sign across are a touch, not a crossing.
    """
    sign = np.sign(values)
    nonzero = np.flatnonzero(sign)
    change = np.flatnonzero(sign[nonzero[:-1]] * sign[nonzero[1:]] < 0)
    return [_root(f, grid[i], grid[j]) if j == i + 1 else float(grid[(i + j) // 2])
            for i, j in zip(nonzero[change], nonzero[change + 1])]


def _peak(f, grid, values) -> float:
    """
    Return ``max f`` over ``[grid[0], grid[-1]]``: the grid's maxima refined between neighbours.

    A narrow resonance can fall between grid points; each local maximum of ``values`` is
    refined on nested log grids around it (``f`` vectorised over frequency).
    """
    best = float(np.max(values))
    interior = np.flatnonzero((values[1:-1] >= values[:-2]) & (values[1:-1] >= values[2:])) + 1
    for i in interior:
        lo, hi = grid[i - 1], grid[i + 1]
        for _ in range(3):
            fine = np.geomspace(lo, hi, 33)
            y = f(fine)
            j = int(np.argmax(y))
            best = max(best, float(y[j]))
            lo, hi = fine[max(j - 1, 0)], fine[min(j + 1, fine.size - 1)]
    return best


def margins(loop: ClosedLoop, grid=None) -> dict:
    """
    Return the loop's margins, broken at the motor-torque input (negative feedback).

    Conventions of python-control's ``stability_margins``: the gain margin is ``1/|L|`` at the
    phase crossover (``L`` real and negative) whose margin is closest to 1 (0 dB), the phase
    margin the smallest ``|angle(L) + 180 deg|`` at a gain crossover (``|L| = 1``); the delay
    margin is the smallest extra delay that turns a gain crossover onto -1,
    ``min (PM_i mod 360 deg) / omega_i`` [s] (``PM_i / omega_i`` where ``0 < PM_i < 180``).
    ``None`` where there is no crossover; the sensitivity peak
    ``Ms = max |1 / (1 + L)|`` up to Nyquist (the grid's maxima refined).

    Returns
    -------
    dict
        ``gain_margin_db``, ``phase_margin_deg``, ``delay_margin_s``, ``sensitivity_peak``,
        ``gain_crossover_rad_s``, ``phase_crossover_rad_s``.

    """
    grid = frequency_grid(loop.dt) if grid is None else grid
    L = loop.loop_gain(grid)

    def magnitude_minus_one(w):
        return np.abs(loop.loop_gain(w)) - 1.0

    def imaginary(w):
        return loop.loop_gain(w).imag

    out = {'sensitivity_peak': _peak(lambda w: 1.0 / np.abs(1.0 + loop.loop_gain(w)),
                                     grid, 1.0 / np.abs(1.0 + L))}
    phase_cross = [w for w in _crossings(imaginary, grid, L.imag)
                   if loop.loop_gain([w])[0].real < 0]
    gain_margins = [1.0 / abs(loop.loop_gain([w])[0]) for w in phase_cross]
    if gain_margins:
        i = int(np.argmin(np.abs(np.log(gain_margins))))
        out['gain_margin_db'] = 20.0 * math.log10(gain_margins[i])
        out['phase_crossover_rad_s'] = phase_cross[i]
    else:
        out['gain_margin_db'] = out['phase_crossover_rad_s'] = None
    gain_cross = _crossings(magnitude_minus_one, grid, np.abs(L) - 1.0)
    if gain_cross:
        pms = [float(np.remainder(np.angle(loop.loop_gain([w])[0], deg=True), 360.0) - 180.0)
               for w in gain_cross]
        i = int(np.argmin(np.abs(pms)))
        out['phase_margin_deg'] = pms[i]
        out['gain_crossover_rad_s'] = gain_cross[i]
        # a delay tau turns L by -omega tau: the crossover at angle 180 deg + PM reaches
        # -1 after PM mod 360 deg of lag
        out['delay_margin_s'] = min(math.radians(pm % 360.0) / w
                                    for pm, w in zip(pms, gain_cross))
    else:
        out['phase_margin_deg'] = out['gain_crossover_rad_s'] = out['delay_margin_s'] = None
    return out


def _bandwidth(response, grid):
    """First frequency [rad/s] where ``|response(w)|`` falls below ``|response(0)|/sqrt 2``."""
    level = abs(response(np.array([0.0]))[0]) / math.sqrt(2.0)
    values = np.abs(response(grid)) - level
    below = np.flatnonzero(values < 0)
    if level == 0.0 or below.size == 0:
        return None
    i = int(below[0])
    if i == 0:
        return float(grid[0])
    return _root(lambda w: np.abs(response(w)) - level, grid[i - 1], grid[i])


def _stationary_rms(M, B_n, C, D_n, std):
    """Stationary RMS of each row of ``C X + D_n n``, ``X+ = M X + B_n n``, ``n ~ N(0, std^2)``."""
    S = np.diag(np.square(std))
    if not np.any(S):
        return np.zeros(C.shape[0])
    # balanced (M_b = T^-1 M T): the loop's states span radians to N m per rad
    M_b, T = matrix_balance(M, permute=False)
    B_b = np.linalg.solve(T, B_n)
    P = T @ solve_discrete_lyapunov(M_b, B_b @ S @ B_b.T) @ T.T
    var = np.einsum('ij,jk,ik->i', C, P, C) + np.einsum('ij,jk,ik->i', D_n, S, D_n)
    return np.sqrt(np.maximum(var, 0.0))


def _zoh_stack(A, b, dt):
    """
    Return the exact ZOH ``(Phi, Gamma)`` of a stack of ``x' = A x + b u`` (``A``: (n, 4, 4)).

    From ``A = V diag(lambda) V^-1``: ``Phi = V exp(lambda dt) V^-1``,
    ``Gamma = V diag((exp(lambda dt) - 1)/lambda) V^-1 b`` (``dt`` where ``lambda dt`` is
    tiny), for the whole stack in one LAPACK call; a matrix whose ``V`` is badly conditioned
    (a nearly defective plant) takes :func:`_zoh` instead.
    """
    values, V = np.linalg.eig(A)
    x = values * dt
    small = np.abs(x) < 1e-8
    ratio = np.where(small, dt * (1.0 + x / 2.0),
                     np.expm1(np.where(small, 1.0, x)) / np.where(small, 1.0, values))
    V_inv = np.linalg.inv(V)
    Phi = ((V * np.exp(x)[:, None, :]) @ V_inv).real
    Gamma = np.einsum('nij,nj->ni', V * ratio[:, None, :], V_inv @ b).real
    for i in np.flatnonzero(np.linalg.cond(V) > 1e6):
        Phi[i], Gamma[i] = _zoh(A[i], b[:, None], dt)[0], _zoh(A[i], b[:, None], dt)[1][:, 0]
    return Phi, Gamma


def _plant_stack(plant: SeaParameters, name: str, values):
    """Return ``A`` (n, 4, 4) of ``plant`` with ``name`` (``I_L`` or ``k``) set to ``values``."""
    p = plant
    A = np.repeat(state_space(p).A[None], len(values), axis=0)
    if name == 'I_L':
        A[:, 3, :] = state_space(p).A[3] * (p.I_L / values)[:, None]
    elif name == 'k':
        A[:, 2, 0] = -values / p.N ** 2 / p.I_M
        A[:, 2, 1] = values / p.N / p.I_M
        A[:, 3, 0] = values / p.N / p.I_L
        A[:, 3, 1] = -(p.K_L + values) / p.I_L
    else:
        raise ValueError(f'robustness factor of {name!r}: I_L or k')
    return A


def factor_radii(controller: SeaController, plant: SeaParameters, name, factors):
    """
    Return the loop's spectral radius for each factor, ``plant.<name> = model.<name>/factor``.

    ``name`` is ``'I_L'``, ``'k'`` or one of them per factor. The controller is kept; only the
    plant blocks of ``M`` change, so the whole set is one stack of ZOHs and one stacked
    eigenvalue call.
    """
    factors = np.asarray(factors, float)
    names = np.broadcast_to(np.asarray(name), factors.shape)
    lin = controller.linear
    A = np.empty((factors.size, 4, 4))
    for each in set(names.tolist()):
        rows = names == each
        A[rows] = _plant_stack(plant, each,
                               getattr(controller.config.model, each) / factors[rows])
    b_u = state_space(plant).B_u[:, 0]
    Phi, g_u = _zoh_stack(A, b_u, controller.dt)
    n_z = lin.A_z.shape[0]
    M = np.zeros((len(factors), 4 + n_z, 4 + n_z))
    u_x = np.zeros(4)
    u_x[:2] = lin.c_g[:2]
    M[:, :4, :4] = Phi + g_u[:, :, None] * u_x[None, None, :]
    M[:, :4, 4:] = g_u[:, :, None] * lin.c_z[None, None, :]
    M[:, 4:, :2] = lin.B_g[:, :2] + lin.B_u @ lin.c_g[None, :2]
    M[:, 4:, 4:] = lin.A_z + lin.B_u @ lin.c_z[None, :]
    bad = ~np.all(np.isfinite(M), axis=(1, 2))
    M[bad] = 0.0
    radii = np.max(np.abs(np.linalg.eigvals(M)), axis=1)
    radii[bad] = np.inf
    return radii


def stable_factor_ranges(controller: SeaController, plant: SeaParameters,
                         names=('I_L', 'k'), search=FACTOR_RANGE, steps_per_decade=8,
                         rtol=1e-3) -> dict:
    """
    Return ``{name: [lo, hi]}``: the connected range of ``model.<name>/plant.<name>`` around 1.

    The controller is kept as designed (with its model) and the true plant's ``name``
    (``I_L`` or ``k``) is ``model.<name> / factor``. The factor is scanned outward from 1 on
    a log grid, then each boundary is refined (Illinois regula falsi on ``log factor`` and
    ``radius - 1``, every boundary in one stacked call per iteration) until its bracket is
    within ``rtol``; the last stable factor is reported. A side without a boundary reports
    the search limit; ``[None, None]`` if the loop is unstable at factor 1.

    Parameters
    ----------
    controller : SeaController
        The designed controller, kept fixed.
    plant : SeaParameters
        The plant's other parameters.
    names : sequence of {'I_L', 'k'}
        The parameters.
    search : (float, float)
        Search range of the factor.
    steps_per_decade : int
        Scan density (an unstable island narrower than a step is missed).
    rtol : float
        Relative precision of each boundary.

    """
    sides = []
    for limit in search:
        n = max(1, int(math.ceil(abs(math.log10(limit)) * steps_per_decade)))
        sides.append(np.geomspace(1.0, limit, n + 1))
    scan = np.concatenate(sides)
    radii = factor_radii(controller, plant, np.repeat(names, scan.size),
                         np.tile(scan, len(names))).reshape(len(names), scan.size)
    out, brackets = {}, []        # bracket: [name, side, log stable, log unstable, r-1 both]
    for k, name in enumerate(names):
        if not radii[k, 0] < 1.0:
            out[name] = [None, None]
            continue
        out[name] = [None, None]
        offset = 0
        for side_index, side in enumerate(sides):
            r = radii[k, offset:offset + side.size]
            offset += side.size
            unstable = np.flatnonzero(~(r < 1.0))
            if unstable.size == 0:
                out[name][side_index] = float(side[-1])
                continue
            j = int(unstable[0])
            brackets.append([name, side_index, math.log(side[j - 1]), math.log(side[j]),
                             r[j - 1] - 1.0, min(r[j] - 1.0, 1.0), 0])
    for _ in range(60):
        active = [b for b in brackets if abs(b[3] - b[2]) > rtol]
        if not active:
            break
        trial = []
        for b in active:
            _, _, a, c, fa, fc, _ = b
            x = c - fc * (c - a) / (fc - fa) if fc != fa else 0.5 * (a + c)
            # keep the trial inside, away from the ends (bisection if regula falsi stalls)
            width = c - a
            lo, hi = min(a, c) + 0.01 * abs(width), max(a, c) - 0.01 * abs(width)
            trial.append(min(max(x, lo), hi))
        r = factor_radii(controller, plant, [b[0] for b in active], np.exp(trial)) - 1.0
        for b, x, fx in zip(active, trial, r):
            fx = min(fx, 1.0)
            if fx < 0.0:                    # stable: the stable end moves
                b[2], b[4] = x, fx
                b[5] = b[5] / 2.0 if b[6] == -1 else b[5]
                b[6] = -1
            else:
                b[3], b[5] = x, fx
                b[4] = b[4] / 2.0 if b[6] == 1 else b[4]
                b[6] = 1
    for name, side_index, a, _, _, _, _ in brackets:
        out[name][side_index] = float(math.exp(a))
    return out


def stable_factor_range(controller: SeaController, plant: SeaParameters, name: str,
                        **options):
    """Return ``[lo, hi]`` of one parameter (see :func:`stable_factor_ranges`)."""
    return stable_factor_ranges(controller, plant, (name,), **options)[name]


def profile_load_frequency(load_torque_spec) -> float:
    """Return the first sine frequency [rad/s] of a load-torque profile (0 without a sine)."""
    if load_torque_spec is None:
        return 0.0
    from .profiles import profile_from_spec
    sines = profile_from_spec(load_torque_spec).sines()
    return float(sines[0].frequency) if sines else 0.0


def _bands(grid, violated):
    """Contiguous ``[lo, hi]`` frequency bands [rad/s] where ``violated`` is True."""
    bands, start = [], None
    for i, bad in enumerate(violated):
        if bad and start is None:
            start = i
        if start is not None and (not bad or i == len(violated) - 1):
            end = i if bad else i - 1
            bands.append([float(grid[start]), float(grid[end])])
            start = None
    return bands


def impedance(controller: SeaController, plant: SeaParameters, omega, locked=None):
    """
    Return ``Z(j omega) = tau_spring / theta_L`` [N m/rad] with ``tau_d = 0`` (force mode).

    The load imposes ``theta_L(t) = exp(j omega t)``; sampled at the instants (exact).
    ``locked`` is :func:`locked_load_loop`'s result, if already formed.
    """
    M, B, C, D, A, b = locked or locked_load_loop(controller, plant)
    omega = np.atleast_1d(np.asarray(omega, float))
    Bw = np.broadcast_to(B, (omega.size,) + B.shape).astype(complex)[:, :, [1]].copy()
    Bw[:, :2, 0] += sine_phasor(A, b, controller.dt, omega)
    return (_resolvent(M, omega, controller.dt, Bw, C) + D[:, [1]])[:, 0, 0]


def torque_response(controller: SeaController, plant: SeaParameters, omega, locked=None):
    """Return ``tau_spring / tau_d`` with the load locked (``theta_L = 0``), complex."""
    M, B, C, D, _, _ = locked or locked_load_loop(controller, plant)
    omega = np.atleast_1d(np.asarray(omega, float))
    Bw = np.broadcast_to(B[:, [0]], (omega.size, B.shape[0], 1))
    return (_resolvent(M, omega, controller.dt, Bw, C) + D[:, [0]])[:, 0, 0]


def analyze(config: ControllerConfig, plant: Optional[SeaParameters] = None,
            noise_std_deg: Sequence[float] = (0.0, 0.0), load_frequency: float = 0.0,
            robustness: bool = True, grid=None, controller: SeaController = None) -> dict:
    """
    Analyse one controller configuration in closed loop with ``plant`` (no simulation).

    Parameters
    ----------
    config : ControllerConfig
        The controller (designed here unless ``controller`` is given).
    plant : SeaParameters, optional
        The true plant (default: the controller's model).
    noise_std_deg : (float, float)
        Measurement noise std on ``[theta_M, theta_L]`` [deg], white, one value per sample.
    load_frequency : float
        Frequency [rad/s] of the load torque the rejection is judged at (0: DC only).
    robustness : bool
        Search the stable ``I_L`` and ``k`` factor ranges (most of the time of an analysis).
    grid : array, optional
        Frequencies [rad/s] for the peaks and crossings (:func:`frequency_grid` by default).
    controller : SeaController, optional
        An already designed controller of ``config``.

    Returns
    -------
    dict
        :data:`SCALAR_KEYS`, ``stable_I_L_factor`` and ``stable_k_factor`` (``[lo, hi]``;
        with ``robustness``), the crossover frequencies, and in force mode
        :data:`FORCE_KEYS`. ``None`` marks a quantity that does not exist (no crossover, a
        bandwidth beyond Nyquist, an unstable loop's noise RMS).

    Raises
    ------
    DesignError
        If the configuration cannot be designed.

    """
    controller = controller or SeaController(config)
    plant = plant or config.model
    loop = closed_loop(controller, plant)
    grid = frequency_grid(loop.dt) if grid is None else np.asarray(grid, float)
    radius = spectral_radius(loop.M)
    stable = bool(radius < 1.0)
    out = {'stable': stable, 'spectral_radius': radius}
    out.update(margins(loop, grid))
    std = np.deg2rad(np.asarray(noise_std_deg, float))
    out['load_frequency_rad_s'] = float(load_frequency)
    if stable:
        out['bandwidth_rad_s'] = _bandwidth(
            lambda w: loop.response(w, [OUTPUT], [SETPOINT])[:, 0, 0], grid)
        gains = np.abs(loop.response(np.concatenate([[0.0, load_frequency], grid]),
                                     [OUTPUT], [LOAD_TORQUE])[:, 0, 0])
        out['disturbance_gain_dc'] = float(gains[0])
        out['disturbance_gain_at_load_frequency'] = float(gains[1])
        out['disturbance_gain_peak'] = float(np.max(gains))
        rms = _stationary_rms(loop.M, loop.B[:, NOISE_M:], loop.C, loop.D[:, NOISE_M:], std)
        out['noise_torque_rms'] = float(rms[TORQUE])
        out['noise_output_rms'] = float(rms[OUTPUT])
    else:
        for key in ('bandwidth_rad_s', 'disturbance_gain_dc',
                    'disturbance_gain_at_load_frequency', 'disturbance_gain_peak',
                    'noise_torque_rms', 'noise_output_rms'):
            out[key] = None
    if robustness:
        ranges = stable_factor_ranges(controller, plant)
        out['stable_I_L_factor'], out['stable_k_factor'] = ranges['I_L'], ranges['k']
    if config.mode == 'force':
        out.update(_force_criteria(controller, plant, loop, grid, stable, rms if stable
                                   else None))
    return out


def _force_criteria(controller, plant, loop, grid, stable, rms):
    """Torque bandwidth (load locked), passivity of ``Z``, spring-torque noise (force mode)."""
    locked = locked_load_loop(controller, plant)
    out = {'noise_spring_torque_rms': None if rms is None else float(rms[SPRING])}
    if spectral_radius(locked[0]) < 1.0:
        out['torque_bandwidth_rad_s'] = _bandwidth(
            lambda w: torque_response(controller, plant, w, locked), grid)
        # passive (torque vs velocity): Re[-Z / (j w)] >= 0, i.e. Im Z(j w) <= 0
        Z = impedance(controller, plant, grid, locked)
        violated = Z.imag > 1e-9 * np.maximum(np.abs(Z), 1e-12)
        out['passive'] = bool(not violated.any())
        out['passivity_violation_band_rad_s'] = _bands(grid, violated)
    else:
        out['torque_bandwidth_rad_s'] = out['passive'] = None
        out['passivity_violation_band_rad_s'] = None
    return out


def frequency_responses(config: ControllerConfig, plant: Optional[SeaParameters] = None,
                        grid=None, controller: SeaController = None) -> dict:
    """
    Return the curves a Bode figure shows, each a complex array over ``omega`` [rad/s].

    ``loop_gain`` (L, broken at the motor torque), ``sensitivity`` (S = 1/(1 + L)),
    ``complementary`` (T = L/(1 + L)), ``noise_to_torque_m``/``_l`` (motor torque per rad of
    noise on each angle), ``setpoint_to_output``, ``load_to_output``; in force mode also
    ``impedance`` (Z = tau_spring/theta_L, tau_d = 0) and ``torque_locked`` (tau_spring/tau_d
    with the load locked).
    """
    controller = controller or SeaController(config)
    plant = plant or config.model
    loop = closed_loop(controller, plant)
    omega = frequency_grid(loop.dt) if grid is None else np.asarray(grid, float)
    L = loop.loop_gain(omega)
    H = loop.response(omega)
    out = {'omega': omega, 'loop_gain': L, 'sensitivity': 1.0 / (1.0 + L),
           'complementary': L / (1.0 + L), 'noise_to_torque_m': H[:, TORQUE, NOISE_M],
           'noise_to_torque_l': H[:, TORQUE, NOISE_L],
           'setpoint_to_output': H[:, OUTPUT, SETPOINT],
           'load_to_output': H[:, OUTPUT, LOAD_TORQUE]}
    if config.mode == 'force':
        out['impedance'] = impedance(controller, plant, omega)
        out['torque_locked'] = torque_response(controller, plant, omega)
    return out


def design_or_none(config: ControllerConfig):
    """Return the designed controller, or the :class:`DesignError` message if it fails."""
    try:
        return SeaController(config), None
    except DesignError as error:
        return None, str(error)


def analyze_scenario(scenario, variants=None, robustness=True) -> dict:
    """
    Return ``{variant: analyze(...)}`` for a scenario's controllers (or ``variants``).

    The plant, measurement noise and load frequency are the scenario's; a configuration that
    cannot be designed gives ``{'design_error': message}``.
    """
    frequency = profile_load_frequency(scenario.load_torque)
    out = {}
    for variant in variants or scenario.controllers:
        config = scenario.controller_config(variant)
        controller, error = design_or_none(config)
        if controller is None:
            out[variant] = {'design_error': error}
            continue
        out[variant] = analyze(config, scenario.plant, scenario.noise_std_deg, frequency,
                               robustness=robustness, controller=controller)
    return out
