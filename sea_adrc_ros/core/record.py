"""
One closed-loop run, whoever produced it: the offline runner, the ROS run logger or a bag.

A :class:`RunRecord` holds per-sample columns (:data:`COLUMNS`, SI units), the controller's
estimates, and what the run was: mode, variant, rate, the controller's model and the times of
its disturbance events. Everything a tool derives from a run is defined here once:

- the controlled output (:attr:`RunRecord.output`);
- the external load torque estimate ``I_L f2_hat`` with the controller's own ``I_L``
  (:func:`load_torque_estimate`);
- the metric window (:meth:`RunRecord.metric_window`): one rule for every producer;
- the truth-to-column mapping (:data:`TRUTH_COLUMNS`);
- the control noise ``RMS(u - u_clean)`` (:func:`control_noise_rms`) when the record holds the
  torque of its noise-free twin (:attr:`RunRecord.clean_torque`);
- the CSV (:func:`write_csv`), so ``sea_sim`` and ``sea_bringup`` write the same header.

Designed for ``K`` actuators per node: a record is one actuator's run; a node with several
actuators produces one record per actuator (``label`` names it).
"""
import csv
from dataclasses import dataclass, field
import math
from typing import Dict, NamedTuple, Optional, Sequence

import numpy as np

from .metrics import compute_metrics, step_time
from .params import SeaParameters

__all__ = ['Column', 'COLUMNS', 'COLUMN_NAMES', 'TRUTH_COLUMNS', 'CSV_HEADER', 'RunRecord',
           'load_torque_estimate', 'controlled_output', 'metric_window', 'write_csv',
           'empty_columns', 'control_noise_rms', 'CONTROL_NOISE_METRIC']

CONTROL_NOISE_METRIC = 'control_noise_rms'
"""Metric key of ``RMS(u - u_clean)`` [N m]: the noise part of the motor torque."""


class Column(NamedTuple):
    """A per-sample column: name, unit and meaning."""

    name: str
    unit: str
    description: str


COLUMNS = (
    Column('t', 's', 'sample time (the stamp of the measurement pair)'),
    Column('theta_m', 'rad', 'true motor angle, motor side of the gearbox (simulation)'),
    Column('theta_l', 'rad', 'true load angle (simulation)'),
    Column('tau_m', 'N m', 'motor torque applied over the period after the sample'),
    Column('setpoint', 'N m | rad', 'tau_d (force mode) or load-angle reference (position)'),
    Column('tau_spring', 'N m', 'true spring torque k (theta_m/N - theta_l) (simulation)'),
    Column('tau_load', 'N m', 'true external load torque (simulation)'),
    Column('theta_m_meas', 'rad', 'measured motor angle (what the controller saw)'),
    Column('theta_l_meas', 'rad', 'measured load angle (what the controller saw)'),
    Column('omega_m', 'rad/s', 'true motor velocity (simulation)'),
    Column('omega_l', 'rad/s', 'true load velocity (simulation)'),
    Column('f1_true', 'rad/s^2', 'true motor-side disturbance as an acceleration (simulation)'),
    Column('f2_true', 'rad/s^2', 'true load-side disturbance tau_L/I_L (simulation)'),
)
"""The per-sample columns of every run, in CSV order."""

COLUMN_NAMES = tuple(c.name for c in COLUMNS)

TRUTH_COLUMNS = {'theta_m': 'theta_m', 'theta_l': 'theta_l', 'omega_m': 'omega_m',
                 'omega_l': 'omega_l', 'tau_spring': 'tau_spring', 'tau_load': 'tau_load',
                 'f1': 'f1_true', 'f2': 'f2_true'}
"""Names of :meth:`SeaPlant.truth` (and of ``plant/true_state``) -> column names."""

CSV_HEADER = ('controller',) + COLUMN_NAMES + ('tau_load_estimate',)
"""The one CSV header: a ``controller`` column, :data:`COLUMNS`, the load-torque estimate."""


def empty_columns(steps: int) -> Dict[str, np.ndarray]:
    """Return every column as ``steps`` NaNs."""
    return {name: np.full(steps, np.nan) for name in COLUMN_NAMES}


def load_torque_estimate(estimate_names: Sequence[str], estimates, model: SeaParameters):
    """
    Return the controller's estimate of the external load torque ``I_L f2_hat`` [N m].

    ``tau_load_hat`` when the controller published it (computed with its own model), else
    ``I_L f2_hat`` with ``model`` (the controller's model); NaN if neither is known.
    """
    names = list(estimate_names)
    if estimates is None or len(estimates) == 0:
        return np.full(0 if estimates is None else len(estimates), np.nan)
    estimates = np.asarray(estimates, float)
    if 'tau_load_hat' in names:
        return estimates[:, names.index('tau_load_hat')].copy()
    if 'f2' in names and model is not None:
        return model.I_L * estimates[:, names.index('f2')]
    return np.full(estimates.shape[0], np.nan)


def control_noise_rms(torque, clean_torque) -> float:
    """
    Return ``RMS(u - u_clean)`` [N m]: the part of the motor torque due to measurement noise.

    ``clean_torque`` is the torque of the same run without measurement noise (its twin).
    Below the torque limits the loop is linear, so the difference is exactly the noise's
    contribution; unlike the step-to-step change ``RMS(diff(u))`` it contains no transient
    of the setpoint or disturbance responses. Samples where either torque is missing (a
    lost command, a diverged run) are left out; NaN if none remain.

    Parameters
    ----------
    torque : array_like
        Motor torque of the run with noise [N m], one value per sample.
    clean_torque : array_like
        Motor torque of the noise-free twin [N m], same samples.

    Returns
    -------
    float
        The RMS difference [N m].

    Raises
    ------
    ValueError
        If the two series differ in length.

    """
    u = np.asarray(torque, float)
    u_clean = np.asarray(clean_torque, float)
    if u.shape != u_clean.shape:
        raise ValueError(f'the clean twin has {u_clean.size} torque samples, the run {u.size}')
    both = np.isfinite(u) & np.isfinite(u_clean)
    if not both.any():
        return math.nan
    return float(np.sqrt(np.mean((u[both] - u_clean[both]) ** 2)))


def controlled_output(mode: str, columns: Dict[str, np.ndarray], has_truth: bool,
                      model: Optional[SeaParameters] = None) -> np.ndarray:
    """
    Return the controlled quantity: spring torque [N m] or load angle [rad] (position).

    True values when the run has the plant's truth (simulation), else from the measured
    angles (a hardware run), the spring torque with ``model``'s ``k`` and ``N``.
    """
    if mode == 'position':
        return columns['theta_l'] if has_truth else columns['theta_l_meas']
    if has_truth:
        return columns['tau_spring']
    p = model or SeaParameters()
    return p.k * (columns['theta_m_meas'] / p.N - columns['theta_l_meas'])


def metric_window(t, setpoint, events: Sequence[float]):
    """
    Return the one metric-window rule's ``(setpoint step time, window end)`` [s].

    Overshoot and settling are measured after the largest setpoint jump, up to the first
    disturbance event after it (a load or motor torque step, from the run's profiles); the
    disturbance peak error is taken from that event on. ``None`` where there is none.
    """
    t = np.asarray(t, float)
    r = np.asarray(setpoint, float)
    ok = np.isfinite(r) & np.isfinite(t)
    t_step = step_time(r[ok], t[ok])
    if t_step is None:
        return None, None
    return t_step, next((e for e in sorted(events) if e > t_step), None)


@dataclass
class RunRecord:
    """
    One actuator's closed-loop run (see the module docstring).

    Attributes
    ----------
    label : str
        What the run is called in tables and legends (the controller variant by default).
    mode : {'force', 'position'}
    columns : dict of str -> ndarray
        Every name of :data:`COLUMN_NAMES`, one value per sample (NaN where unknown).
    rate : float
        Control rate [Hz] as configured (not inferred from stamps).
    variant : str
        Controller variant.
    estimate_names, estimates
        The controller's estimates per sample, ``(steps, n)``.
    model : SeaParameters, optional
        The controller's model of the plant (``I_L`` of the load-torque estimate).
    events : tuple of float
        Times [s] of the disturbance events (steps of the external torques).
    has_truth : bool
        Whether the true-state columns are filled (simulation).
    scenario : str
    source : str
        ``offline``, ``ros`` or the bag path.
    wall_time : float
        Wall-clock time of the run [s].
    configuration : dict
        Whatever else describes the run (the controller's and plant's settings).
    metrics : dict
        The last :meth:`compute_metrics` result.
    clean_torque : ndarray, optional
        Motor torque [N m] of the same run without measurement noise (the twin the offline
        runner makes when the scenario has noise); with it, :meth:`compute_metrics` adds
        :data:`CONTROL_NOISE_METRIC`.

    """

    label: str
    mode: str
    columns: Dict[str, np.ndarray]
    rate: float = math.nan
    variant: str = ''
    estimate_names: tuple = ()
    estimates: Optional[np.ndarray] = None
    model: Optional[SeaParameters] = None
    events: tuple = ()
    has_truth: bool = True
    scenario: str = ''
    source: str = ''
    wall_time: float = 0.0
    configuration: dict = field(default_factory=dict)
    metrics: dict = field(default_factory=dict)
    clean_torque: Optional[np.ndarray] = None

    def __post_init__(self):
        missing = [n for n in COLUMN_NAMES if n not in self.columns]
        steps = len(self.columns['t'])
        for name in missing:
            self.columns[name] = np.full(steps, np.nan)
        if self.estimates is None:
            self.estimates = np.full((steps, len(self.estimate_names)), np.nan)

    @property
    def steps(self) -> int:
        """Return the number of samples."""
        return len(self.columns['t'])

    @property
    def controller(self) -> str:
        """Return the controller variant (the label when unknown)."""
        return self.variant or self.label

    @property
    def output(self) -> np.ndarray:
        """Return the controlled quantity (see :func:`controlled_output`)."""
        return controlled_output(self.mode, self.columns, self.has_truth, self.model)

    def estimate(self, name) -> np.ndarray:
        """One estimate's series (NaN where not recorded or not estimated)."""
        if name not in self.estimate_names:
            return np.full(self.steps, np.nan)
        return self.estimates[:, list(self.estimate_names).index(name)]

    @property
    def load_torque_estimate(self) -> np.ndarray:
        """Return ``I_L f2_hat`` [N m] with the controller's model (NaN if not estimated)."""
        if not self.estimate_names:
            return np.full(self.steps, np.nan)
        return load_torque_estimate(self.estimate_names, self.estimates, self.model)

    def metric_window(self):
        """Return ``(setpoint step time, window end)`` by :func:`metric_window`."""
        return metric_window(self.columns['t'], self.columns['setpoint'], self.events)

    def compute_metrics(self) -> dict:
        """
        Compute, store and return the closed-loop metrics (samples with a torque only).

        With :attr:`clean_torque` the metrics include :data:`CONTROL_NOISE_METRIC`,
        ``RMS(u - u_clean)`` [N m] (:func:`control_noise_rms`).
        """
        c = self.columns
        # a sample without a torque (a lost command, or the rows after a divergence) is not
        # part of the loop; a run with none at all still reports that it diverged
        valid = np.isfinite(c['tau_m'])
        if not valid.any():
            valid = np.ones(self.steps, bool)
        _, end = self.metric_window()
        self.metrics = compute_metrics(c['t'][valid], self.output[valid],
                                       c['setpoint'][valid], c['tau_m'][valid],
                                       window_end=end, disturbance_time=end)
        if self.clean_torque is not None:
            self.metrics[CONTROL_NOISE_METRIC] = control_noise_rms(c['tau_m'],
                                                                   self.clean_torque)
        return self.metrics


def write_csv(path, records: Sequence[RunRecord]):
    """
    Write runs as one CSV with :data:`CSV_HEADER` (one row per sample and run).

    Values are written with ``repr`` so they read back bit-identical.
    """
    with open(path, 'w', newline='') as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_HEADER)
        for record in records:
            c = record.columns
            estimate = record.load_torque_estimate
            for k in range(record.steps):
                writer.writerow([record.label] + [repr(float(c[n][k])) for n in COLUMN_NAMES]
                                + [repr(float(estimate[k]))])
