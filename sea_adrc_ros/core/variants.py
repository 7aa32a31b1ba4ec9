"""
The variant table: each controller of the paper as a design from its configuration.

Every variant is a *design* (``_design_<mode>_<variant>``, and
:func:`~sea_adrc_ros.core.tdc.design_force_tdc`) that returns the linear pieces of
:mod:`~sea_adrc_ros.core.pieces`: observer blocks, an optional reference filter and a static
law. :data:`DESIGNS` maps ``(mode, variant)`` to its design;
:class:`~sea_adrc_ros.core.controllers.SeaController` builds from it.
"""
from typing import Callable, Dict, Tuple

import numpy as np

from .design import DesignError
from .laws import (chain_gains, design_dob, disturbance_compensation, reference_scaling,
                   state_feedback)
from .model import canonical_form, STATE_NAMES, state_space
from .observers import design_eso, extend, split_channel
from .pieces import Design, eso_block, force_reference, ObserverBlock
from .tdc import design_force_tdc

__all__ = ['DESIGNS']


def _sea_eso_model(p, orders):
    m = state_space(p)
    return extend(m.A, m.B_u, m.B_f, m.C, orders, STATE_NAMES, ('tau_m',),
                  ('theta_m', 'theta_l'), ('f1', 'f2'), (0, 1, 0, 1))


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
    ('force', 'tdc'): design_force_tdc,
}
