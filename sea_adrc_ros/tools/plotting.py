"""Paper-style figures (PNG): tracking, control signal, disturbance against its estimate."""
import numpy as np

from sea_adrc_ros.core.errors import output_file
from sea_adrc_ros.tools.analysis import CLOCK, divergence_time

__all__ = ['plot_runs', 'divergence_time', 'plot_bode', 'plot_sweep', 'save_figure']


def save_figure(fig, path, dpi, what='figure'):
    """
    Save ``fig`` as ``path`` whole or not at all, and close it.

    Through :func:`~sea_adrc_ros.core.errors.output_file`: a full disk ends in one line
    naming ``path`` (``what`` names its flag, ``'--plot'``), and no partial PNG is left.
    """
    from matplotlib import pyplot as plt
    try:
        with output_file(path, what) as temporary:
            fig.savefig(temporary, dpi=dpi)
    finally:
        plt.close(fig)


def plot_runs(runs, path, title=None, what='figure'):
    """
    Draw several runs of one scenario on shared axes and save a PNG.

    The time axis is each run's ``t`` (a loaded bag's runs from its first sample); a run's
    divergence is judged by :func:`~sea_adrc_ros.tools.analysis.divergence_time`.

    Parameters
    ----------
    runs : list of RunRecord
        :class:`~sea_adrc_ros.core.record.RunRecord` of one scenario: each is drawn with its
        label, controlled output (spring torque [N m] or load angle [rad]), setpoint, motor
        torque [N m], true load torque and load-torque estimate ``I_L f2_hat`` [N m]. A run
        that diverges is drawn clipped to the others' range and labelled with its
        divergence time.
    path : str or Path
        Output PNG.
    title : str, optional
        Title of the top axes (default: by ``mode``).
    what : str
        How a write error names the file (``'--plot'``; default ``'figure'``).

    Returns
    -------
    dict
        What the figure shows: ``time_range`` (the x limits [s]), ``labels`` (the legend of
        the tracking axes) and ``clock`` (the runs' clock, None for offline runs).

    Raises
    ------
    ValueError
        If the runs were stamped by different clocks (sim time and wall clock): their time
        axes do not compare, each clock needs its own figure.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    clocks = {r.configuration.get(CLOCK) for r in runs}
    if len(clocks) > 1:
        raise ValueError('runs on different clocks (' + ', '.join(sorted(map(str, clocks)))
                         + ') cannot share a time axis: plot each clock in its own figure')
    clock = clocks.pop() if clocks else None
    runs = [_series(r) for r in runs]
    mode = runs[0]['mode']
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    ax_track, ax_u, ax_d = axes
    first = runs[0]
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    ax_track.plot(first['t'], first['setpoint'], 'k--', lw=1.2, label='setpoint')
    ax_d.plot(first['t'], first['tau_load'], 'k', lw=1.5, label='true τL')
    good = {'track': [first['setpoint']], 'u': [], 'd': [first['tau_load']]}
    for i, run in enumerate(runs):
        color = colors[i % len(colors)]
        t_div = divergence_time(run['t'], run['output'], run['tau_m'])
        label = run['label'] + (f' (diverged at {t_div:.2f} s)' if t_div is not None else '')
        ax_track.plot(run['t'], run['output'], lw=1.2, color=color, label=label)
        ax_u.plot(run['t'], run['tau_m'], lw=1.0, color=color, label=label)
        estimate = run.get('tau_load_estimate')
        has_estimate = estimate is not None and np.any(np.isfinite(estimate))
        if has_estimate:
            ax_d.plot(run['t'], estimate, lw=1.0, ls='--', color=color,
                      label=f"{run['label']} estimate")
        if t_div is None:
            good['track'].append(run['output'])
            good['u'].append(run['tau_m'])
            if has_estimate:
                good['d'].append(estimate)
    ax_track.set_ylabel('spring torque [N m]' if mode == 'force' else 'load angle [rad]')
    ax_track.set_title(title or ('Interaction torque k(θM/N − θL)' if mode == 'force'
                                 else 'Load angle θL'))
    ax_u.set_ylabel('motor torque τM [N m]')
    ax_u.set_title('Control signal')
    ax_d.set_ylabel('load torque [N m]')
    ax_d.set_xlabel('time [s]' if clock is None
                    else f'time since the first sample [s] ({clock})')
    ax_d.set_title('External load disturbance and its estimate (I_L·f̂2)')
    _limits(ax_track, good['track'], robust=False)
    _limits(ax_u, good['u'] or [first['tau_m']], robust=True)
    _limits(ax_d, good['d'], robust=False)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc='best', fontsize=8)
    shown = {'time_range': tuple(float(x) for x in ax_d.get_xlim()),
             'labels': [text.get_text() for text in ax_track.get_legend().get_texts()],
             'clock': clock}
    fig.tight_layout()
    save_figure(fig, path, 110, what)
    return shown


def _series(record):
    """Return the arrays one run contributes to the figure."""
    c = record.columns
    return {'label': record.label, 'mode': record.mode, 't': c['t'], 'output': record.output,
            'setpoint': c['setpoint'], 'tau_m': c['tau_m'], 'tau_load': c['tau_load'],
            'tau_load_estimate': record.load_torque_estimate}


def _limits(ax, series, robust):
    """Y range from ``series``; with ``robust``, clip short spikes to the 0.5-99.5 % band."""
    values = np.concatenate([np.asarray(s)[np.isfinite(s)] for s in series])
    if values.size == 0:
        return
    lo, hi = values.min(), values.max()
    if robust:
        p_lo, p_hi = np.percentile(values, [0.5, 99.5])
        if p_hi > p_lo and (hi - lo) > 5 * (p_hi - p_lo):
            ax.text(0.99, 0.02, f'spikes clipped: range [{lo:.3g}, {hi:.3g}] N m',
                    transform=ax.transAxes, ha='right', va='bottom', fontsize=7)
            lo, hi = p_lo, p_hi
    margin = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1.0) * 0.1
    ax.set_ylim(lo - margin, hi + margin)


def _db(values):
    return 20.0 * np.log10(np.maximum(np.abs(values), 1e-300))


def plot_bode(curves, path, title=None, mode='force', what='figure'):
    """
    Draw the predicted loops' Bode plots and save a PNG.

    Parameters
    ----------
    curves : dict of str -> dict
        Per variant, :func:`~sea_adrc_ros.core.lti.frequency_responses`: ``omega`` [rad/s],
        ``loop_gain``, ``sensitivity``, ``complementary``, ``noise_to_torque_m``/``_l``
        [N m/rad] and, in force mode, ``impedance`` [N m/rad].
    path : str or Path
        Output PNG.
    title : str, optional
        Figure title.
    mode : {'force', 'position'}
        Force mode adds the impedance magnitude and phase.
    what : str
        How a write error names the file (``'--plot'``; default ``'figure'``).

    Returns
    -------
    list of str
        The panel titles, top to bottom.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    panels = ['|L| [dB], loop broken at the motor torque', 'phase of L [deg]',
              '|S| and |T| [dB] (S solid, T dashed)',
              '|noise -> torque| [dB re 1 N m/rad] (θM solid, θL dashed)']
    if mode == 'force':
        panels += ['|Z| = |τ_spring / θL| [dB re 1 N m/rad], τ_d = 0', 'phase of Z [deg]']
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 2.3 * len(panels)), sharex=True)
    colors = plt.rcParams['axes.prop_cycle'].by_key()['color']
    for i, (variant, c) in enumerate(curves.items()):
        color = colors[i % len(colors)]
        w = c['omega']
        axes[0].semilogx(w, _db(c['loop_gain']), color=color, label=variant)
        axes[1].semilogx(w, np.degrees(np.unwrap(np.angle(c['loop_gain']))), color=color)
        axes[2].semilogx(w, _db(c['sensitivity']), color=color)
        axes[2].semilogx(w, _db(c['complementary']), '--', color=color)
        for key, style in (('noise_to_torque_m', '-'), ('noise_to_torque_l', '--')):
            if np.max(np.abs(c[key])) > 1e-9:      # a variant that ignores an angle: none
                axes[3].semilogx(w, _db(c[key]), style, color=color)
        if mode == 'force' and 'impedance' in c:
            axes[4].semilogx(w, _db(c['impedance']), color=color)
            axes[5].semilogx(w, np.degrees(np.angle(c['impedance'])), color=color)
    axes[0].axhline(0.0, color='k', lw=0.6)
    for ax, name in zip(axes, panels):            # magnitudes: 120 dB below the top
        if ax.lines and not name.startswith('phase'):
            top = max(np.nanmax(line.get_ydata()) for line in ax.lines)
            bottom = min(np.nanmin(line.get_ydata()) for line in ax.lines)
            ax.set_ylim(max(bottom, top - 120.0) - 5.0, top + 5.0)
    for ax, name in zip(axes, panels):
        ax.set_title(name, fontsize=9)
        ax.grid(True, which='both', alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel('frequency [rad/s] (up to Nyquist)')
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    save_figure(fig, path, 90, what)
    return panels


def plot_sweep(rows, sweeps, variants, keys, path, title=None, what='figure'):
    """
    Draw heat maps (two swept names) or lines (one) of ``keys`` per variant; save a PNG.

    Parameters
    ----------
    rows : list of dict
        One per combination and variant: the swept names, ``variant`` and the flat result
        keys (:func:`~sea_adrc_ros.tools.analyze.flat_row`).
    sweeps : list of (str, list)
        The swept names and values; the first two are the axes, further ones are fixed at
        their first value.
    variants : list of str
        One column of panels each.
    keys : list of str
        One row of panels each.
    path : str or Path
        Output PNG.
    title : str, optional
        Figure title.
    what : str
        How a write error names the file (``'--plot'``; default ``'figure'``).

    Returns
    -------
    int
        The number of panels drawn.

    """
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    def number(value):
        """Return a cell as a float: a bool as 0/1, None or text as NaN."""
        return float(value) if isinstance(value, (bool, int, float)) else np.nan

    fixed = {name: values[0] for name, values in sweeps[2:]}
    rows = [r for r in rows if all(r[n] == v for n, v in fixed.items())]
    fig, axes = plt.subplots(len(keys), len(variants), squeeze=False,
                             figsize=(4.2 * len(variants), 3.2 * len(keys)))
    x_name, x_values = sweeps[0]
    for j, variant in enumerate(variants):
        mine = [r for r in rows if r['variant'] == variant]
        for i, key in enumerate(keys):
            ax = axes[i][j]
            if len(sweeps) == 1:
                ax.plot([r[x_name] for r in mine], [number(r.get(key)) for r in mine], 'o-')
                ax.set_xlabel(x_name)
                ax.set_ylabel(key)
            else:
                y_name, y_values = sweeps[1]
                table = np.full((len(y_values), len(x_values)), np.nan)
                for r in mine:
                    table[y_values.index(r[y_name]), x_values.index(r[x_name])] = \
                        number(r.get(key))
                image = ax.imshow(table, origin='lower', aspect='auto', cmap='viridis')
                ax.set_xticks(range(len(x_values)))
                ax.set_xticklabels([f'{v:g}' if isinstance(v, float) else v
                                    for v in x_values], rotation=90, fontsize=6)
                ax.set_yticks(range(len(y_values)))
                ax.set_yticklabels([f'{v:g}' if isinstance(v, float) else v
                                    for v in y_values], fontsize=6)
                ax.set_xlabel(x_name)
                ax.set_ylabel(y_name)
                fig.colorbar(image, ax=ax)
            ax.set_title(f'{variant}: {key}', fontsize=9)
    if title:
        fig.suptitle(title + (f' ({fixed})' if fixed else ''))
    fig.tight_layout()
    save_figure(fig, path, 80, what)
    return len(keys) * len(variants)
