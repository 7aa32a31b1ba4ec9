"""
The physical state every observer estimates, for soft engage and bumpless switching.

Every variant's observer states are, once converged, functions of one physical vector
(:data:`PHYSICAL_NAMES`, SI units, the prediction for the next sample like an ESO's
``x[k|k-1]``)::

    p = [theta_M, theta_L, omega_M, omega_L, f1, f2, f2', f2'']

with the plant of eqs 13-15 (``x = [theta_M, theta_L, omega_M, omega_L]``), ``f1`` constant and
``f2`` a chain ``f2 -> f2' -> f2''`` (the GPIO's model, eq 37). :class:`PhysicalModel` writes
this as ``p' = A_p p + b_p u`` and gives every estimate's meaning as a row on ``p`` (and on the
applied torque ``u``):

* ESO states named by quantity (``theta_m`` ... ``f2''``): unit rows;
* LADRC's ``f`` (eq 6 with ``b = 1/I_M``): ``theta_M'' - b u``, i.e. row 2 of ``A_p``
  (the spring, damping and ``f1``);
* ELADRC's canonical states (eqs 25-26): the load-side derivatives
  ``theta_L^(i) = C_L A_p^i p`` (``i = 0..3``, no ``u`` below the relative degree 4) and its
  ``f = theta_L'''' + a . [theta_L .. theta_L'''] - b u``, in which ``u`` cancels;
* the DOB's ``d_hat = I_M f1`` and its velocity ``omega_M``;
* TDC's acceleration ``theta_M''`` (with ``u``), its backward-difference velocity
  ``omega_M - dt/2 theta_M''`` and ``H = u - Mbar theta_M''``.

:func:`constrained_least_squares` solves for ``p`` from an observer's states (hard rows) and
priors (soft rows: the last measured angles, disturbance derivatives near zero), so a
variant that estimates fewer quantities than ``p`` holds still yields a complete estimate.

:class:`TorqueRamp` is the output scale of a soft engage or a stop (a count of control periods:
the core has no clock).
"""
import math
from typing import Optional

import numpy as np

from .model import canonical_form, state_space
from .params import SeaParameters

__all__ = ['PHYSICAL_NAMES', 'PhysicalModel', 'constrained_least_squares', 'TorqueRamp',
           'ramp_periods', 'PHYSICAL_SCALE']

PHYSICAL_NAMES = ('theta_m', 'theta_l', 'omega_m', 'omega_l', 'f1', 'f2', "f2'", "f2''")
"""The physical vector ``p`` [rad, rad, rad/s, rad/s, rad/s^2, rad/s^2, rad/s^3, rad/s^4]."""

PHYSICAL_SCALE = np.array([1.0, 1.0, 1e2, 1e1, 1e3, 1e3, 1e4, 1e5])
"""Typical magnitudes of ``p`` (Table 1 under a few N m of load), for conditioning only."""

THETA_M, THETA_L, OMEGA_M, OMEGA_L, F1, F2, DF2, DDF2 = range(8)


class PhysicalModel:
    """
    The SEA with its disturbance chains on the physical vector ``p`` (module docstring).

    Parameters
    ----------
    params : SeaParameters
        The controller's model (a variant's estimates mean what its own model says).

    Attributes
    ----------
    A : ndarray (8, 8)
        ``p' = A p + b u``: eqs 13-15 with ``f1' = 0``, ``f2' -> f2'' -> 0``.
    b : ndarray (8,)
        Input column of the motor torque [1/(kg m^2)].

    """

    def __init__(self, params: SeaParameters):
        m = state_space(params)
        A = np.zeros((8, 8))
        A[:4, :4] = m.A
        A[:4, F1:F2 + 1] = m.B_f
        A[F2, DF2] = A[DF2, DDF2] = 1.0
        self.A = A
        self.b = np.zeros(8)
        self.b[:4] = m.B_u[:, 0]
        self.params = params

    def motor_acceleration(self):
        """``(row, u_coefficient)`` of ``theta_M''`` [rad/s^2] (eq 13 with ``f1``)."""
        return self.A[OMEGA_M].copy(), float(self.b[OMEGA_M])

    def load_acceleration(self):
        """Row of ``theta_L''`` [rad/s^2] (eq 13 with ``f2``; ``u`` does not enter)."""
        return self.A[OMEGA_L].copy()

    def load_derivative(self, order: int):
        """
        Row ``C_L A^order`` of ``theta_L^(order)`` [rad/s^order], ``order`` in 0..3.

        The torque enters first in the 4th derivative (relative degree 4, eq 25), so these
        rows have no ``u`` part.
        """
        if not 0 <= order <= 3:
            raise ValueError(f'load derivative order must be 0..3, got {order}')
        row = np.zeros(8)
        row[THETA_L] = 1.0
        for _ in range(order):
            row = row @ self.A
        return row

    def eladrc_disturbance(self):
        """
        Row of ELADRC's total disturbance ``f`` [rad/s^4] (eqs 25-26).

        ``f = theta_L'''' + a0 theta_L + a1 theta_L' + a2 theta_L'' + a3 theta_L''' - b u``.
        ``theta_L''''`` is ``C_L A^4 p + C_L A^3 b u``, and ``C_L A^3 b`` is eq 25's ``b``
        (``k/(N I_L I_M)``), so the torque cancels and ``f`` is a row on ``p`` alone.
        """
        a, _ = canonical_form(self.params)
        row = self.load_derivative(3) @ self.A
        for i in range(4):
            row = row + a[i] * self.load_derivative(i)
        return row


def constrained_least_squares(H, h, R, r, weights, scale=PHYSICAL_SCALE, rcond=1e-10):
    """
    Solve ``min ||diag(weights) (R p - r)||`` subject to ``H p = h`` (in least squares).

    The hard rows (an observer's states) are met exactly where they are consistent; the
    soft rows (priors) decide the directions the hard rows leave free. Both are solved in
    the scaled variable ``p / scale`` with unit-norm hard rows, so the rank decision
    (``rcond``, relative to the largest singular value) does not depend on units.

    Parameters
    ----------
    H : ndarray (m, n)
        Hard rows.
    h : ndarray (m,)
        Their values.
    R : ndarray (q, n)
        Soft rows.
    r : ndarray (q,)
        Their values.
    weights : ndarray (q,)
        ``1/std`` of each soft row, in the row's unit.
    scale : ndarray (n,)
        Typical magnitude of each variable.
    rcond : float
        Relative singular-value cut-off of the hard rows.

    Returns
    -------
    ndarray (n,)
        The solution ``p``.

    """
    H = np.atleast_2d(np.asarray(H, float)) * scale
    h = np.asarray(h, float)
    norms = np.linalg.norm(H, axis=1)
    norms[norms == 0.0] = 1.0
    H, h = H / norms[:, None], h / norms
    R = np.asarray(R, float) * scale * np.asarray(weights, float)[:, None]
    r = np.asarray(r, float) * np.asarray(weights, float)
    U, sv, Vt = np.linalg.svd(H)
    rank = int(np.sum(sv > rcond * (sv[0] if sv.size else 1.0)))
    particular = Vt[:rank].T @ ((U[:, :rank].T @ h) / sv[:rank])
    null = Vt[rank:].T
    if null.shape[1]:
        z = np.linalg.lstsq(R @ null, r - R @ particular, rcond=None)[0]
        particular = particular + null @ z
    return particular * scale


def ramp_periods(ramp_time: float, dt: float) -> int:
    """
    Return the number of control periods of a ramp of ``ramp_time`` [s] at period ``dt`` [s].

    ``round(ramp_time/dt)``; 0 for ``ramp_time = 0`` (an immediate change).

    Raises
    ------
    ValueError
        If ``ramp_time`` is negative or not finite.

    """
    ramp_time = float(ramp_time)
    if not (math.isfinite(ramp_time) and ramp_time >= 0.0):
        raise ValueError(f'ramp time must be finite and >= 0 s, got {ramp_time!r}')
    return int(round(ramp_time / dt))


class TorqueRamp:
    """
    A linear output scale from ``start`` to ``end`` over ``periods`` control periods.

    :meth:`advance` is called once per step and returns the scale for that step: the ``j``-th
    step after :meth:`start` has ``start + (end - start) min(1, j/periods)``, so an engage
    over ``n`` periods commands ``1/n`` of the law's torque first and all of it at step
    ``n``. ``periods = 0`` is the end value at once.
    """

    changes = 0
    """How many ramps were started or copied in this process: a
    :class:`~sea_adrc_ros.core.bank.ControllerBank` looks at its ramps again only when this
    moved or one of them is not idle at scale 1 (the scale changes only in these methods)."""

    def __init__(self):
        self.scale = 1.0
        self._start = self._end = 1.0
        self._periods = 0
        self._step = 0
        self.active = False

    def start(self, start: float, end: float, periods: int):
        """Begin a ramp from scale ``start`` to ``end`` (in [0, 1]) over ``periods`` steps."""
        self._start, self._end = float(start), float(end)
        self._periods, self._step = int(periods), 0
        TorqueRamp.changes += 1
        self.active = self._periods > 0
        self.scale = self._start if self.active else self._end

    def advance(self) -> float:
        """Return this step's scale (and move the ramp on by one period)."""
        if self.active:
            self._step += 1
            fraction = min(1.0, self._step / self._periods)
            self.scale = self._start + (self._end - self._start) * fraction
            if self._step >= self._periods:
                self.active = False
                self.scale = self._end
        return self.scale

    def copy_from(self, other: 'TorqueRamp'):
        """Take over ``other``'s ramp (a swap in the middle of an engage goes on with it)."""
        TorqueRamp.changes += 1
        self.scale, self.active = other.scale, other.active
        self._start, self._end = other._start, other._end
        self._periods, self._step = other._periods, other._step

    @property
    def remaining(self) -> Optional[int]:
        """Return the periods left in the ramp (0 when it is complete)."""
        return max(0, self._periods - self._step) if self.active else 0
