"""
K controllers stepped as one batched computation (issue 12: many actuators per node).

A :class:`ControllerBank` holds K :class:`~sea_adrc_ros.core.controllers.SeaController` s,
any modes and variants. Their step states are the rows of one array ``X`` (K, N): row k
holds controller k's ``[z, theta_M, theta_L, setpoint, u]`` right-aligned (bound with
:meth:`SeaController.bind_storage`), so the measurements, setpoints and torques of all K
are columns ``N-4 .. N-1`` and each controller's ``z`` ends at column ``N-5``. Its maps are
stacked the same way, zero-padded on the left: ``U`` (K, N), the torque laws
``u = c . [z, g]``, and ``W`` (K, M, N), ``[xhat; z+] = W [z, g, u]``, into the rows of
``O`` (K, M). A step is then a few whole-array operations and two batched products
(``numpy.matmul`` over the K rows), whatever the mix; every controller's own methods
(``engage``, ``disengage``, ``transfer_state_from``, ``estimates``) act on the same numbers.

The padding columns of ``X`` receive part of the previous output on each state update (one
slice copy moves every ``z+`` in place); their columns of ``U`` and ``W`` are zero, so they
never enter a result. Stacked small products cost about ``K M N`` multiply-adds, against
``(K M)(K N)`` for one block-diagonal matrix: 12 mixed controllers are 1.8 us here against
2.5 us, 48 are 7 us against 50 us.

The batched step is :meth:`SeaController.step` for every controller, in the same order of
operations: the law's torque, the engage/stop ramp scale, the torque limit, the rate limit,
exactly 0 when stopped, then the observer update. A controller whose step is not the plain
linear one this period (a torque match pending after a variant swap, a ``torque_excitation``)
makes the bank step every controller on its own. Saturation flags and unsaturated torques
are the bank's arrays (:attr:`saturated`, :attr:`unsaturated_torque`); each controller's
``last_torque`` is its slot of the bank's state, so it is up to date. Swap a controller
through :meth:`replace` (a torque match started on a controller directly is seen only at
the next :meth:`replace`).
"""
import math
from typing import Sequence

import numpy as np

from .controllers import SeaController
from .engage import TorqueRamp

__all__ = ['ControllerBank']


class ControllerBank:
    """
    Step K controllers (any modes and variants) as one batched computation.

    Parameters
    ----------
    controllers : sequence of SeaController
        The actuators' controllers, in actuator order. Their step state moves into the
        bank's vector (they stay usable on their own).

    Attributes
    ----------
    saturated : ndarray of bool, (K,)
        Whether the last step limited each torque.
    unsaturated_torque : ndarray, (K,)
        Each law's torque times its ramp scale, before the limits [N m].

    """

    def __init__(self, controllers: Sequence[SeaController]):
        self.controllers = list(controllers)
        if not self.controllers:
            raise ValueError('a ControllerBank needs at least one controller')
        self.size = len(self.controllers)
        self.saturated = np.zeros(self.size, dtype=bool)
        self._assemble()

    def _assemble(self):
        """Stack the states and maps of the controllers (after any change of them)."""
        cs = self.controllers
        K = self.size
        sizes = [(c.linear.A_z.shape[0], c.linear.E_z.shape[0]) for c in cs]
        N = max(n for n, _ in sizes) + 4
        M = max(n + e for n, e in sizes)
        X, out = np.zeros((K, N)), np.zeros((K, M))
        U, W = np.zeros((K, N)), np.zeros((K, M, N))
        for k, (c, (n, e)) in enumerate(zip(cs, sizes)):
            lin = c.linear
            a, o = N - 4 - n, M - n - e            # where z starts in X, xhat starts in O
            U[k, a:a + n] = lin.c_z
            U[k, a + n:N - 1] = lin.c_g
            W[k, o:o + e, a:a + n] = lin.E_z
            W[k, o:o + e, a + n:N - 1] = lin.E_g
            W[k, o + e:, a:a + n] = lin.A_z
            W[k, o + e:, a + n:N - 1] = lin.B_g
            W[k, o + e:, N - 1] = lin.B_u[:, 0]
            c.bind_storage(X[k, a:], out[k, o:])
        self._X, self._O, self._W, self._U = X, out, W, U
        self._X_col, self._O_col = X[:, :, None], out[:, :, None]   # (K, N, 1), (K, M, 1)
        self._U_row = U[:, None, :]                                 # (K, 1, N)
        self._u = np.zeros((K, 1, 1))
        self.unsaturated_torque = self._u[:, 0, 0]   # a view: the laws' torques x scale
        self._ramps = [c.ramp for c in cs]
        self._scale = np.ones(K)
        self._limit = np.array([c.config.torque_limit for c in cs])
        self._minus_limit = -self._limit
        self._max_change = np.array([c.config.torque_rate_limit * c.dt for c in cs])
        self._rate_limited = bool(np.any(np.isfinite(self._max_change)))
        self._shapes = ((K, 2), (K,))
        self._ones_2k, self._ones_k = np.ones(2 * K), np.ones(K)
        # views made once: building slices and views costs more than the copies here
        n = N - 4
        self._X_meas, self._X_setpoint, self._X_torque = X[:, n:n + 2], X[:, n + 2], X[:, n + 3]
        self._X_z, self._O_z = X[:, :n], out[:, M - n:]
        self._unbatchable = any(not c.batchable for c in cs)
        self._ramps_seen, self._ramps_plain = None, False    # look at the ramps next step

    def replace(self, k: int, controller: SeaController, bumpless: bool = True):
        """
        Put ``controller`` in actuator ``k``'s place (a runtime change of its settings).

        With ``bumpless``, it first takes over the old controller's state
        (:meth:`SeaController.transfer_state_from`). Every other controller keeps its state.
        """
        if bumpless:
            controller.transfer_state_from(self.controllers[k])
        self.controllers[k] = controller
        self._assemble()

    def _shape_error(self, measurements, setpoints):
        return ValueError(f'need measurements ({self.size}, 2) and setpoints ({self.size},), '
                          f'got {np.shape(measurements)} and {np.shape(setpoints)}')

    def step(self, measurements, setpoints) -> np.ndarray:
        """
        One control period of every controller: the K torques to apply now [N m].

        Parameters
        ----------
        measurements : array_like, (K, 2)
            ``(theta_M, theta_L)`` [rad] per actuator, sampled now.
        setpoints : array_like, (K,)
            Each actuator's setpoint (N m in force mode, rad in position mode).

        Returns
        -------
        ndarray, (K,)
            A new array of the torques (:attr:`unsaturated_torque` and :attr:`saturated`
            are the bank's own arrays, overwritten by the next step).

        Raises
        ------
        ValueError
            If a shape is wrong or an input is not finite (nothing is updated then).

        """
        if type(measurements) is not np.ndarray or type(setpoints) is not np.ndarray:
            try:
                measurements = np.asarray(measurements, dtype=float)
                setpoints = np.asarray(setpoints, dtype=float)
            except (TypeError, ValueError):
                raise self._shape_error(measurements, setpoints) from None
        if measurements.shape != self._shapes[0] or setpoints.shape != self._shapes[1]:
            raise self._shape_error(measurements, setpoints)
        # NaN and inf propagate through a dot product with ones (the cheapest reduction
        # here); checked before anything is written
        if not math.isfinite(np.dot(measurements.ravel(), self._ones_2k)
                             + np.dot(setpoints, self._ones_k)):
            raise ValueError('controller input must be finite')
        if self._unbatchable:     # a swap's torque match: every controller's own step, once
            torques = self._step_each(measurements, setpoints)
            self._unbatchable = any(not c.batchable for c in self.controllers)
            return torques
        self._X_meas[...] = measurements
        self._X_setpoint[...] = setpoints
        np.matmul(self._U_row, self._X_col, out=self._u)
        u = self.unsaturated_torque
        scale = None
        if TorqueRamp.changes != self._ramps_seen or not self._ramps_plain:
            scale = self._ramp_scales()
            if scale is not None:
                u *= scale
        limited = np.minimum(np.maximum(u, self._minus_limit), self._limit)
        if self._rate_limited:
            last = self._X_torque                     # the torque applied last period
            limited = np.minimum(np.maximum(limited, last - self._max_change),
                                 last + self._max_change)
        if scale is not None and not scale.all():
            self._stop(scale, limited)
        self._X_torque[...] = limited                 # each controller's last_torque too
        np.matmul(self._W, self._X_col, out=self._O_col)
        np.copyto(self._X_z, self._O_z)               # every z+ into place (see the module)
        np.not_equal(limited, u, out=self.saturated)
        return limited

    def _ramp_scales(self):
        """Return this step's ramp scales and move the ramps on (None: all at 1, idle)."""
        ramps = self._ramps
        self._ramps_seen = TorqueRamp.changes     # no ramp started or copied since
        self._ramps_plain = not any(r.active or r.scale != 1.0 for r in ramps)
        if self._ramps_plain:
            return None
        scale = self._scale
        scale[:] = [r.advance() if r.active else r.scale for r in ramps]
        return scale

    def _stop(self, scale, limited):
        stopped = scale == 0.0
        limited[stopped] = 0.0                       # stopped: exactly zero, whatever limits
        for k in np.flatnonzero(stopped):
            if not self.controllers[k].ramping:
                self.controllers[k].engaged = False

    def _step_each(self, y, r):
        """Step every controller on its own (a torque match after a swap, an excitation)."""
        torque = np.empty(self.size)
        for k, c in enumerate(self.controllers):
            torque[k] = c.step(y[k], r[k])
            self.saturated[k] = c.saturated
            self.unsaturated_torque[k] = c.unsaturated_torque
        return torque

    def estimates(self, k: int) -> np.ndarray:
        """Return actuator ``k``'s estimates of the last step (its controller's names)."""
        return self.controllers[k].estimates()

    @property
    def last_torques(self) -> np.ndarray:
        """Return every controller's last applied torque [N m], in actuator order."""
        return self._X_torque.copy()

    def __len__(self):
        return self.size
