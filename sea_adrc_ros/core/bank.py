"""
K controllers stepped as one batched computation (issue 12: many actuators per node).

A :class:`ControllerBank` holds K :class:`~sea_adrc_ros.core.controllers.SeaController` s,
any modes and variants. Their step states are concatenated into one vector ``x`` (each
controller's ``[z, theta_M, theta_L, setpoint, u]`` is a slice of it, bound with
:meth:`SeaController.bind_storage`), and their maps into two block-diagonal matrices: ``U``
(K rows, the torque laws ``u = c . [z, g]``) and ``W`` (``[xhat; z+] = W [z, g, u]``). A step
is then two matrix-vector products for all K, whatever the mix, and every controller's own
methods (``engage``, ``disengage``, ``transfer_state_from``, ``estimates``) still act on the
same numbers.

The batched step is :meth:`SeaController.step` for every controller, in the same order of
operations: the law's torque, the engage/stop ramp scale, the torque limit, the rate limit,
exactly 0 when stopped, then the observer update. A controller whose step is not the plain
linear one this period (a torque match pending after a variant swap) is stepped on its own.
Saturation flags and unsaturated torques are the bank's arrays (:attr:`saturated`,
:attr:`unsaturated_torque`); each controller's ``last_torque`` is its slot of the bank's
state, so it is up to date. A controller's torque match after a variant swap makes it not
:attr:`~SeaController.batchable`; swap through :meth:`replace`.

Dense block-diagonal products suit the robots this is for (K up to a few dozen: 48 mixed
controllers make a 672 x 528 ``W``); a sparse or grouped product would pay more per call.
"""
from typing import Sequence

import numpy as np

from .controllers import SeaController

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
        self.unsaturated_torque = np.zeros(self.size)
        self._assemble()

    def _assemble(self):
        """Concatenate the states and build the block-diagonal maps (after any change)."""
        cs = self.controllers
        sizes = [(c.linear.A_z.shape[0], c.linear.E_z.shape[0]) for c in cs]
        x_len = sum(n + 4 for n, _ in sizes)
        out_len = sum(n + e for n, e in sizes)
        x, out = np.zeros(x_len), np.zeros(out_len)
        U = np.zeros((self.size, x_len))
        W = np.zeros((out_len, x_len))
        theta_m, theta_l, setpoint, torque, z_at, next_at = [], [], [], [], [], []
        a = o = 0
        for k, (c, (n, e)) in enumerate(zip(cs, sizes)):
            lin = c.linear
            U[k, a:a + n] = lin.c_z
            U[k, a + n:a + n + 3] = lin.c_g
            W[o:o + e, a:a + n] = lin.E_z
            W[o:o + e, a + n:a + n + 3] = lin.E_g
            W[o + e:o + e + n, a:a + n] = lin.A_z
            W[o + e:o + e + n, a + n:a + n + 3] = lin.B_g
            W[o + e:o + e + n, a + n + 3] = lin.B_u[:, 0]
            c.bind_storage(x[a:a + n + 4], out[o:o + e + n])
            theta_m.append(a + n)
            theta_l.append(a + n + 1)
            setpoint.append(a + n + 2)
            torque.append(a + n + 3)
            z_at.extend(range(a, a + n))
            next_at.extend(range(o + e, o + e + n))
            a += n + 4
            o += n + e
        self._x, self._out, self._U, self._W = x, out, U, W
        self._theta_m, self._theta_l = np.array(theta_m), np.array(theta_l)
        self._setpoint, self._torque_at = np.array(setpoint), np.array(torque)
        self._inputs_at = np.stack([self._theta_m, self._theta_l, self._setpoint], axis=1)
        self._inputs = np.empty((self.size, 3))     # [theta_M, theta_L, setpoint] per row
        self._ramps = [c.ramp for c in cs]
        self._scale = np.ones(self.size)
        self._z_at, self._next_at = np.array(z_at), np.array(next_at)
        self._limit = np.array([c.config.torque_limit for c in cs])
        self._max_change = np.array([c.config.torque_rate_limit * c.dt for c in cs])
        self._rate_limited = bool(np.any(np.isfinite(self._max_change)))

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

    def step(self, measurements, setpoints) -> np.ndarray:
        """
        One control period of every controller: the K torques to apply now [N m].

        Parameters
        ----------
        measurements : array_like, (K, 2)
            ``(theta_M, theta_L)`` [rad] per actuator, sampled now.
        setpoints : array_like, (K,)
            Each actuator's setpoint (N m in force mode, rad in position mode).

        Raises
        ------
        ValueError
            If a shape is wrong or an input is not finite (nothing is updated then).

        """
        inputs = self._inputs
        try:
            inputs[:, :2] = measurements
            inputs[:, 2] = setpoints
        except ValueError:
            raise ValueError(f'need measurements ({self.size}, 2) and setpoints '
                             f'({self.size},), got {np.shape(measurements)} and '
                             f'{np.shape(setpoints)}') from None
        if np.shape(measurements) != (self.size, 2) or np.shape(setpoints) != (self.size,):
            raise ValueError(f'need measurements ({self.size}, 2) and setpoints '
                             f'({self.size},), got {np.shape(measurements)} and '
                             f'{np.shape(setpoints)}')
        if not np.isfinite(inputs.sum()):            # one reduction: NaN and inf propagate
            raise ValueError('controller input must be finite')
        cs = self.controllers
        for c in cs:
            if not c.batchable:   # a swap's torque match: every controller's own step, once
                return self._step_each(inputs[:, :2], inputs[:, 2])
        x = self._x
        x[self._inputs_at] = inputs
        u = self._U @ x
        ramps = self._ramps
        # a ramp in progress, or a scale left at 0 by a stop (disengage(0) is not "active")
        if any(r.active or r.scale != 1.0 for r in ramps):
            scale = self._scale
            scale[:] = [r.advance() if r.active else r.scale for r in ramps]
            u *= scale
        else:
            scale = None
        limited = np.minimum(np.maximum(u, -self._limit), self._limit)
        if self._rate_limited:
            last = x[self._torque_at]                 # the torque applied last period
            limited = np.minimum(np.maximum(limited, last - self._max_change),
                                 last + self._max_change)
        if scale is not None and not scale.all():
            self._stop(scale, limited)
        x[self._torque_at] = limited                  # each controller's last_torque too
        np.matmul(self._W, x, out=self._out)
        x[self._z_at] = self._out[self._next_at]
        np.not_equal(limited, u, out=self.saturated)
        self.unsaturated_torque[:] = u
        return limited

    def _stop(self, scale, limited):
        stopped = scale == 0.0
        limited[stopped] = 0.0                       # stopped: exactly zero, whatever limits
        for k in np.flatnonzero(stopped):
            if not self.controllers[k].ramping:
                self.controllers[k].engaged = False

    def _step_each(self, y, r):
        """Step every controller on its own (rare: right after a variant swap)."""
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
        return self._x[self._torque_at].copy()

    def __len__(self):
        return self.size
