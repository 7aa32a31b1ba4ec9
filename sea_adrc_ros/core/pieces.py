"""
The linear pieces a variant's design returns, and the fused controller they make.

- observer blocks (:class:`ObserverBlock`: ESOs, the DOB, TDC's memory), each with
  ``xhat = E_s s + E_g g`` and ``s+ = P_s s + P_g g + P_u u``, where ``g = [theta_M,
  theta_L, setpoint]`` is this step's input and ``u`` the torque actually applied (observer
  anti-windup);
- an optional reference filter (:class:`ReferenceFilter`; force mode:
  ``r = N P_F (theta_L + tau_d/k)``, eqs 4, 46, :func:`force_reference`);
- a static law ``u = K_est xhat + k_r r + K_g g`` (:class:`Design`).

:class:`~sea_adrc_ros.core.controllers.SeaController` fuses them into :class:`LinearMaps`.
The designs themselves are in :mod:`~sea_adrc_ros.core.variants` and
:mod:`~sea_adrc_ros.core.tdc`.
"""
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .laws import discretize_filter, feedforward_filter

__all__ = ['G_INDEX', 'ObserverBlock', 'eso_block', 'ReferenceFilter', 'Design', 'LinearMaps',
           'force_reference']

G_INDEX = {'theta_m': 0, 'theta_l': 1, 'setpoint': 2}
"""Positions of the signals in this step's input vector ``g``."""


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


def force_reference(cfg, k1, k2):
    """``r = N P_F(theta_L + tau_d/k)``: the filtered motor reference of eqs 4 and 46."""
    p = cfg.model
    num, den = feedforward_filter(k1, k2, cfg.feedforward_cutoff)
    A, B, C, D = discretize_filter(num, den, cfg.dt)
    Q_g = np.array([0.0, 1.0, 1.0 / p.k])
    return ReferenceFilter(A, B, p.N * C, p.N * D, Q_g, ('pf_0', 'pf_1')), k1, k2
