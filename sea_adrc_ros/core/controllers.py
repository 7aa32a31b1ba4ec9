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
"""
from dataclasses import dataclass, field, fields, replace
import math
from typing import Callable, Dict, Optional, Tuple

import numpy as np

from .design import DesignError, zoh
from .laws import (chain_gains, design_dob, discretize_filter, disturbance_compensation,
                   feedforward_filter, reference_scaling, state_feedback)
from .model import canonical_form, STATE_NAMES, state_space
from .observers import design_eso, extend, split_channel
from .params import SeaParameters
from .settings import CONTROLLER_SETTINGS, PAPER_BANDWIDTHS, SettingError, VARIANTS

__all__ = ['ControllerConfig', 'SeaController', 'make_controller', 'VARIANTS', 'DesignError',
           'Design', 'ReferenceFilter', 'LinearMaps',
           'PAPER_BANDWIDTHS']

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
        One of ``VARIANTS[mode]``.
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
        if self.variant not in VARIANTS[self.mode]:
            raise DesignError(f'controller {self.variant!r} is not a {self.mode} controller; '
                              f'choose one of {list(VARIANTS[self.mode])}')
        if not isinstance(self.model, SeaParameters):
            raise DesignError('model must be SeaParameters')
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


DESIGNS: Dict[Tuple[str, str], Callable] = {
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
        self._check_nominal_stability()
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
        """Zero every observer and filter state and the torque history."""
        self._buf = np.zeros(self._n_z + 4)          # [z, theta_M, theta_L, setpoint, u]
        self._out = np.zeros(self._n_e + self._n_z)  # [xhat, z+], written in place by step
        self._head = self._buf[:self._n_z + 3]       # [z, g]: what u depends on
        self._stored = self._buf[:self._n_z]
        self._next = self._out[self._n_e:]
        self.last_torque = 0.0
        self.unsaturated_torque = 0.0
        self.saturated = False
        self.steps = 0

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
        self.unsaturated_torque = u
        cfg = self.config
        limit = cfg.torque_limit
        limited = min(max(u, -limit), limit)
        if cfg.torque_rate_limit != math.inf:
            du = cfg.torque_rate_limit * self.dt
            limited = min(max(limited, self.last_torque - du), self.last_torque + du)
        self.saturated = limited != u
        buf[n + 3] = limited if applied is None else applied
        np.matmul(self._W, buf, out=self._out)       # [xhat; z+], no allocation
        self._stored[:] = self._next
        self.last_torque = limited if applied is None else applied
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

    def transfer_state_from(self, other: 'SeaController'):
        """Take over ``other``'s states where names match, and its last torque (bumpless)."""
        theirs = dict(zip(other.state_names, other.state))
        for i, name in enumerate(self.state_names):
            if name in theirs:
                self._buf[i] = theirs[name]
        self._buf[self._n_z:] = other._buf[other._n_z:]
        self.last_torque = other.last_torque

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
