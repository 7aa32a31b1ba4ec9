"""Exact zero-order-hold simulation of the SEA with external torques and measurement noise."""
import math
from typing import Optional, Sequence

import numpy as np
from scipy.linalg import expm

from .model import load_torque_input, motor_torque_input, spring_torque, state_space
from .params import SeaParameters
from .profiles import Profile, profile_from_spec

__all__ = ['SeaPlant', 'SeaPlantBank']


class SeaPlant:
    """
    The SEA of eqs 1-2 stepped exactly over each control period.

    The motor torque is held constant over a step (zero-order hold). External torques are
    profiles of time: the piecewise-constant parts and every sine are integrated exactly,
    by a Van Loan matrix exponential of the plant augmented with a harmonic oscillator per
    sine; a step (or a sine's start) inside a period splits the period at that instant.
    Nothing here reads a clock: time advances by ``dt`` per :meth:`step`.

    Parameters
    ----------
    params : SeaParameters
        The true plant.
    dt : float > 0
        Control period [s].
    load_torque : Profile or spec, optional
        External torque on the load ``tau_L(t)`` [N m] (eq 2); see
        :func:`~sea_adrc_ros.core.profiles.profile_from_spec`.
    motor_torque : Profile or spec, optional
        External disturbance torque on the motor shaft [N m].
    noise_std_deg : (float, float)
        Standard deviation of the Gaussian noise on the measured motor and load angles
        [degrees]; the paper's noise case uses 1.14.
    seed : int, optional
        Seed of the noise generator (``numpy.random.default_rng``).
    x0 : sequence of 4 floats, optional
        Initial state ``[theta_M, theta_L, dtheta_M, dtheta_L]`` [rad, rad/s].
    t0 : float
        Initial time [s].
    coulomb_friction : float >= 0
        Coulomb friction on the motor shaft [N m] (motor side of the gearbox; 0: none). A
        Karnopp model held over each (sub)period: ``-F_c sign(omega_M)`` while the motor
        moves faster than ``F_c dt/I_M`` (what one period of friction can stop), else the
        net motor torque clipped to ``+/-F_c`` (sticking). Not in the controllers' linear
        model: an identification test of unmodelled dynamics.
    command_delay : float >= 0
        Transport delay of the motor torque [s]: a command given at ``t_k`` acts from
        ``t_k + command_delay`` (before the first one acts, the torque is 0). The period is
        split at that instant, so a delay that is not a multiple of ``dt`` is exact too.

    """

    def __init__(self, params: SeaParameters, dt: float, load_torque=None, motor_torque=None,
                 noise_std_deg: Sequence[float] = (0.0, 0.0), seed: Optional[int] = None,
                 x0=None, t0: float = 0.0, coulomb_friction: float = 0.0,
                 command_delay: float = 0.0):
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f'plant dt must be a finite number > 0 s, got {dt!r}')
        noise = tuple(float(s) for s in noise_std_deg)
        if len(noise) != 2 or any(not math.isfinite(s) or s < 0 for s in noise):
            raise ValueError(f'noise_std_deg must be two finite values >= 0, got {noise_std_deg}')
        for name, value in (('coulomb_friction', coulomb_friction),
                            ('command_delay', command_delay)):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or \
                    not math.isfinite(value) or value < 0:
                raise ValueError(f'plant {name} must be a finite number >= 0, got {value!r}')
        self.params = params
        self.dt = float(dt)
        self.coulomb_friction = float(coulomb_friction)   # [N m]
        self.command_delay = float(command_delay)         # [s]
        self._commands = []                               # [(time it acts [s], torque [N m])]
        self._acting = 0.0                                # torque acting now (delayed) [N m]
        self._transitions = {}
        self.load_torque = (load_torque if isinstance(load_torque, Profile)
                            else profile_from_spec(load_torque))
        self.motor_torque = (motor_torque if isinstance(motor_torque, Profile)
                             else profile_from_spec(motor_torque))
        self.noise_std = np.deg2rad(noise)  # [rad]
        self._rng = np.random.default_rng(seed)
        x0 = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float).reshape(4)
        if not np.all(np.isfinite(x0)):
            raise ValueError(f'initial state must be finite, got {x0}')
        self.x = x0.copy()  # [theta_M, theta_L, dtheta_M, dtheta_L]
        self.t = float(t0)
        self._steps = 0
        self._t0 = float(t0)

        model = state_space(params)
        self._load_sines = self.load_torque.sines()
        self._motor_sines = self.motor_torque.sines()
        n_sines = len(self._load_sines) + len(self._motor_sines)
        n = 4 + 2 * n_sines
        # Van Loan block: z = [x, w_1..w_s], inputs held: [tau_M, c_L, c_M] (c_*: constant part)
        F = np.zeros((n + 3, n + 3))
        F[:4, :4] = model.A
        b_load, b_motor = load_torque_input(params)[:, 0], motor_torque_input(params)[:, 0]
        for i, (sine, column) in enumerate(
                [(s, b_load) for s in self._load_sines]
                + [(s, b_motor) for s in self._motor_sines]):
            j = 4 + 2 * i  # w = [sin(phi), cos(phi)], phi = omega (t - start) + phase
            F[:4, j] = column * sine.amplitude
            F[j, j + 1] = sine.frequency
            F[j + 1, j] = -sine.frequency
        F[:4, n] = model.B_u[:, 0]
        F[:4, n + 1] = b_load
        F[:4, n + 2] = b_motor
        self._F = F
        self._n = n
        self._transition_dt = expm(F * self.dt)
        self._breakpoints = np.array(sorted(set(self.load_torque.breakpoints())
                                            | set(self.motor_torque.breakpoints())))
        self._breakpoint_list = self._breakpoints.tolist()   # for batch_input
        self._next_breakpoint = 0            # index of the first breakpoint after t (batch)

    # -- time-varying inputs --------------------------------------------------------------
    def _sine_states(self, t):
        w = []
        for sine in self._load_sines + self._motor_sines:
            if t >= sine.start:
                phi = sine.frequency * (t - sine.start) + sine.phase
                w += [math.sin(phi), math.cos(phi)]
            else:
                w += [0.0, 0.0]
        return w

    def _advance(self, tau_m, t_a, h, transition=None):
        if transition is None:
            transition = expm(self._F * h)
        mid = t_a + 0.5 * h  # right-continuous steps: the value inside the interval
        z = np.concatenate([self.x, self._sine_states(t_a),
                            [tau_m, self.load_torque.constant_part(mid),
                             self.motor_torque.constant_part(mid)]])
        self.x = transition[:4] @ z

    def _transition(self, h):
        """Return ``expm(F h)``, cached per sub-period length ``h`` [s]."""
        if abs(h - self.dt) < 1e-12:
            return self._transition_dt
        key = round(h, 13)
        if key not in self._transitions:
            if len(self._transitions) > 64:
                self._transitions.clear()
            self._transitions[key] = expm(self._F * h)
        return self._transitions[key]

    def _friction(self, tau_m, t):
        """Return the Karnopp Coulomb friction torque [N m] on the motor now (state ``x``)."""
        friction = self.coulomb_friction
        p = self.params
        omega_m = self.x[2]
        if abs(omega_m) > friction * self.dt / p.I_M:
            return -math.copysign(friction, omega_m)
        net = (tau_m + self.motor_torque.value(t) - p.k / p.N * (self.x[0] / p.N - self.x[1])
               - p.C_M * omega_m)
        return -min(max(net, -friction), friction)

    def _torque_at(self, t):
        """Return the (delayed) command acting at ``t`` [s] and drop the older ones."""
        while self._commands and self._commands[0][0] <= t + 1e-12:
            self._acting = self._commands.pop(0)[1]
        return self._acting

    def step(self, tau_m: float) -> None:
        """Advance one period ``dt`` holding the motor torque ``tau_m`` [N m]."""
        tau_m = float(tau_m)
        if not math.isfinite(tau_m):
            raise ValueError(f'motor torque must be finite, got {tau_m!r}')
        t_a = self.t
        t_b = self._t0 + (self._steps + 1) * self.dt  # no drift from repeated additions
        inside = self._breakpoints[(self._breakpoints > t_a + 1e-12)
                                   & (self._breakpoints < t_b - 1e-12)]
        if self.command_delay > 0:
            self._commands.append((t_a + self.command_delay, tau_m))
            acts = [c[0] for c in self._commands if t_a + 1e-12 < c[0] < t_b - 1e-12]
            if acts:
                inside = np.union1d(inside, acts)
        if inside.size == 0 and self.command_delay == 0 and self.coulomb_friction == 0:
            self._advance(tau_m, t_a, t_b - t_a,
                          self._transition_dt if abs(t_b - t_a - self.dt) < 1e-12 else None)
        else:
            edges = [t_a, *np.asarray(inside).tolist(), t_b]
            for lo, hi in zip(edges, edges[1:]):
                torque = self._torque_at(lo) if self.command_delay > 0 else tau_m
                if self.coulomb_friction > 0:
                    torque += self._friction(torque, lo)
                self._advance(torque, lo, hi - lo, self._transition(hi - lo))
        self._steps += 1
        self.t = t_b

    # -- batched steps (SeaPlantBank) -----------------------------------------------------
    @property
    def batch_transition(self) -> np.ndarray:
        """Return the state rows ``expm(F dt)[:4]`` of one whole period's transition."""
        return self._transition_dt[:4]

    def batch_input(self, tau_m: float) -> Optional[list]:
        """
        Return the augmented input ``z`` of the next step if it is a plain period, else None.

        Plain: a whole period ``dt`` with no profile breakpoint inside, no command delay and
        no Coulomb friction. :meth:`step` then computes ``x = batch_transition @ z``;
        :class:`SeaPlantBank` computes that for K plants at once and hands the state back
        through :meth:`batch_finish`. ``tau_m`` [N m] must be finite (not checked here).
        """
        if self.command_delay > 0 or self.coulomb_friction > 0:
            return None
        t_a = self.t
        t_b = self._t0 + (self._steps + 1) * self.dt
        if abs(t_b - t_a - self.dt) >= 1e-12:
            return None
        breakpoints, k = self._breakpoint_list, self._next_breakpoint
        while k < len(breakpoints) and breakpoints[k] <= t_a + 1e-12:
            k += 1
        self._next_breakpoint = k
        if k < len(breakpoints) and breakpoints[k] < t_b - 1e-12:
            return None
        mid = t_a + 0.5 * (t_b - t_a)      # as _advance: the value inside the period
        z = self.x.tolist()
        z += self._sine_states(t_a)
        z += (tau_m, self.load_torque.constant_part(mid), self.motor_torque.constant_part(mid))
        return z

    def batch_finish(self, x: np.ndarray) -> None:
        """End the plain step :meth:`batch_input` began: the new state ``x`` [rad, rad/s]."""
        self.x = x
        self._steps += 1
        self.t = self._t0 + self._steps * self.dt

    # -- outputs --------------------------------------------------------------------------
    def measure(self):
        """Sample the angles now: ``(theta_M, theta_L)`` [rad] with measurement noise."""
        noise = self._rng.standard_normal(2) * self.noise_std if self.noise_std.any() else (0, 0)
        return float(self.x[0] + noise[0]), float(self.x[1] + noise[1])

    def external_load_torque(self, t=None) -> float:
        """Return the true external load torque ``tau_L`` [N m] at ``t`` (default: now)."""
        return float(self.load_torque.value(self.t if t is None else t))

    def external_motor_torque(self, t=None) -> float:
        """Return the true external motor-side disturbance torque [N m] at ``t`` (default: now)."""
        return float(self.motor_torque.value(self.t if t is None else t))

    def truth(self) -> dict:
        """
        Return the true state and disturbances now, as named values (SI units).

        ``f1`` and ``f2`` are the external disturbances as accelerations, ``tau_1/I_M`` and
        ``tau_L/I_L`` [rad/s^2]: what a model-based ESO with the exact model would estimate.
        """
        tau_l = self.external_load_torque()
        tau_1 = self.external_motor_torque()
        return {
            'theta_m': float(self.x[0]), 'theta_l': float(self.x[1]),
            'omega_m': float(self.x[2]), 'omega_l': float(self.x[3]),
            'tau_spring': float(spring_torque(self.params, self.x[0], self.x[1])),
            'tau_load': tau_l, 'tau_motor_disturbance': tau_1,
            'f1': tau_1 / self.params.I_M, 'f2': tau_l / self.params.I_L,
        }


class SeaPlantBank:
    """
    K independent :class:`SeaPlant` stepped together: one stacked matrix product per period.

    Each plant keeps its own state, time, profiles and noise generator; the bank only batches
    the common case of a step, a plain period (:meth:`SeaPlant.batch_input`: a whole ``dt``,
    no profile breakpoint inside, no command delay or Coulomb friction): the K exact-ZOH
    transitions ``expm(F dt)[:4]`` are stacked (grouped by the size of the augmented state,
    i.e. the number of sines) and applied as one ``numpy.matmul``. Any other step of a plant
    is that plant's own :meth:`SeaPlant.step`. Each plant follows its own sequence bit for bit
    (the same products of the same values; tests/test_core_plant_bank.py), and
    :meth:`measure` draws each plant's noise from its own generator, in plant order.

    Parameters
    ----------
    plants : sequence of SeaPlant
        The K plants (K >= 1), stepped in place; they need not share parameters or ``dt``.

    """

    def __init__(self, plants: Sequence[SeaPlant]):
        self.plants = tuple(plants)
        if not self.plants or not all(isinstance(p, SeaPlant) for p in self.plants):
            raise ValueError('SeaPlantBank needs one or more SeaPlant objects')
        if len({id(p) for p in self.plants}) != len(self.plants):
            raise ValueError('SeaPlantBank: a plant is given more than once')
        self._groups = []   # (plant indices, their stacked transitions [K_g, 4, n + 3])
        for size in sorted({p.batch_transition.shape[1] for p in self.plants}):
            indices = [i for i, p in enumerate(self.plants)
                       if p.batch_transition.shape[1] == size]
            self._groups.append(
                (indices, np.stack([self.plants[i].batch_transition for i in indices])))

    def __len__(self) -> int:
        """Return the number of plants K."""
        return len(self.plants)

    def step(self, taus: Sequence[float]) -> None:
        """
        Advance every plant one period, plant ``i`` holding the motor torque ``taus[i]``.

        Parameters
        ----------
        taus : sequence of K floats
            Motor torques [N m], in plant order.

        Raises
        ------
        ValueError
            Not K torques, or one is not finite; then no plant is stepped.

        """
        torques = [float(tau) for tau in taus]
        if len(torques) != len(self.plants):
            raise ValueError(f'SeaPlantBank.step needs {len(self.plants)} torques, got '
                             f'{len(torques)}')
        if not all(math.isfinite(tau) for tau in torques):
            raise ValueError(f'motor torques must be finite, got {torques}')
        for indices, stacked in self._groups:
            batched, inputs = [], []
            for row, i in enumerate(indices):
                plant = self.plants[i]
                z = plant.batch_input(torques[i])
                if z is None:
                    plant.step(torques[i])
                else:
                    batched.append(row)
                    inputs.append(z)
            if not batched:
                continue
            transitions = stacked if len(batched) == len(indices) else stacked[batched]
            states = np.matmul(transitions, np.array(inputs)[:, :, None])[:, :, 0]
            for row, x in zip(batched, states):
                self.plants[indices[row]].batch_finish(x)

    def measure(self) -> list:
        """Sample every plant's angles: ``[(theta_M, theta_L), ...]`` [rad], with its noise."""
        return [plant.measure() for plant in self.plants]
