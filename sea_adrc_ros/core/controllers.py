"""
The paper's controllers as one runtime object: observer + reference filter + law.

A :class:`SeaController` is designed from a :class:`~sea_adrc_ros.core.config.
ControllerConfig` by its variant's design (:data:`~sea_adrc_ros.core.variants.DESIGNS`),
which returns the linear pieces of :mod:`~sea_adrc_ros.core.pieces`. The controller fuses
them at construction into two matrix products per step, so a step is cheap, and keeps the
pieces for a readable reference step that tests compare against. Saturation and the
optional rate limit act on the output; the observers see the limited torque.

Every estimate has a physical meaning on one vector (:mod:`~sea_adrc_ros.core.physical`):
:meth:`SeaController.engage` initialises any variant from a measurement (soft engage, with a
torque ramp), :meth:`SeaController.disengage` ramps the torque out, and
:meth:`SeaController.transfer_state_from` switches bumplessly between any two variants.
"""
import math

import numpy as np

from .config import ControllerConfig, excitation_profile
from .design import DesignError, zoh
from .engage import PhysicalModel, TorqueRamp
from .model import state_space
from .physical import estimate_physics, PhysicalState
from .pieces import Design, LinearMaps
from .settings import EXCITATION_VARIANTS
from .variants import DESIGNS

__all__ = ['SeaController', 'make_controller']


class SeaController(PhysicalState):
    """
    One controller of the paper, stepped once per control period.

    Parameters
    ----------
    config : ControllerConfig
        Validated and designed at construction; a :class:`DesignError` (a ``ValueError``)
        says why a configuration is rejected (bad value, Nyquist, placement, instability).

    Notes
    -----
    The step is ``u = c . [z, g]``, saturate/rate-limit, then ``[xhat; z+] = W [z, g, u]``:
    two matrix products whatever the variant (``z`` stacks observer and filter states).

    """

    def __init__(self, config: ControllerConfig):
        config.validate()
        self.config = config
        self.dt = config.dt
        design = DESIGNS[(config.mode, config.variant)](config)
        self.design = design
        self._compile(design)
        self.excitation = excitation_profile(config.torque_excitation)
        if config.variant not in EXCITATION_VARIANTS:   # open loop has no loop to check
            self._check_nominal_stability()
        self.physics = PhysicalModel(config.model)
        self._phys_rows, self._phys_u = estimate_physics(config, self.estimate_names,
                                                         self.physics)
        self._ramp = TorqueRamp()
        self.reset()

    # -- construction -------------------------------------------------------------------------
    def _compile(self, d: Design):
        blocks = d.observers
        n_s = sum(b.P_s.shape[0] for b in blocks)
        ref = d.reference
        n_p = 0 if ref is None else ref.n
        n_z = n_s + n_p
        est_names = tuple(n for b in blocks for n in b.estimate_names)
        n_e = len(est_names)
        E_z = np.zeros((n_e, n_z))
        E_g = np.zeros((n_e, 3))
        A_z = np.zeros((n_z, n_z))
        B_g = np.zeros((n_z, 3))
        B_u = np.zeros((n_z, 1))
        row_e = row_s = 0
        for b in blocks:
            ne, ns = b.E_s.shape
            E_z[row_e:row_e + ne, row_s:row_s + ns] = b.E_s
            E_g[row_e:row_e + ne] = b.E_g
            A_z[row_s:row_s + ns, row_s:row_s + ns] = b.P_s
            B_g[row_s:row_s + ns] = b.P_g
            B_u[row_s:row_s + ns] = b.P_u
            row_e += ne
            row_s += ns
        c_z = d.K_est @ E_z
        c_g = d.K_est @ E_g + d.K_g
        if ref is not None:
            A_z[n_s:, n_s:] = ref.A
            B_g[n_s:] = np.outer(ref.B[:, 0], ref.Q_g)
            c_z = c_z + d.k_r * np.concatenate([np.zeros(n_s), ref.C[0]])
            c_g = c_g + d.k_r * float(ref.D[0, 0]) * ref.Q_g
        self.estimate_names = est_names
        self._f2_index = est_names.index('f2') if 'f2' in est_names else None
        # Observer states are named by the physical quantity they predict (x[k|k-1] in both
        # ESO forms), so a swap between variants that share quantities keeps them (model_eso
        # <-> split_eso, ESO form changes, gpio <-> gpio_steady).
        self.state_names = tuple(s for b in blocks for s in b.state_names) \
            + tuple(f'reference.{s}' for s in (ref.state_names if ref is not None else ()))
        if len(set(self.state_names)) != len(self.state_names):
            raise DesignError(f'duplicate state names in {self.state_names}')
        self._n_z, self._n_e = n_z, n_e
        self._u_row = np.concatenate([c_z, c_g])                       # u = c . [z, g]
        self._W = np.vstack([np.hstack([E_z, E_g, np.zeros((n_e, 1))]),  # xhat
                             np.hstack([A_z, B_g, B_u])])                # z+
        self.linear = LinearMaps(A_z, B_g, B_u, c_z, c_g, E_z, E_g)

    def _check_nominal_stability(self):
        """Reject a design whose loop with the controller's own model is unstable."""
        p = self.config.model
        m = state_space(p)
        Phi, Gamma = zoh(m.A, m.B_u, self.dt)
        lin = self.linear
        Cm = np.zeros((3, 4))
        Cm[0, 0] = Cm[1, 1] = 1.0                      # g = [theta_M, theta_L, 0]
        u_x = lin.c_g @ Cm                             # u = u_x x + c_z z
        top = np.hstack([Phi + Gamma @ u_x[None, :], Gamma @ lin.c_z[None, :]])
        bottom = np.hstack([lin.B_g @ Cm + lin.B_u @ u_x[None, :],
                            lin.A_z + lin.B_u @ lin.c_z[None, :]])
        radius = float(np.max(np.abs(np.linalg.eigvals(np.vstack([top, bottom])))))
        self.nominal_spectral_radius = radius
        if not radius < 1.0:
            raise DesignError(f'{self.config.mode} {self.config.variant} at '
                              f'{self.config.rate:g} Hz: the nominal closed loop is unstable '
                              f'(spectral radius {radius:.6f} >= 1)')

    # -- runtime ------------------------------------------------------------------------------
    def reset(self):
        """Zero every observer and filter state and the torque history; engaged, full torque."""
        if getattr(self, '_buf', None) is None:
            self.bind_storage(np.zeros(self._n_z + 4), np.zeros(self._n_e + self._n_z))
        else:                                        # in place: a ControllerBank's views stay
            self._buf[:] = 0.0
            self._out[:] = 0.0
        self.last_torque = 0.0
        self.unsaturated_torque = 0.0
        self.saturated = False
        self.steps = 0
        self._ramp.start(1.0, 1.0, 0)
        self.engaged = True
        self._pending_match = None

    def bind_storage(self, buf: np.ndarray, out: np.ndarray):
        """
        Keep the step's state in ``buf`` (``n_z + 4``) and ``out`` (``n_e + n_z``) from now on.

        The current contents are copied in. :class:`~sea_adrc_ros.core.bank.ControllerBank`
        passes rows of its stacked arrays, so that K controllers step as one batched product
        while each keeps its own methods (engage, transfer, estimates) on the same numbers.
        ``buf`` is ``[z, theta_M, theta_L, setpoint, u]``, ``out`` is ``[xhat, z+]``.
        """
        if buf.shape != (self._n_z + 4,) or out.shape != (self._n_e + self._n_z,):
            raise ValueError(f'storage must have shapes ({self._n_z + 4},) and '
                             f'({self._n_e + self._n_z},), got {buf.shape} and {out.shape}')
        old_buf, old_out = getattr(self, '_buf', None), getattr(self, '_out', None)
        if old_buf is not None:
            buf[:] = old_buf
            out[:] = old_out
        self._buf, self._out = buf, out
        self._head = buf[:self._n_z + 3]       # [z, g]: what u depends on
        self._stored = buf[:self._n_z]
        self._next = out[self._n_e:]

    @property
    def last_torque(self) -> float:
        """Return the torque applied last period [N m] (the step state's ``u``)."""
        return float(self._buf[self._n_z + 3])

    @last_torque.setter
    def last_torque(self, value: float):
        self._buf[self._n_z + 3] = value

    @property
    def ramp(self):
        """Return the engage/stop ramp object (``core.engage.TorqueRamp``)."""
        return self._ramp

    @property
    def batchable(self) -> bool:
        """Whether this step is the plain linear one (no torque match pending, no excitation)."""
        return self._pending_match is None and self.excitation is None

    def advance_ramp(self) -> float:
        """Return this step's output scale and move the engage/stop ramp on (batched steps)."""
        ramp = self._ramp
        return ramp.advance() if ramp.active else ramp.scale

    def step(self, measurement, setpoint, applied=None) -> float:
        """
        One control period: the torque to apply now [N m].

        Parameters
        ----------
        measurement : (float, float)
            ``(theta_M, theta_L)`` [rad], sampled now.
        setpoint : float
            ``tau_d`` [N m] (force mode) or the load-angle reference [rad] (position mode).
        applied : float, optional
            The torque the plant really receives this period, if not this controller's
            (open-loop re-evaluation of a recorded run: the observers must see the recorded
            torque). The returned value is still this controller's own command.

        Returns
        -------
        float
            The law's torque plus the ``torque_excitation`` at ``steps * dt``, times
            :attr:`ramp_scale` (an engage or stop ramp), then saturated and rate limited
            [N m]; exactly 0.0 once disengaged. ``open_loop``'s law is the setpoint.

        Raises
        ------
        ValueError
            If an input is not finite (nothing is updated then).

        """
        theta_m, theta_l = float(measurement[0]), float(measurement[1])
        setpoint = float(setpoint)
        if not (math.isfinite(theta_m) and math.isfinite(theta_l) and math.isfinite(setpoint)):
            raise ValueError(f'controller input must be finite, got measurement '
                             f'{(theta_m, theta_l)} and setpoint {setpoint}')
        if applied is not None:
            applied = float(applied)
            if not math.isfinite(applied):
                raise ValueError(f'applied torque must be finite, got {applied}')
        buf = self._buf
        n = self._n_z
        buf[n] = theta_m
        buf[n + 1] = theta_l
        buf[n + 2] = setpoint
        u = float(self._u_row @ self._head)
        if self._pending_match is not None:
            u = self._match_torque(u)
        if self.excitation is not None:              # torque_excitation, on steps * dt
            u += self.excitation.value(self.steps * self.dt)
        ramp = self._ramp
        scale = self.advance_ramp()
        if scale != 1.0:
            u *= scale
        self.unsaturated_torque = u
        cfg = self.config
        limit = cfg.torque_limit
        limited = min(max(u, -limit), limit)
        if cfg.torque_rate_limit != math.inf:
            du = cfg.torque_rate_limit * self.dt
            limited = min(max(limited, self.last_torque - du), self.last_torque + du)
        if scale == 0.0:
            limited = 0.0                            # stopped: exactly zero, whatever limits
            if not ramp.active:
                self.engaged = False
        self.saturated = limited != u
        buf[n + 3] = limited if applied is None else applied   # also last_torque
        np.matmul(self._W, buf, out=self._out)       # [xhat; z+], no allocation
        self._stored[:] = self._next
        self.steps += 1
        return limited

    def estimates(self) -> np.ndarray:
        """Return the estimates used at the last step, in the order of ``estimate_names``."""
        return self._out[:self._n_e].copy()

    def load_torque_estimate(self) -> float:
        """
        Return the estimated external load torque ``I_L f2_hat`` [N m] of the last step.

        With the controller's own ``I_L``; NaN for a variant that does not estimate f2.
        """
        if self._f2_index is None:
            return math.nan
        return self.config.model.I_L * float(self._out[self._f2_index])

    @property
    def state(self) -> np.ndarray:
        """Return the stored observer and filter states (order of ``state_names``)."""
        return self._buf[:self._n_z].copy()

    @state.setter
    def state(self, values):
        """Set the stored observer and filter states (order of ``state_names``, SI units)."""
        values = np.asarray(values, dtype=float).reshape(-1)
        if values.shape != (self._n_z,) or not np.all(np.isfinite(values)):
            raise ValueError(f'state must be {self._n_z} finite values '
                             f'({", ".join(self.state_names)}), got {values.shape[0]}')
        self._buf[:self._n_z] = values

    @property
    def ramp_scale(self) -> float:
        """Return the output scale of the engage/stop ramp (1 engaged, 0 stopped)."""
        return self._ramp.scale

    @property
    def ramping(self) -> bool:
        """Return whether an engage or stop ramp is in progress."""
        return self._ramp.active

    # -- readable twin ------------------------------------------------------------------------
    def reference_step(self, states, measurement, setpoint):
        """
        Compute the same step piece by piece (for tests); no saturation.

        ``states`` is a list with one state vector per observer block plus the reference
        filter state (if any). Returns ``(u, estimates, new_states)``.
        """
        d = self.design
        g = np.array([measurement[0], measurement[1], setpoint], dtype=float)
        blocks = d.observers
        est = np.concatenate([b.estimate(s, g) for b, s in zip(blocks, states)])
        u = float(d.K_est @ est + d.K_g @ g)
        new_states = []
        ref = d.reference
        if ref is not None:
            p = states[len(blocks)]
            q = float(ref.Q_g @ g)
            u += d.k_r * float((ref.C @ p + ref.D[:, 0] * q)[0])
        for b, s in zip(blocks, states):
            new_states.append(b.update(s, g, u))
        if ref is not None:
            new_states.append(ref.A @ p + ref.B[:, 0] * q)
        return u, est, new_states


def make_controller(config: ControllerConfig = None, **changes) -> SeaController:
    """Design a controller from ``config`` (default: force ``ladrc``) with ``changes``."""
    config = (config or ControllerConfig()).replace(**changes) if changes else \
        (config or ControllerConfig())
    return SeaController(config)
