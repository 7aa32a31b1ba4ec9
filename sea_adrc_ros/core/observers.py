"""
Extended state observers (ESOs): one construction for every variant of the paper.

An ESO is built from a plant model ``x' = A x + B v + B_f f``, ``y = C x`` (``v`` the known
inputs: the motor torque, and measured signals used as inputs) and a list of extension
orders, one per disturbance column of ``B_f``: order 1 extends by ``f`` (the classic total
disturbance, eq 6), order 3 by ``f, f', f''`` (the generalized PI observer of eq 37).
The augmented model is (eqs 16, 37)::

    [x' ]   [A  B_d] [x ]   [B]
    [xi'] = [0  B_e] [xi] + [0] v ,   y = [C 0] [x; xi]

with ``B_d`` injecting the first state of each chain where ``B_f`` does, and ``B_e`` the
integrator chains. It is discretized by exact ZOH and the gain is placed so that every
observer pole is at ``exp(-omega_o dt)`` (the image of ``-omega_o``): closed form (Ackermann)
for one output, numerically for two outputs with the channel structure of eqs 22/39.

Two-output structure and Remark 1. With the zero pattern of eq 22 exactly as printed (motor
column on the motor rows, load column on the load rows) no real gain places all poles at
``-omega_o``: the spring couples the channels and the characteristic polynomial becomes
``p_M(s) p_L(s) - c s^m`` with ``c = k^2/(N^2 I_M I_L) > 0`` (see
:func:`printed_pattern_polynomial`). Remark 1 allows the zeros to be replaced by constants:
choosing them equal to the coupling entries of ``A`` (``k/(N I_M)``, ``k/(N I_L)``) makes
``A - L C`` block diagonal, so each channel is placed on its own, exactly; that observer is
the pair of 3rd-order ESOs of Remark 2 (each with the other angle as a measured input).
In discrete time the same pattern (channel gains + coupling constants) is refined numerically.

References
----------
Chen, Hu & Gao (2021), eqs 6-8, 16-22, 26-27, 37-39, Remarks 1-2.
Herbst (2013), "A simulative study on active disturbance rejection control (ADRC) as a
control tool for practitioners", Electronics 2(3): the current-estimator discrete ESO.

"""
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from .design import (check_poles, delta_pole, DesignError, place_observer,
                     place_observer_structured, zoh_delta)

__all__ = ['ExtendedModel', 'extend', 'split_channel', 'DiscreteESO', 'design_continuous',
           'design_eso', 'printed_pattern_polynomial', 'FORMS']

FORMS = ('current', 'predictor')
"""Discrete ESO forms: ``current`` corrects with this step's sample before it is used
(x[k|k], Herbst's discrete LADRC); ``predictor`` uses x[k|k-1]."""


@dataclass
class ExtendedModel:
    """
    Augmented (plant + disturbance chains) continuous model of an ESO.

    Attributes
    ----------
    A : (n, n)  augmented state matrix
    B : (n, m)  known-input matrix (columns named by ``input_names``)
    C : (p, n)  measured outputs (rows named by ``output_names``)
    state_names : tuple of n str
    input_names : tuple of m str
    output_names : tuple of p str
    channels : tuple of n int -- the output channel (row of ``C``) each state belongs to

    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    state_names: tuple
    input_names: tuple
    output_names: tuple
    channels: tuple

    @property
    def n(self):
        return self.A.shape[0]


def extend(A, B, B_f, C, orders: Sequence[int], state_names, input_names, output_names,
           disturbance_names, state_channels=None) -> ExtendedModel:
    """
    Augment a plant model with a chain of ``orders[j]`` states per disturbance ``j``.

    Chain ``j`` holds ``f_j, f_j', ..., f_j^(orders[j]-1)``; its last derivative is the
    unknown ``h`` driving the ESO (eqs 7, 16, 37). ``state_channels`` gives the output
    channel of every plant state (default: all 0); a chain belongs to the channel of the
    state it enters.
    """
    A = np.atleast_2d(np.asarray(A, float))
    n_x = A.shape[0]
    B = np.asarray(B, float).reshape(n_x, -1)
    B_f = np.asarray(B_f, float).reshape(n_x, -1)
    C = np.asarray(C, float).reshape(-1, n_x)
    if len(orders) != B_f.shape[1] or any(int(o) < 1 for o in orders):
        raise ValueError(f'need one extension order >= 1 per disturbance column, got {orders}')
    state_channels = tuple(state_channels or (0,) * n_x)
    n = n_x + int(sum(orders))
    A_e = np.zeros((n, n))
    A_e[:n_x, :n_x] = A
    names = list(state_names)
    channels = list(state_channels)
    row = n_x
    for j, order in enumerate(orders):
        A_e[:n_x, row] = B_f[:, j]                      # B_d: f_j drives the plant
        for i in range(order - 1):
            A_e[row + i, row + i + 1] = 1.0             # B_e: f -> f' -> f'' ...
        entering = int(np.flatnonzero(B_f[:, j])[0])
        for i in range(order):
            names.append(disturbance_names[j] + "'" * i if i < 3 else
                         f'{disturbance_names[j]}^({i})')
            channels.append(state_channels[entering])
        row += order
    B_e = np.zeros((n, B.shape[1]))
    B_e[:n_x] = B
    C_e = np.zeros((C.shape[0], n))
    C_e[:, :n_x] = C
    return ExtendedModel(A_e, B_e, C_e, tuple(names), tuple(input_names), tuple(output_names),
                         tuple(channels))


def _measured_state(model, output):
    row = model.C[output]
    idx = np.flatnonzero(row)
    if idx.size != 1 or row[idx[0]] != 1.0:
        raise DesignError(f'output {model.output_names[output]} must measure one state '
                          f'directly for the channel structure, got C row {row}')
    return int(idx[0])


def split_channel(model: ExtendedModel, output: int) -> ExtendedModel:
    """
    Build the single-output sub-model of one channel, other channels' measured states as inputs.

    This is Remark 2: the coupling through the other measured angle becomes a known input
    (column of ``B``), so each channel has its own observer.
    """
    members = [i for i, c in enumerate(model.channels) if c == output]
    others = [i for i in range(model.n) if i not in members]
    extra_inputs = []
    for j in range(model.C.shape[0]):
        if j == output:
            continue
        m_j = _measured_state(model, j)
        coupling = model.A[np.ix_(members, [m_j])]
        rest = [i for i in others if i != m_j]
        if np.any(model.A[np.ix_(members, rest)]):
            raise DesignError('channels are coupled through unmeasured states; '
                              'they cannot be split')
        if np.any(coupling):
            extra_inputs.append((model.output_names[j], coupling[:, 0]))
    A = model.A[np.ix_(members, members)]
    B = np.column_stack([model.B[members]] + [c for _, c in extra_inputs])
    local_output = _measured_state(model, output)
    C = np.zeros((1, len(members)))
    C[0, members.index(local_output)] = 1.0
    return ExtendedModel(A, B, C, tuple(model.state_names[i] for i in members),
                         model.input_names + tuple(name for name, _ in extra_inputs),
                         (model.output_names[output],), (0,) * len(members))


def _remark1_gain(model, place_channel):
    """Gain with per-channel blocks from ``place_channel`` and coupling-cancelling constants."""
    n, p = model.n, model.C.shape[0]
    L = np.zeros((n, p))
    for j in range(p):
        members = [i for i, c in enumerate(model.channels) if c == j]
        L[members, j] = place_channel(j, members)[:, 0]
        m_j = _measured_state(model, j)
        for i in range(n):
            if model.channels[i] != j:
                L[i, j] = model.A[i, m_j]   # Remark 1: cancel the coupling through y_j
    return L


def design_continuous(model: ExtendedModel, omega_o: float) -> np.ndarray:
    """
    Continuous gain ``L`` with every pole of ``A - L C`` at ``-omega_o`` [rad/s].

    One output: Ackermann. Several: per-channel Ackermann plus Remark 1's coupling
    constants, which make ``A - L C`` block diagonal.
    """
    def place(j, members):
        sub = split_channel(model, j) if model.C.shape[0] > 1 else model
        return place_observer(sub.A, sub.C, [-omega_o] * len(members))

    L = _remark1_gain(model, place)
    check_poles(model.A - L @ model.C, [-omega_o] * model.n, 'continuous ESO')
    return L


def printed_pattern_polynomial(model: ExtendedModel, L):
    """
    Characteristic polynomial of ``A - L C`` with the coupling entries of ``L`` zeroed.

    With eq 22's printed pattern this is ``p_M(s) p_L(s) - c s^m``; it never equals
    ``(s + omega_o)^n`` for real gains because of the ``c`` term.
    """
    L = np.array(L, dtype=float)
    for j in range(model.C.shape[0]):
        for i in range(model.n):
            if model.channels[i] != j:
                L[i, j] = 0.0
    return np.real(np.poly(model.A - L @ model.C))


@dataclass
class DiscreteESO:
    """
    A discrete ESO ready to run, with its linear maps.

    Runtime convention (``s`` the stored observer state, ``y`` measured outputs, ``v`` known
    inputs including the applied motor torque)::

        current:    xhat = s + Lc (y - C s);   s+ = Phi xhat + Gamma v
        predictor:  xhat = s;                  s+ = Phi s + Gamma v + Lp (y - C s)

    ``eig(Phi - Lp C) = exp(-omega_o dt)`` (``Lp = Phi Lc`` in the current form);
    ``Delta = (Phi - I)/dt`` is kept for checks.
    """

    model: ExtendedModel
    dt: float
    omega_o: float
    form: str
    Phi: np.ndarray
    Gamma: np.ndarray
    L_pred: np.ndarray
    L_curr: np.ndarray
    Delta: np.ndarray = field(repr=False, default=None)
    eigenvalues: np.ndarray = field(repr=False, default=None)

    @property
    def n(self):
        return self.model.n

    def estimate_maps(self):
        """``(E_s, E_y)`` with ``xhat = E_s s + E_y y``."""
        C = self.model.C
        if self.form == 'current':
            return np.eye(self.n) - self.L_curr @ C, self.L_curr
        return np.eye(self.n), np.zeros((self.n, C.shape[0]))

    def update_maps(self):
        """``(P_s, P_y, P_v)`` with ``s+ = P_s s + P_y y + P_v v``."""
        C = self.model.C
        if self.form == 'current':
            E_s, E_y = self.estimate_maps()
            return self.Phi @ E_s, self.Phi @ E_y, self.Gamma
        return self.Phi - self.L_pred @ C, self.L_pred, self.Gamma

    # Readable reference steps (the fused controller is tested against these).
    def estimate(self, s, y):
        """State estimate used at this step [SI units of ``state_names``]."""
        if self.form == 'current':
            return s + self.L_curr @ (y - self.model.C @ s)
        return np.array(s, dtype=float)

    def update(self, s, y, v):
        """Next stored state from this step's measurement ``y`` and applied inputs ``v``."""
        if self.form == 'current':
            return self.Phi @ self.estimate(s, y) + self.Gamma @ v
        return self.Phi @ s + self.Gamma @ v + self.L_pred @ (y - self.model.C @ s)


def design_eso(model: ExtendedModel, omega_o: float, dt: float, form: str = 'current'):
    """
    Discretize ``model`` by exact ZOH and place every observer pole at ``exp(-omega_o dt)``.

    Parameters
    ----------
    model : ExtendedModel
        Continuous-time extended model to discretize.
    omega_o : float > 0
        Observer bandwidth [rad/s].
    dt : float > 0
        Sample period [s].
    form : {'current', 'predictor'}
        Current-estimator or predictor ESO (one of ``FORMS``).

    Raises
    ------
    DesignError
        If the bandwidth, rate or form is invalid, or the placement fails its eigenvalue check.

    """
    if form not in FORMS:
        raise DesignError(f'ESO form must be one of {FORMS}, got {form!r}')
    if not (np.isfinite(omega_o) and omega_o > 0):
        raise DesignError(f'observer bandwidth must be > 0 rad/s, got {omega_o!r}')
    if not (np.isfinite(dt) and dt > 0):
        raise DesignError(f'sample period must be > 0 s, got {dt!r}')
    if omega_o * dt >= np.pi:
        raise DesignError(f'observer bandwidth {omega_o} rad/s is beyond the Nyquist '
                          f'frequency {np.pi / dt:.1f} rad/s of the {1 / dt:g} Hz rate')
    # Placement in delta form, Phi = I + dt Delta, for conditioning (see design.zoh_delta).
    Delta, Gamma = zoh_delta(model.A, model.B, dt)
    Phi = np.eye(model.n) + dt * Delta
    d_o = delta_pole(omega_o, dt)  # (exp(-omega_o dt) - 1)/dt
    C = model.C
    if C.shape[0] == 1:
        L_delta = place_observer(Delta, C, [d_o] * model.n)
    else:
        # Initial guess: per-channel placement on the split models, coupling constants from
        # the measured states' columns of Delta (Remark 1, discrete analogue); then the
        # structured numerical solution on the full model.
        L0 = np.zeros((model.n, C.shape[0]))
        for j in range(C.shape[0]):
            members = [i for i, c in enumerate(model.channels) if c == j]
            sub = split_channel(model, j)
            L0[members, j] = place_observer(zoh_delta(sub.A, sub.B, dt)[0], sub.C,
                                            [d_o] * len(members))[:, 0]
            m_j = _measured_state(model, j)
            others = [i for i in range(model.n) if model.channels[i] != j]
            L0[others, j] = Delta[others, m_j]
        # Channel gains and coupling constants are all solved for: the residual coupling
        # through unmeasured states (O(dt)) would otherwise leave a small term like the
        # printed pattern's c s^m, which no channel gain can remove.
        free = np.ones_like(L0, dtype=bool)
        L_delta = place_observer_structured(Delta, C, [d_o] * model.n, free, L0)
    check_poles(Delta - L_delta @ C, [d_o] * model.n,
                f'discrete ESO ({model.n} states, {1 / dt:g} Hz)', dt=dt)
    L_pred = dt * L_delta
    eig = np.linalg.eigvals(Phi - L_pred @ C)
    L_curr = np.linalg.solve(Phi, L_pred)
    return DiscreteESO(model, float(dt), float(omega_o), form, Phi, Gamma, L_pred, L_curr,
                       Delta, eig)
