"""Paper-style figures (PNG): tracking, control signal, disturbance against its estimate."""
import math

import numpy as np

__all__ = ['plot_runs']


def plot_runs(runs, path, title=None):
    """Draw several runs of one scenario on shared axes and save a PNG.

    Parameters
    ----------
    runs : list of dict
        Each with ``label``, ``mode`` ('force' | 'position') and arrays ``t``, ``output``
        (spring torque [N m] or load angle [rad]), ``setpoint``, ``tau_m`` [N m],
        ``tau_load`` [N m] and optionally ``tau_load_estimate`` [N m].
    path : str or Path
        Output PNG.
    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    mode = runs[0]['mode']
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax_track, ax_u, ax_d = axes
    first = runs[0]
    ax_track.plot(first['t'], first['setpoint'], 'k--', lw=1.2, label='setpoint')
    for run in runs:
        ax_track.plot(run['t'], run['output'], lw=1.2, label=run['label'])
        ax_u.plot(run['t'], run['tau_m'], lw=1.0, label=run['label'])
    ax_track.set_ylabel('spring torque [N m]' if mode == 'force' else 'load angle [rad]')
    ax_track.set_title(title or ('Interaction torque k(θM/N − θL)' if mode == 'force'
                                 else 'Load angle θL'))
    ax_u.set_ylabel('motor torque τM [N m]')
    ax_u.set_title('Control signal')
    _robust_limits(ax_u, [run['tau_m'] for run in runs])
    ax_d.plot(first['t'], first['tau_load'], 'k', lw=1.5, label='true τL')
    for run in runs:
        estimate = run.get('tau_load_estimate')
        if estimate is not None and np.any(np.isfinite(estimate)):
            ax_d.plot(run['t'], estimate, lw=1.0, ls='--', label=f"{run['label']} estimate")
    ax_d.set_ylabel('load torque [N m]')
    ax_d.set_xlabel('time [s]')
    ax_d.set_title('External load disturbance and its estimate (I_L·f̂2)')
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _robust_limits(ax, series):
    """Clip the y range to the 0.5-99.5 % band when a short spike would flatten the rest."""
    values = np.concatenate([np.asarray(s)[np.isfinite(s)] for s in series])
    if values.size == 0:
        return
    lo, hi = np.percentile(values, [0.5, 99.5])
    full_lo, full_hi = values.min(), values.max()
    if hi > lo and (full_hi - full_lo) > 5 * (hi - lo):
        margin = 0.2 * (hi - lo)
        ax.set_ylim(lo - margin, hi + margin)
        ax.text(0.99, 0.02, f'spikes clipped: range [{full_lo:.3g}, {full_hi:.3g}] N m',
                transform=ax.transAxes, ha='right', va='bottom', fontsize=7)
    elif not math.isfinite(full_hi - full_lo):
        return
