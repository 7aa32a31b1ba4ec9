"""
Time-delay control (TDC) of the motor angle: the force baseline of the paper's ref 20.

TDC (Youcef-Toumi & Ito 1990; Hsia & Gao 1990) writes the motor channel as
``Mbar theta_M'' + H = tau`` with a constant ``Mbar`` [kg m^2] and everything else (spring,
damping, load, model error, disturbances) lumped into ``H``, and estimates ``H`` from the
last sample: ``H_hat(t) = tau(t - L) - Mbar theta_M''(t - L)``. With the desired dynamics
``u0`` the law is::

    tau(t) = tau(t - L) - Mbar theta_M''_hat(t - L) + Mbar u0(t)

Here ``L = dt`` (one control period) and, as for every force variant of the paper (eqs 4,
9-12, 46), ``u0 = k1 (r - theta_M) - k2 theta_M'`` with ``k1 = omega_c^2``, ``k2 = 2
omega_c`` and ``r = N P_F(theta_L + tau_d/k)`` the filtered motor reference. Without the
delay (``H_hat = H``) and with ``Mbar`` the true motor inertia the motor loop is eq 11,
``theta_M'' = u0``, the nominal loop ``P_F`` inverts.

Derivatives, from the measured motor angle only (no observer, no model):

* acceleration at ``t - L``: the second difference of the last three samples,
  ``(theta_M[k] - 2 theta_M[k-1] + theta_M[k-2]) / dt^2``. It is the *central* difference
  at ``t_(k-1) = t - L`` (error ``O(dt^2)`` for a smooth angle, against ``O(dt)`` for any
  two-sample estimate), so ``tau(t - L)`` and the acceleration estimate describe the same
  instant; it is the estimate of the TDC literature. Under a zero-order-held torque it is
  the triangular average of the acceleration over ``[t - 2L, t]``, i.e. for a pure inertia
  ``I`` it equals ``(tau[k-1] + tau[k-2]) / (2 I)``: TDC's discrete loop then has the pair
  of fast poles ``z^2 - (1 - m/2) z + m/2 = 0`` with ``m = Mbar/I``, stable for
  ``0 < m < 2`` (the classic TDC condition ``|1 - Mbar/M| < 1``). The PD narrows it to
  ``m < 2 - 4 omega_c dt`` (to first order), and on the SEA ``I`` is the motor's ``I_M``
  alone (the spring decouples the load within a period): a ``Mbar`` sized as the rigid-body
  inertia ``I_M + I_L/N^2`` (11.71 ``I_M`` for Table 1) makes the loop unstable, which is
  the paper's "does not converge" (docs/controllers.md, time-delay control).
* velocity at ``t``: the backward difference ``(theta_M[k] - theta_M[k-1]) / dt`` (a
  half-sample lag, 0.29 deg of phase at omega_c = 10 rad/s and 1 kHz, against a 1.8x larger
  noise gain for the second-order backward difference).

The memory is one linear :class:`~sea_adrc_ros.core.pieces.ObserverBlock` on the
measured angle and the *applied* torque (through ``P_u``), so saturation and the rate limit
act on what TDC remembers as ``tau(t - L)`` (anti-windup), as the ESOs see the applied
torque. Its three states carry the last two angles, written as what they predict::

    theta_m      = 2 theta_M[k-1] - theta_M[k-2]       constant-velocity prediction of theta_M[k]
    omega_m      = (theta_M[k-1] - theta_M[k-2]) / dt  the last velocity estimate
    tau_m[k-1]   = the torque applied over the last period

so that the acceleration at ``t - L`` is the one-step prediction error, ``alpha = (theta_M[k]
- theta_m) / dt^2`` (the same second difference), and the states are named like an ESO's
``x[k|k-1]`` (``theta_m``, ``omega_m``): a bumpless swap from an ESO variant takes them over
instead of starting from zero angles (a zero memory at ``theta_M = 2.5 rad`` commands about
-13 N m in ``force_nominal``). ``tau_m[k-1]`` has no counterpart in an ESO: a swap takes the
last applied torque.

References
----------
Chen, Hu & Gao (2021), §3.1 (eqs 5, 9-12), §5.1 (eq 46 and the remark that the TDC of ref 20
"does not converge" with Table 1).
K. Youcef-Toumi and O. Ito (1990), "A time delay controller for systems with unknown
dynamics", ASME J. Dyn. Syst. Meas. Control 112(1): 133-142.
T. C. S. Hsia and L. S. Gao (1990), "Robot manipulator control using decentralized linear
time-invariant time-delayed joint controllers", Proc. IEEE ICRA, 2070-2075.
S. Kim and J. Bae (2017), "Force-mode control of rotary series elastic actuators in a lower
extremity exoskeleton using model-inverse time delay control", IEEE/ASME Trans.
Mechatronics 22(3): 1392-1400 (the paper's ref 20, as far as its text identifies it).

"""
import math

import numpy as np

from .design import DesignError
from .laws import chain_gains
from .pieces import Design, force_reference, ObserverBlock

__all__ = ['design_force_tdc', 'STATE_NAMES', 'ESTIMATE_NAMES']

STATE_NAMES = ('theta_m', 'omega_m', 'tau_m[k-1]')
"""The TDC memory ``s``: predicted angle [rad], velocity [rad/s], last applied torque [N m]."""

ESTIMATE_NAMES = ('h_hat', 'alpha_m', 'omega_m')
"""``H_hat`` [N m], the acceleration at ``t - L`` [rad/s^2], the velocity at ``t`` [rad/s]."""


def design_force_tdc(cfg) -> Design:
    """
    Design the force-mode time-delay controller ``tdc`` as linear pieces.

    ``tau[k] = H_hat[k] + Mbar (k1 (r[k] - theta_M[k]) - k2 omega_M[k])`` with
    ``H_hat[k] = tau[k-1] - Mbar alpha_M[k]`` (see the module docstring for the estimates).

    Parameters
    ----------
    cfg : ControllerConfig
        Force mode; uses ``tdc_inertia`` (``Mbar`` [kg m^2], > 0), ``control_bandwidth``
        (``omega_c`` [rad/s]), ``feedforward_cutoff`` (``P_F``, eq 46), ``rate`` [Hz] and,
        from the controller's model, only ``N`` and ``k`` (eq 4's force-to-angle map).

    Returns
    -------
    Design
        One :class:`ObserverBlock` ``'tdc'`` (states :data:`STATE_NAMES`, estimates
        :data:`ESTIMATE_NAMES`), the force reference filter of eqs 4 and 46 and the law
        ``u = K_est . xhat + K_g . g + k_r r``.

    Raises
    ------
    DesignError
        If ``tdc_inertia`` is not a finite number > 0.

    """
    mbar = cfg.tdc_inertia
    if isinstance(mbar, bool) or not isinstance(mbar, (int, float)) \
            or not (math.isfinite(mbar) and mbar > 0.0):
        raise DesignError(f'tdc_inertia must be a finite number > 0 [kg m^2], got {mbar!r}')
    mbar = float(mbar)
    dt = cfg.dt
    k1, k2 = chain_gains(2, cfg.control_bandwidth)                   # eq 12
    reference, k1, k2 = force_reference(cfg, k1, k2)                # eqs 4, 46
    # s = [theta_m, omega_m, tau[k-1]] (module docstring); g = [theta_M[k], theta_L[k], tau_d]
    # e = theta_M[k] - theta_m = theta_M[k] - 2 theta_M[k-1] + theta_M[k-2]
    # alpha = e / dt^2                         acceleration at t - L (central difference)
    # omega = e / dt + omega_m                 = (theta_M[k] - theta_M[k-1]) / dt
    # h_hat = tau[k-1] - Mbar alpha            H at t - L
    E_s = np.array([[mbar / dt ** 2, 0.0, 1.0],
                    [-1.0 / dt ** 2, 0.0, 0.0],
                    [-1.0 / dt, 1.0, 0.0]])
    E_g = np.array([[-mbar / dt ** 2, 0.0, 0.0],
                    [1.0 / dt ** 2, 0.0, 0.0],
                    [1.0 / dt, 0.0, 0.0]])
    # theta_m+ = 2 theta_M[k] - theta_M[k-1] = 2 theta_M[k] - theta_m + dt omega_m
    # omega_m+ = (theta_M[k] - theta_M[k-1]) / dt = omega;  tau[k-1]+ = u (applied)
    P_s = np.array([[-1.0, dt, 0.0],
                    [-1.0 / dt, 1.0, 0.0],
                    [0.0, 0.0, 0.0]])
    P_g = np.array([[2.0, 0.0, 0.0],
                    [1.0 / dt, 0.0, 0.0],
                    [0.0, 0.0, 0.0]])
    P_u = np.array([[0.0], [0.0], [1.0]])
    block = ObserverBlock(name='tdc', state_names=STATE_NAMES, estimate_names=ESTIMATE_NAMES,
                          E_s=E_s, E_g=E_g, P_s=P_s, P_g=P_g, P_u=P_u)
    # tau = h_hat + Mbar (k1 (r - theta_M) - k2 omega)
    K_est = np.array([1.0, 0.0, -mbar * k2])
    K_g = np.array([-mbar * k1, 0.0, 0.0])
    return Design(observers=[block], K_est=K_est, K_g=K_g, k_r=mbar * k1, reference=reference,
                  info={'k1': k1, 'k2': k2, 'tdc_inertia': mbar, 'L': dt})
