"""
A controller's physical state: soft engage, stop and bumpless switch between any variants.

Every estimate has a physical meaning on one vector (:data:`~sea_adrc_ros.core.engage.
PHYSICAL_NAMES`, :func:`estimate_physics`): :class:`PhysicalState` (the part of
:class:`~sea_adrc_ros.core.controllers.SeaController` that works on it) initialises any
variant from a measurement (:meth:`~PhysicalState.engage`, with a torque ramp), ramps the
torque out (:meth:`~PhysicalState.disengage`) and takes over another controller's state
bumplessly (:meth:`~PhysicalState.transfer_state_from`).
"""
import math
from typing import Optional

import numpy as np

from .config import ControllerConfig
from .design import DesignError
from .engage import constrained_least_squares, PHYSICAL_NAMES, PhysicalModel, ramp_periods

__all__ = ['PhysicalState', 'estimate_physics', 'MATCHING_STATES', 'PRIOR_STD']


MATCHING_STATES = ('f1', 'f', 'q_u', 'tau_m[k-1]')
"""The state a bumpless switch adjusts so the torque carries over, first present wins: the
disturbance estimate (model-based ESOs' ``f1``, LADRC's/ELADRC's ``f``), the DOB's filtered
torque ``Q u`` or TDC's remembered torque; each enters the law like a torque offset and is
re-estimated by the observer, so the difference of the two laws fades in at its bandwidth."""

PRIOR_STD = {'theta': 1e-6, "f2''": 1e-3, "f2'": 1e-3, 'f': 1e3, 'omega': 10.0}
"""Standard deviations of the soft rows of :meth:`PhysicalState.physical_vector` (SI): the
angles a period after the last measured ones [rad]; disturbance derivatives, then
disturbances, then velocities near zero, in that order of confidence (they decide only what
the observer leaves free)."""


def estimate_physics(config: ControllerConfig, estimate_names, physics: PhysicalModel):
    """
    Give each estimate's meaning on the physical vector: ``xhat ~ Phi p + phi_u u``.

    Parameters
    ----------
    config : ControllerConfig
        The variant (LADRC's and ELADRC's ``f`` differ; TDC's velocity is a backward
        difference) and its settings.
    estimate_names : sequence of str
        The controller's estimates, in order.
    physics : PhysicalModel
        The controller's model on ``p`` (:data:`PHYSICAL_NAMES`).

    Returns
    -------
    Phi : ndarray (n_e, 8)
        Rows on ``p``.
    phi_u : ndarray (n_e,)
        Coefficients of the applied torque ``u`` [N m].

    Raises
    ------
    DesignError
        For an estimate without a physical meaning here.

    """
    alpha, alpha_u = physics.motor_acceleration()
    rows = []
    for name in estimate_names:
        if name in PHYSICAL_NAMES:
            row, u = np.eye(8)[PHYSICAL_NAMES.index(name)], 0.0
            if name == 'omega_m' and config.variant == 'tdc':   # backward difference
                row, u = row - 0.5 * config.dt * alpha, -0.5 * config.dt * alpha_u
        elif name == 'f' and config.mode == 'force':          # LADRC: theta_M'' - u/I_M
            row, u = alpha, 0.0
        elif name == 'f':                                      # ELADRC, eq 26's x5
            row, u = physics.eladrc_disturbance(), 0.0
        elif name.startswith("theta_l'"):                      # ELADRC's canonical states
            row, u = physics.load_derivative(name.count("'")), 0.0
        elif name == 'd_hat':                                  # DOB: I_M f1
            row, u = config.model.I_M * np.eye(8)[PHYSICAL_NAMES.index('f1')], 0.0
        elif name == 'alpha_m':                                # TDC: theta_M''
            row, u = alpha, alpha_u
        elif name == 'h_hat':                                  # TDC: u - Mbar theta_M''
            row, u = -config.tdc_inertia * alpha, 1.0 - config.tdc_inertia * alpha_u
        else:
            raise DesignError(f'estimate {name!r} has no physical meaning')
        rows.append((row, u))
    if not rows:                                               # open_loop: no estimates
        return np.zeros((0, len(PHYSICAL_NAMES))), np.zeros(0)
    return np.array([r for r, _ in rows]), np.array([u for _, u in rows])


class PhysicalState:
    """
    The physical-state methods of :class:`~sea_adrc_ros.core.controllers.SeaController`.

    They read and write the controller's step storage (``_buf``, ``_out``), its fused maps
    (``linear``), its design and its estimate meanings (``_phys_rows``, ``_phys_u``), which
    the controller sets at construction.
    """

    def _last_input(self):
        """Return ``(theta_M, theta_L, setpoint, u)`` of the last step (or of the engage)."""
        n = self._n_z
        return tuple(float(v) for v in self._buf[n:n + 4])

    def _blocks(self):
        """Yield ``(block, state slice, estimate slice)`` of each observer block."""
        row_s = row_e = 0
        for block in self.design.observers:
            ns, ne = block.P_s.shape[0], block.E_s.shape[0]
            yield block, slice(row_s, row_s + ns), slice(row_e, row_e + ne)
            row_s += ns
            row_e += ne

    def physical_vector(self) -> np.ndarray:
        """
        Return the physical vector ``p`` (:data:`PHYSICAL_NAMES`, SI) this controller predicts.

        The prediction for the next sample, solved from the stored states (hard rows: each
        estimate the next step would make, with the measured angles predicted by ``p``
        itself, equals its meaning, :func:`estimate_physics`) and priors for what the
        observer leaves free (soft rows, :data:`PRIOR_STD`): each angle one period on from
        the last measured one, ``theta_i - dt omega_i + dt^2/2 theta_i'' = theta_i[k-1]``;
        disturbance derivatives, disturbances and velocities near zero; with TDC also the
        acceleration of its last estimate (its memory holds none).
        """
        theta_m, theta_l, setpoint, u = self._last_input()
        n_e = self._n_e
        E_z, E_g = self.linear.E_z[:n_e], self.linear.E_g[:n_e]
        pick = np.zeros((2, 8))
        pick[0, 0] = pick[1, 1] = 1.0
        z = self._buf[:self._n_z]
        hard = self._phys_rows - E_g[:, :2] @ pick
        values_hard = E_z @ z + E_g[:, 2] * setpoint - self._phys_u * u
        dt = self.dt
        alpha_m, alpha_u = self.physics.motor_acceleration()
        alpha_l = self.physics.load_acceleration()
        eye = np.eye(8)
        rows, values, stds = [], [], []
        for index, accel, accel_u, last in ((0, alpha_m, alpha_u, theta_m),
                                            (1, alpha_l, 0.0, theta_l)):
            rows.append(eye[index] - dt * eye[index + 2] + 0.5 * dt ** 2 * accel)
            values.append(last - 0.5 * dt ** 2 * accel_u * u)
            stds.append(PRIOR_STD['theta'])
        for name, std in (("f2''", PRIOR_STD["f2''"]), ("f2'", PRIOR_STD["f2'"]),
                          ('f1', PRIOR_STD['f']), ('f2', PRIOR_STD['f']),
                          ('omega_m', PRIOR_STD['omega']), ('omega_l', PRIOR_STD['omega'])):
            rows.append(eye[PHYSICAL_NAMES.index(name)])
            values.append(0.0)
            stds.append(std)
        if 'alpha_m' in self.estimate_names:
            rows.append(alpha_m)
            values.append(float(self._out[self.estimate_names.index('alpha_m')])
                          - alpha_u * u)
            stds.append(PRIOR_STD['theta'] / dt ** 2)
        return constrained_least_squares(hard, values_hard, np.array(rows), np.array(values),
                                         1.0 / np.array(stds))

    def physical_estimate(self) -> dict:
        """
        Return this controller's estimate of the physical state, by name, in SI units.

        The prediction for the next sample (like the states, ``x[k|k-1]``):
        :data:`PHYSICAL_NAMES` (``theta_m``, ``theta_l`` [rad], ``omega_m``, ``omega_l``
        [rad/s], ``f1``, ``f2`` [rad/s^2], ``f2'`` [rad/s^3], ``f2''`` [rad/s^4]), the
        load-side derivatives ELADRC uses (``theta_l''`` [rad/s^2], ``theta_l'''``
        [rad/s^3]), the load torque ``tau_load = I_L f2`` and the motor-side disturbance
        torque ``tau_motor_disturbance = I_M f1`` [N m] (with this controller's model), and
        the last applied torque ``tau_m[k-1]`` [N m]. What the variant does not estimate
        comes from priors (:meth:`physical_vector`).
        """
        p = self.physical_vector()
        out = dict(zip(PHYSICAL_NAMES, (float(v) for v in p)))
        out["theta_l''"] = float(self.physics.load_derivative(2) @ p)
        out["theta_l'''"] = float(self.physics.load_derivative(3) @ p)
        out['tau_load'] = self.config.model.I_L * out['f2']
        out['tau_motor_disturbance'] = self.config.model.I_M * out['f1']
        out['tau_m[k-1]'] = self._last_input()[3]
        return out

    def _dob_prior(self, block, p, u):
        """
        Return the DOB's steady-state Q-filter states for smooth signals.

        Low-frequency expansion of ``Q = 1/(1 + a s + b s^2)``, ``a = sqrt(2)/omega_q``,
        ``b = 1/omega_q^2``: ``Q x = x - a x' + (a^2 - b) x''``, ``(Q x)' = x' - a x''``, for
        the motor angle, the load angle and the torque (held: ``u' = 0``).
        """
        wq = block.eso.omega_q
        a, b = math.sqrt(2.0) / wq, 1.0 / wq ** 2
        alpha_m, alpha_u = self.physics.motor_acceleration()
        signals = ((p[0], p[2], float(alpha_m @ p) + alpha_u * u),
                   (p[1], p[3], float(self.physics.load_acceleration() @ p)),
                   (u, 0.0, 0.0))
        return np.array([v for x, d1, d2 in signals
                         for v in (x - a * d1 + (a * a - b) * d2, d1 - a * d2)])

    def _set_physical(self, p, u, setpoint, theta_m_last=None):
        """
        Set every observer state so its estimates at ``p`` are what ``p`` means.

        For each block ``E_s s = Phi p + phi_u u - E_g g`` with ``g = [theta_M, theta_L,
        setpoint]`` predicted by ``p`` and ``u`` [N m] the torque of the last period:
        solved exactly where ``E_s`` is square (ESOs), else (the DOB: six filter states for
        two estimates) as the smallest change to the steady-state filter states. TDC's
        memory of samples takes ``theta_m_last``, the last measured motor angle [rad]
        (None: the one ``p`` implies, for an engage), see :meth:`_tdc_memory`.
        """
        g = np.array([p[0], p[1], setpoint])
        targets = self._phys_rows @ p + self._phys_u * u
        z = self._buf[:self._n_z]
        for block, states, estimates in self._blocks():
            rhs = targets[estimates] - block.E_g @ g
            E_s = block.E_s
            if block.name == 'tdc':
                z[states] = self._tdc_memory(p, u, targets[estimates], theta_m_last)
            elif E_s.shape[0] == E_s.shape[1]:
                z[states] = np.linalg.solve(E_s, rhs)
            else:
                prior = self._dob_prior(block, p, u)
                z[states] = prior + np.linalg.lstsq(E_s, rhs - E_s @ prior, rcond=None)[0]

    def _tdc_memory(self, p, u, targets, theta_m_last=None):
        """
        Return TDC's memory ``[theta_m, omega_m, tau[k-1]]`` for the physical state ``p``.

        The memory is made of measured samples, so it takes the last measured angle
        ``theta_M[k-1]`` (not a prediction: TDC's second difference multiplies an angle
        error by ``1/dt^2``) and the backward-difference velocity the physics gives,
        ``omega_M - dt/2 theta_M''`` at ``k - 1/2`` (``targets``: TDC's estimates at ``p``):
        ``theta_m = theta_M[k-1] + dt omega``, ``omega_m = omega``, ``tau[k-1] = u``.
        """
        dt = self.dt
        names = self.design.observers[0].estimate_names
        alpha = targets[names.index('alpha_m')]
        omega_now = targets[names.index('omega_m')]       # (theta_M[k] - theta_M[k-1])/dt
        if theta_m_last is None:
            theta_m_last = p[0] - dt * omega_now
        omega = omega_now - dt * alpha                     # the difference at k - 3/2
        return np.array([theta_m_last + dt * omega, omega, u])

    def _set_reference_steady(self, theta_l, omega_l, setpoint):
        """
        Put the reference filter at its steady state for the input ``q = theta_L + tau_d/k``.

        A ramp ``q[k] = q0 + v dt k`` (``v = omega_L`` [rad/s], ``tau_d`` held) has the
        filter state ``x[k] = x0 + x1 k`` with ``x1 = (I - A)^-1 B v dt`` and
        ``x0 = (I - A)^-1 (B q0 - x1)``, so ``r = N P_F(q)`` starts without the kick of a
        step through ``P_F``'s high-frequency gain.
        """
        ref = self.design.reference
        if ref is None:
            return
        q0 = float(ref.Q_g @ np.array([0.0, theta_l, setpoint]))
        v = float(ref.Q_g[1]) * omega_l
        I_A = np.eye(ref.n) - ref.A
        x1 = np.linalg.solve(I_A, ref.B[:, 0] * v * self.dt)
        x0 = np.linalg.solve(I_A, ref.B[:, 0] * q0 - x1)
        self._buf[self._n_z - ref.n:self._n_z] = x0

    def _prepare_match(self, other: 'PhysicalState'):
        """
        Arrange the torque match of the first step after a switch (see :meth:`_match_torque`).

        Keeps ``other``'s law, ``u_other = c_z z_other + c_g g``, as its state-dependent part
        and ``c_g``, and the state of :data:`MATCHING_STATES` that absorbs the difference.
        """
        for name in MATCHING_STATES:
            if name in self.state_names:
                i = self.state_names.index(name)
                if self.linear.c_z[i] != 0.0:
                    z_other = other._buf[:other._n_z]
                    self._pending_match = (float(other.linear.c_z @ z_other),
                                           other.linear.c_g.copy(), i)
                return

    def _match_torque(self, u: float) -> float:
        """
        Shift the matching state so this step's law torque is the previous law's [N m].

        Both laws are evaluated on this step's input ``g``; the difference goes into the
        state ``i`` (a disturbance estimate, :data:`MATCHING_STATES`) before the observer
        update, so the observer sees a consistent state and re-estimates the shift away.
        """
        other_z, other_c_g, i = self._pending_match
        self._pending_match = None
        n = self._n_z
        wanted = other_z + float(other_c_g @ self._buf[n:n + 3])
        self._buf[i] += (wanted - u) / self.linear.c_z[i]
        return wanted

    def engage(self, measurement, velocities=None, ramp_time: float = 0.0,
               setpoint: Optional[float] = None):
        """
        Soft engage: initialise every state from a measurement and ramp the torque in.

        Call it with the pair about to be answered, then :meth:`step` with the same pair.

        Parameters
        ----------
        measurement : (float, float)
            ``(theta_M, theta_L)`` [rad] now.
        velocities : (float or None, float or None), optional
            ``(omega_M, omega_L)`` [rad/s] if the driver measures them; None (the pair or
            either one, as ``ros.msgs.pick_joint`` returns it) is 0.
        ramp_time : float >= 0
            The output rises linearly from 0 to the law's full torque over
            ``round(ramp_time/dt)`` steps [s]; 0: full torque at once.
        setpoint : float, optional
            The setpoint of the first step (force mode: it initialises ``P_F``); default
            the last one this controller saw.

        Raises
        ------
        ValueError
            For a non-finite input or a negative ramp time (nothing changes then).

        Notes
        -----
        Disturbances and their derivatives start at 0, the torque history at 0 (TDC's
        ``tau[k-1]``, the rate limit's last torque); each observer state is what that
        physical state says (:meth:`_set_physical`: ELADRC's canonical states are the
        load-side derivatives the spring gives, LADRC's ``f`` the spring and damping
        terms). The observers see the torque actually applied (ramped, limited).

        """
        theta_m, theta_l = float(measurement[0]), float(measurement[1])
        omega_m, omega_l = (0.0 if velocities is None or v is None else float(v)
                            for v in ((None, None) if velocities is None else velocities))
        if setpoint is None:
            setpoint = self._last_input()[2]
        setpoint = float(setpoint)
        values = (theta_m, theta_l, omega_m, omega_l, setpoint)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f'engage needs finite measurements, velocities and setpoint, '
                             f'got {values}')
        periods = ramp_periods(ramp_time, self.dt)
        p = np.array([theta_m, theta_l, omega_m, omega_l, 0.0, 0.0, 0.0, 0.0])
        self._buf[:] = 0.0
        self._set_physical(p, 0.0, setpoint)
        self._out[:] = 0.0
        self._out[:self._n_e] = self._phys_rows @ p     # the last estimates, as the physics says
        self._set_reference_steady(theta_l, omega_l, setpoint)
        # the last input is the sample one period before, as the physics has it, so the
        # stored states are the prediction for the pair being engaged (physical_vector)
        dt = self.dt
        alpha_m, _ = self.physics.motor_acceleration()
        alpha_l = self.physics.load_acceleration()
        n = self._n_z
        self._buf[n:n + 4] = (theta_m - dt * omega_m + 0.5 * dt ** 2 * float(alpha_m @ p),
                              theta_l - dt * omega_l + 0.5 * dt ** 2 * float(alpha_l @ p),
                              setpoint, 0.0)
        self.last_torque = 0.0
        self.unsaturated_torque = 0.0
        self.saturated = False
        self._ramp.start(0.0, 1.0, periods)
        self.engaged = True
        self._pending_match = None

    def disengage(self, ramp_time: float = 0.0):
        """
        Stop: ramp the output from its present scale to 0 over ``ramp_time`` [s].

        Afterwards :meth:`step` returns exactly 0.0 and :attr:`engaged` is False; the
        observers keep tracking with the applied torque 0. :meth:`engage` starts again.

        Raises
        ------
        ValueError
            For a negative or non-finite ``ramp_time``.

        """
        periods = ramp_periods(ramp_time, self.dt)
        if not self.engaged:
            return
        self._ramp.start(self._ramp.scale, 0.0, periods)
        if periods == 0:
            self.engaged = False

    def transfer_state_from(self, other: 'PhysicalState', match_torque: bool = True):
        """
        Take over ``other``'s state bumplessly, whatever the two variants.

        * The same design (observers and law): every state is copied.
        * Otherwise each observer is initialised from ``other``'s physical estimate
          (:meth:`physical_vector`, :meth:`_set_physical`); reference filter states are
          taken by name (every force variant has the same ``P_F``).
        * With ``match_torque``, the state of :data:`MATCHING_STATES` is shifted so that
          this law's torque at the predicted measurement equals ``other``'s: two laws that
          weigh the same physical state differently (``gpio`` uses ``f2'``, ``f2''``;
          ``gpio_steady`` does not) would otherwise step by the difference. The observer
          re-estimates the shift away, so the difference fades in at its bandwidth.
        * The last input and torque (rate limit) and the engage/stop ramp carry over.

        Parameters
        ----------
        other : SeaController
            The running controller.
        match_torque : bool
            Shift the matching state (default True); False: the physical initialisation
            alone.

        """
        n_other = other._n_z
        last = other._buf[n_other:n_other + 4]
        if self.state_names == other.state_names and self._W.shape == other._W.shape \
                and np.array_equal(self._W, other._W) \
                and np.array_equal(self._u_row, other._u_row):
            self._buf[:] = other._buf
        else:
            p = other.physical_vector()
            setpoint, u = float(last[2]), float(last[3])
            self._buf[:self._n_z] = 0.0
            self._set_physical(p, u, setpoint, theta_m_last=float(last[0]))
            theirs = dict(zip(other.state_names, other.state))
            for i, name in enumerate(self.state_names):
                if name.startswith('reference.') and name in theirs:
                    self._buf[i] = theirs[name]
            self._buf[self._n_z:] = last
            if match_torque:
                self._prepare_match(other)
        self.last_torque = other.last_torque
        self._ramp.copy_from(other._ramp)
        self.engaged = other.engaged
