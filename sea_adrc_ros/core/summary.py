"""Human-readable summary of a controller design: gains, u_d, N_x/N_u, eigenvalues."""
import numpy as np

from .controllers import SeaController
from .settings import EXCITATION_VARIANTS

__all__ = ['design_summary']


def _fmt(values):
    return '[' + ', '.join(f'{v:.6g}' for v in np.ravel(values)) + ']'


def design_summary(controller: SeaController) -> str:
    """Describe what was designed for ``controller`` (one block of text)."""
    cfg = controller.config
    d = controller.design
    lines = [f'{cfg.mode} {cfg.variant} at {cfg.rate:g} Hz: omega_o {cfg.observer_bandwidth:g}, '
             f'omega_c {cfg.control_bandwidth:g} rad/s, ESO form {cfg.eso_form}']
    for block in d.observers:
        eso = block.eso
        if hasattr(eso, 'L_pred'):
            lines.append(f'  {block.name}: states {", ".join(eso.model.state_names)}; outputs '
                         f'{", ".join(eso.model.output_names)}')
            for j, out in enumerate(eso.model.output_names):
                lines.append(f'    L_pred[:, {out}] = {_fmt(eso.L_pred[:, j])}')
            z = np.exp(-cfg.observer_bandwidth * cfg.dt)
            lines.append(f'    eig(Phi - L C) within {np.max(np.abs(eso.eigenvalues - z)):.2g} '
                         f'of exp(-omega_o dt) = {z:.6f}')
        elif cfg.variant == 'tdc':
            lines.append(f'  {block.name}: time-delay control, Mbar {cfg.tdc_inertia:.6g} '
                         f'kg m^2, L = {cfg.dt:g} s')
        else:
            lines.append(f'  {block.name}: DOB, Q-filter {cfg.q_filter_cutoff:g} rad/s')
    info = d.info
    for key in ('b', 'k1', 'k2', 'a', 'k', 'K_x', 'N_x', 'N_u'):
        if key in info:
            lines.append(f'  {key} = {_fmt(info[key])}')
    if 'u_d' in info:
        lines.append('  u_d = ' + ' + '.join(f'({v:.6g}) {name}_hat'
                                             for name, v in info['u_d'].items()))
    if cfg.variant in EXCITATION_VARIANTS:       # SeaController checks no loop for these
        lines.append('  open loop: the setpoint is the motor torque, no closed loop to check')
    else:
        lines.append('  nominal closed-loop spectral radius '
                     f'{controller.nominal_spectral_radius:.6f}')
    return '\n'.join(lines)
