"""
The paper's controllers as one runtime object: observer + reference filter + law.

Every variant is a *design* (``_design_<mode>_<variant>``) that returns linear pieces:

- observer blocks (ESOs or the DOB), each with ``xhat = E_s s + E_g g`` and
  ``s+ = P_s s + P_g g + P_u u``, where ``g = [theta_M, theta_L, setpoint]`` is this step's
  input and ``u`` the torque actually applied (observer anti-windup);
- an optional reference filter (force mode: ``r = N P_F (theta_L + tau_d/k)``, eqs 4, 46);
- a static law ``u = K_est xhat + k_r r + K_g g``.

:class:`SeaController` fuses them at construction into two matrix products per step, so a
step is cheap, and keeps the pieces for a readable reference step that tests compare
against. Saturation and the optional rate limit act on the output; the observers see the
limited torque.

Every estimate has a physical meaning on one vector (:mod:`~sea_adrc_ros.core.engage`):
:meth:`SeaController.engage` initialises any variant from a measurement (soft engage, with a
torque ramp), :meth:`SeaController.disengage` ramps the torque out, and
:meth:`SeaController.transfer_state_from` switches bumplessly between any two variants.
"""
from dataclasses import dataclass, field, fields, replace
import math
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from .design import DesignError, zoh
from .engage import (constrained_least_squares, PHYSICAL_NAMES, PhysicalModel, ramp_periods,
                     TorqueRamp)
from .laws import (chain_gains, design_dob, discretize_filter, disturbance_compensation,
                   feedforward_filter, reference_scaling, state_feedback)
from .model import canonical_form, STATE_NAMES, state_space
from .observers import design_eso, extend, split_channel
from .params import SeaParameters
from .profiles import Profile, profile_from_spec
from .settings import (ALL_VARIANTS, CONTROLLER_SETTINGS, EXCITATION_VARIANTS, PAPER_BANDWIDTHS,
                       SettingError, VARIANTS)

__all__ = ['ControllerConfig', 'SeaController', 'make_controller', 'VARIANTS', 'DesignError',
           'Design', 'ReferenceFilter', 'LinearMaps', 'estimate_physics', 'MATCHING_STATES',
           'PAPER_BANDWIDTHS', 'PHYSICAL_NAMES']

G_INDEX = {'theta_m': 0, 'theta_l': 1, 'setpoint': 2}
"""Positions of the signals in this step's input vector ``g``."""


@dataclass(frozen=True)
class ControllerConfig:
    """
    Everything a controller is designed from. All bandwidths in rad/s.

    Parameters
    ----------
    mode : {'force', 'position'}
    variant : str
        One of ``VARIANTS[mode]``, or ``'open_loop'`` (the setpoint is the motor torque).
    rate : float > 0
        Control rate [Hz]; the period is ``1/rate``.
    observer_bandwidth : float > 0
        ESO bandwidth ``omega_o``: all observer poles at ``exp(-omega_o/rate)``.
    control_bandwidth : float > 0
        ``omega_c``: the closed-loop poles of the nominal loop.
    feedforward_cutoff : float > 0
        Butterworth cutoff of ``P_F`` (eq 46), force mode.
    q_filter_cutoff : float > 0
        DOB Q-filter cutoff (force ``dob``).
    tdc_inertia : float > 0
        Time-delay control's inertia ``Mbar`` [kg m^2] (force ``tdc``; default Table 1's
        ``I_M``, independent of ``model``: TDC uses no model of the motor).
    torque_limit : float > 0
        Motor torque saturation [N m] (``inf`` for none).
    torque_rate_limit : float > 0
        Largest torque change [N m/s] (``inf`` for none).
    eso_form : {'current', 'predictor'}
        Discrete ESO form (see :mod:`~sea_adrc_ros.core.observers`).
    torque_excitation : str or profile spec
        A profile [N m] added to the law's torque before the limits (YAML/JSON text or a
        spec for :func:`~sea_adrc_ros.core.profiles.profile_from_spec`; ``''``: none), on the
        controller's own time ``steps * dt`` since its reset or engage: identification in
        closed loop (docs/identification.md).
    model : SeaParameters
        The controller's model of the plant (separate from the plant: mismatch is a change
        here).

    """

    mode: str = 'force'
    variant: str = 'ladrc'
    rate: float = 1000.0
    observer_bandwidth: float = 40.0
    control_bandwidth: float = 10.0
    feedforward_cutoff: float = 200.0
    q_filter_cutoff: float = 40.0
    tdc_inertia: float = SeaParameters().I_M
    torque_limit: float = math.inf
    torque_rate_limit: float = math.inf
    eso_form: str = 'current'
    torque_excitation: object = ''
    model: SeaParameters = field(default_factory=SeaParameters)

    @classmethod
    def default(cls, mode='force', **changes):
        """Return the paper's defaults for ``mode`` (§5 bandwidths), with ``changes`` applied."""
        if mode not in VARIANTS:
            raise DesignError(f'mode must be one of {sorted(VARIANTS)}, got {mode!r}')
        base = dict(mode=mode, variant=VARIANTS[mode][0], **PAPER_BANDWIDTHS[mode])
        base.update(changes)
        return cls(**base)

    def as_settings(self) -> dict:
        """
        Return the configuration as ``{parameter name: value}`` of the one table.

        The model fields are ``model.I_M`` ...; this is what a node publishes and a bag keeps
        (``controller/configuration``), and :meth:`from_settings` reads it back.
        """
        out = {}
        for s in CONTROLLER_SETTINGS:
            if s.field.startswith('model.'):
                out[s.name] = getattr(self.model, s.field[len('model.'):])
            else:
                out[s.name] = getattr(self, s.field)
        return out

    @classmethod
    def from_settings(cls, values: dict) -> 'ControllerConfig':
        """Build from :meth:`as_settings`' mapping; unknown names raise ``DesignError``."""
        by_name = {s.name: s for s in CONTROLLER_SETTINGS}
        unknown = sorted(set(values) - set(by_name))
        if unknown:
            raise DesignError(f'unknown controller setting(s) {unknown}')
        model = {s.field[len('model.'):]: values[s.name] for s in CONTROLLER_SETTINGS
                 if s.field.startswith('model.') and s.name in values}
        fields_ = {by_name[n].field: v for n, v in values.items()
                   if not by_name[n].field.startswith('model.')}
        return cls.default(fields_.pop('mode', 'force'), model=SeaParameters.from_mapping(model),
                           **fields_)

    def replace(self, **changes):
        """Return a copy with ``changes`` (field names) applied; not validated until designed."""
        unknown = set(changes) - {f.name for f in fields(self)}
        if unknown:
            raise DesignError(f'unknown controller setting(s) {sorted(unknown)}')
        return replace(self, **changes)

    @property
    def dt(self):
        """Control period [s]."""
        return 1.0 / self.rate

    def validate(self):
        """
        Raise :class:`DesignError` naming the first invalid setting.

        The ranges are those of :data:`~sea_adrc_ros.core.settings.CONTROLLER_SETTINGS`; the
        bandwidths the variant uses must also be below the Nyquist frequency ``pi * rate``.
        """
        if self.mode not in VARIANTS:
            raise DesignError(f'mode must be one of {sorted(VARIANTS)}, got {self.mode!r}')
        if self.variant not in ALL_VARIANTS[self.mode]:
            raise DesignError(f'controller {self.variant!r} is not a {self.mode} controller; '
                              f'choose one of {list(VARIANTS[self.mode])}')
        if not isinstance(self.model, SeaParameters):
            raise DesignError('model must be SeaParameters')
        excitation_profile(self.torque_excitation)      # DesignError if it is no profile
        table = [s for s in CONTROLLER_SETTINGS if not s.field.startswith('model.')]
        for setting in table:
            try:
                setting.check(getattr(self, setting.field), self.mode)
            except SettingError as error:
                raise DesignError(str(error)) from None
        nyquist = math.pi * self.rate
        for setting in table:
            value = getattr(self, setting.field)
            if setting.below_nyquist and setting.applies(self.mode, self.variant) \
                    and value >= nyquist:
                raise DesignError(f'{setting.field} {value:g} rad/s is at or beyond the '
                                  f'Nyquist frequency {nyquist:.1f} rad/s of the '
                                  f'{self.rate:g} Hz rate')


def excitation_profile(spec):
    """
    Return the torque excitation profile of a ``torque_excitation`` value (None for none).

    Parameters
    ----------
    spec : str, number, mapping, list or Profile
        YAML/JSON text (``''`` or ``'none'``: none) or a profile spec [N m].

    Raises
    ------
    DesignError
        If it is not valid YAML or not a profile (the message names ``torque_excitation``).

    """
    import yaml                                   # only parsed once, at design time

    if spec is None or (isinstance(spec, str) and spec.strip().lower() in ('', 'none')):
        return None
    try:
        value = yaml.safe_load(spec) if isinstance(spec, str) else spec
        return value if isinstance(value, Profile) else profile_from_spec(value)
    except (yaml.YAMLError, TypeError, ValueError) as error:
        raise DesignError(f'torque_excitation: {str(error).splitlines()[0]}') from None


@dataclass
class ObserverBlock:
    """A linear observer on ``g`` and the applied torque ``u`` (see module docstring)."""

    name: str
    state_names: tuple
    estimate_names: tuple
    E_s: np.ndarray
    E_g: np.ndarray
    P_s: np.ndarray
    P_g: np.ndarray
    P_u: np.ndarray
    eso: object = None

    def estimate(self, s, g):
        return self.E_s @ s + self.E_g @ g

    def update(self, s, g, u):
        return self.P_s @ s + self.P_g @ g + self.P_u[:, 0] * u


def eso_block(eso, name) -> ObserverBlock:
    """
    Wrap a :class:`~sea_adrc_ros.core.observers.DiscreteESO` as an observer on ``g, u``.

    Outputs and non-torque inputs are looked up in ``g`` by name; the input ``tau_m`` is the
    applied torque.
    """
    model = eso.model
    Y = np.zeros((len(model.output_names), 3))
    for i, out in enumerate(model.output_names):
        Y[i, G_INDEX[out]] = 1.0
    V_g = np.zeros((len(model.input_names), 3))
    V_u = np.zeros((len(model.input_names), 1))
    for i, inp in enumerate(model.input_names):
        if inp == 'tau_m':
            V_u[i, 0] = 1.0
        else:
            V_g[i, G_INDEX[inp]] = 1.0
    E_s, E_y = eso.estimate_maps()
    P_s, P_y, P_v = eso.update_maps()
    return ObserverBlock(name, tuple(model.state_names), tuple(model.state_names), E_s,
                         E_y @ Y, P_s, P_y @ Y + P_v @ V_g, P_v @ V_u, eso)


@dataclass
class ReferenceFilter:
    """
    A discrete reference filter on this step's input: ``q = Q_g . g``.

    ``p+ = A p + B q``, ``r = C p + D q`` (force mode: ``r = N P_F(theta_L + tau_d/k)``,
    eqs 4 and 46); ``state_names`` name ``p``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    Q_g: np.ndarray
    state_names: tuple = ()

    @property
    def n(self) -> int:
        """Return the number of filter states."""
        return self.A.shape[0]


@dataclass
class Design:
    """
    The linear pieces of one controller (see the module docstring).

    ``u = K_est . xhat + K_g . g + k_r r`` with ``xhat`` the concatenated estimates of
    ``observers`` and ``r`` the output of ``reference`` (if any).
    """

    observers: list
    K_est: np.ndarray                   # (n_est,) on the concatenated estimates
    K_g: np.ndarray                     # (3,) on g = [theta_M, theta_L, setpoint]
    k_r: float = 0.0
    reference: Optional[ReferenceFilter] = None
    info: dict = field(default_factory=dict)


@dataclass
class LinearMaps:
    """
    The fused controller as one linear system (``z`` stacks observer and filter states).

    ``u = c_z . z + c_g . g``; ``xhat = E_z z + E_g g``; ``z+ = A_z z + B_g g + B_u u``.
    """

    A_z: np.ndarray
    B_g: np.ndarray
    B_u: np.ndarray
    c_z: np.ndarray
    c_g: np.ndarray
    E_z: np.ndarray
    E_g: np.ndarray


def _sea_eso_model(p, orders):
    m = state_space(p)
    return extend(m.A, m.B_u, m.B_f, m.C, orders, STATE_NAMES, ('tau_m',),
                  ('theta_m', 'theta_l'), ('f1', 'f2'), (0, 1, 0, 1))


def force_reference(cfg, k1, k2):
    """``r = N P_F(theta_L + tau_d/k)``: the filtered motor reference of eqs 4 and 46."""
    p = cfg.model
    num, den = feedforward_filter(k1, k2, cfg.feedforward_cutoff)
    A, B, C, D = discretize_filter(num, den, cfg.dt)
    Q_g = np.array([0.0, 1.0, 1.0 / p.k])
    return ReferenceFilter(A, B, p.N * C, p.N * D, Q_g, ('pf_0', 'pf_1')), k1, k2


def _model_force_law(p, k1, k2, est):
    """Eq 24 on the estimates ``est`` (names): cancel the known motor dynamics and f1."""
    b = 1.0 / p.I_M
    K = np.zeros(len(est))
    K[est.index('theta_m')] = (p.k / (p.N ** 2 * p.I_M) - k1) / b
    K[est.index('theta_l')] = -p.k / (p.N * p.I_M) / b
    K[est.index('omega_m')] = (p.C_M / p.I_M - k2) / b
    K[est.index('f1')] = -1.0 / b
    return K, k1 / b


def _design_force_ladrc(cfg):
    p = cfg.model
    b = 1.0 / p.I_M                                     # §5.1: b = 1/I_M = 190476
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    model = extend(A, [[0.0], [b]], [[0.0], [1.0]], [[1.0, 0.0]], (1,),
                   ('theta_m', 'omega_m'), ('tau_m',), ('theta_m',), ('f',))
    eso = design_eso(model, cfg.observer_bandwidth, cfg.dt, cfg.eso_form)   # eqs 6-8
    k1, k2 = chain_gains(2, cfg.control_bandwidth)                         # eq 12
    reference, k1, k2 = force_reference(cfg, k1, k2)
    # eq 9 with eq 12: u = (-f + k1 (r - x1) - k2 x2)/b
    K_est = np.array([-k1, -k2, -1.0]) / b
    return Design(observers=[eso_block(eso, 'eso')], K_est=K_est, K_g=np.zeros(3), k_r=k1 / b,
                  reference=reference, info={'b': b, 'k1': k1, 'k2': k2, 'L': eso.L_pred})


def _design_force_model_eso(cfg):
    p = cfg.model
    eso = design_eso(_sea_eso_model(p, (1, 1)), cfg.observer_bandwidth, cfg.dt, cfg.eso_form)
    k1, k2 = chain_gains(2, cfg.control_bandwidth)
    reference, k1, k2 = force_reference(cfg, k1, k2)
    K_est, k_r = _model_force_law(p, k1, k2, list(eso.model.state_names))
    return Design(observers=[eso_block(eso, 'eso')], K_est=K_est, K_g=np.zeros(3), k_r=k_r,
                  reference=reference, info={'k1': k1, 'k2': k2, 'L': eso.L_pred})


def _design_force_split_eso(cfg):
    p = cfg.model
    full = _sea_eso_model(p, (1, 1))
    blocks = []
    for j, name in enumerate(('motor_eso', 'load_eso')):   # Remark 2
        eso = design_eso(split_channel(full, j), cfg.observer_bandwidth, cfg.dt, cfg.eso_form)
        blocks.append(eso_block(eso, name))
    est = [n for b in blocks for n in b.estimate_names]
    k1, k2 = chain_gains(2, cfg.control_bandwidth)
    reference, k1, k2 = force_reference(cfg, k1, k2)
    K_est, k_r = _model_force_law(p, k1, k2, est)
    return Design(observers=blocks, K_est=K_est, K_g=np.zeros(3), k_r=k_r, reference=reference,
                  info={'k1': k1, 'k2': k2, 'L_motor': blocks[0].eso.L_pred,
                        'L_load': blocks[1].eso.L_pred})


def _design_force_dob(cfg):
    p = cfg.model
    dob = design_dob(p, cfg.q_filter_cutoff, cfg.dt)
    block = ObserverBlock('dob', dob.state_names, dob.estimate_names, dob.E_s, dob.E_g,
                          dob.P_s, dob.P_g, dob.P_u, dob)
    k1, k2 = chain_gains(2, cfg.control_bandwidth)
    reference, k1, k2 = force_reference(cfg, k1, k2)
    # u = I_M (k1 (r - th_M) - k2 w) + C_M w + k/N^2 th_M - k/N th_L - d_hat
    K_est = np.array([-1.0, p.C_M - p.I_M * k2])
    K_g = np.array([p.k / p.N ** 2 - p.I_M * k1, -p.k / p.N, 0.0])
    return Design(observers=[block], K_est=K_est, K_g=K_g, k_r=p.I_M * k1, reference=reference,
                  info={'k1': k1, 'k2': k2, 'omega_q': dob.omega_q})


def _design_position_eladrc(cfg):
    p = cfg.model
    a, b = canonical_form(p)                            # eq 25 (b = k/(N I_L I_M))
    A = np.eye(4, k=1)
    A[3, :] = -a                                        # companion form of eq 25 (eq 26)
    model = extend(A, [[0.0], [0.0], [0.0], [b]], [[0.0], [0.0], [0.0], [1.0]],
                   [[1.0, 0.0, 0.0, 0.0]], (1,),
                   ('theta_l', "theta_l'", "theta_l''", "theta_l'''"), ('tau_m',),
                   ('theta_l',), ('f',))
    eso = design_eso(model, cfg.observer_bandwidth, cfg.dt, cfg.eso_form)   # eq 27
    k = chain_gains(4, cfg.control_bandwidth)                              # eq 29
    # eq 28: u = (a0 x1 + a1 x2 + a2 x3 + a3 x4 - x5 + u0)/b, u0 = k1 (r - x1) - k2 x2 - ...
    K_est = np.concatenate([a - k, [-1.0]]) / b
    return Design(observers=[eso_block(eso, 'eso')], K_est=K_est,
                  K_g=np.array([0.0, 0.0, k[0] / b]),
                  info={'b': b, 'a': a, 'k': k, 'L': eso.L_pred})


def _design_position_generalized(cfg, orders, steady):
    """Eqs 31-45: ``u = (N_u - K_x N_x) r + K_x xhat + u_d(fhat, fhat', ...)``."""
    p = cfg.model
    m = state_space(p)
    eso = design_eso(_sea_eso_model(p, orders), cfg.observer_bandwidth, cfg.dt, cfg.eso_form)
    C_y = m.C[1:2]                                      # position output: theta_L (eq 30)
    K_x = state_feedback(m.A, m.B_u, cfg.control_bandwidth)[0]
    D = disturbance_compensation(m.A, m.B_u, m.B_f, C_y, K_x)   # D[j, i]: f_j^(i)
    N_x, N_u = reference_scaling(m.A, m.B_u, C_y)
    names = eso.model.state_names
    K_est = np.zeros(len(names))
    K_est[:4] = K_x
    available = {'f1': (0, 0), 'f2': (1, 0), "f2'": (1, 1), "f2''": (1, 2)}
    used = {}
    for name, (j, i) in available.items():
        if name in names and not (steady and i > 0):
            K_est[names.index(name)] = D[j, i]
            used[name] = D[j, i]
    needed = {(j, i) for j in range(D.shape[0]) for i in range(D.shape[1])
              if abs(D[j, i]) > 1e-12 * np.max(np.abs(D))}
    missing = needed - {available[n] for n in names if n in available}
    if missing and not steady:
        raise DesignError(f'u_d needs disturbance derivatives {sorted(missing)} that this '
                          f'observer does not estimate')
    k_sp = N_u - float(K_x @ N_x)
    return Design(observers=[eso_block(eso, 'eso')], K_est=K_est,
                  K_g=np.array([0.0, 0.0, k_sp]),
                  info={'K_x': K_x, 'u_d': used, 'u_d_all': D, 'N_x': N_x, 'N_u': N_u,
                        'L': eso.L_pred})


def _design_open_loop(cfg):
    """No observer and no law: the setpoint is the motor torque [N m] (identification)."""
    return Design(observers=[], K_est=np.zeros(0), K_g=np.array([0.0, 0.0, 1.0]),
                  info={'open_loop': True})


DESIGNS: Dict[Tuple[str, str], Callable] = {
    ('force', 'open_loop'): _design_open_loop,
    ('position', 'open_loop'): _design_open_loop,
    ('force', 'ladrc'): _design_force_ladrc,
    ('force', 'model_eso'): _design_force_model_eso,
    ('force', 'split_eso'): _design_force_split_eso,
    ('force', 'dob'): _design_force_dob,
    ('position', 'eladrc'): _design_position_eladrc,
    ('position', 'gpio'): lambda cfg: _design_position_generalized(cfg, (1, 3), False),
    ('position', 'gpio_steady'): lambda cfg: _design_position_generalized(cfg, (1, 3), True),
    ('position', 'model_eso'): lambda cfg: _design_position_generalized(cfg, (1, 1), True),
}


from .tdc import design_force_tdc  # noqa: E402 (tdc builds on this module's Design)

DESIGNS[('force', 'tdc')] = design_force_tdc


MATCHING_STATES = ('f1', 'f', 'q_u', 'tau_m[k-1]')
"""The state a bumpless switch adjusts so the torque carries over, first present wins: the
disturbance estimate (model-based ESOs' ``f1``, LADRC's/ELADRC's ``f``), the DOB's filtered
torque ``Q u`` or TDC's remembered torque; each enters the law like a torque offset and is
re-estimated by the observer, so the difference of the two laws fades in at its bandwidth."""

PRIOR_STD = {'theta': 1e-6, "f2''": 1e-3, "f2'": 1e-3, 'f': 1e3, 'omega': 10.0}
"""Standard deviations of the soft rows of :meth:`SeaController.physical_vector` (SI): the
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


class SeaController:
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

    # -- the physical state: engage, stop, bumpless switch -----------------------------------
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

    def _prepare_match(self, other: 'SeaController'):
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

    def transfer_state_from(self, other: 'SeaController', match_torque: bool = True):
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
