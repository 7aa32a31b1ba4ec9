"""
The ROS run logger: what a live ``sea_bringup`` run records, as one run record per actuator.

:class:`RunLogger` collects, per actuator and sample stamp, what the offline runner records
while ``sea_bringup`` runs a scenario through the nodes (K >= 1 actuators: a single-actuator
scenario on the single-actuator topics, a K-actuator one on the array topics), and
:func:`logged_records` gives each actuator's record. The record's other producers are the
offline runner (:mod:`sea_adrc_ros.core.runner`) and the bag loader
(:mod:`sea_adrc_ros.tools.bag_records`); tools only read records.
"""
from typing import Dict, Optional

import numpy as np
from rclpy.node import Node
from sea_adrc_ros.core.record import empty_columns, RunRecord, TRUTH_COLUMNS
from sea_adrc_ros.core.runner import actuator_label, scenario_record
from sea_adrc_ros.core.scenario import MultiScenario
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import named_values_to_dict, pick_joint, stamp_to_ns
from sea_adrc_ros.ros.qos import ANALYSIS_QOS, COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

__all__ = ['RunLogger', 'logged_records']


class RunLogger(Node):
    """
    Collect, per actuator and sample stamp, what the offline runner records (K >= 1).

    Parameters
    ----------
    run : MultiScenario
        What runs (:func:`sea_adrc_ros.tools.bringup.as_run`). A single-actuator one
        (``k_form`` False) is logged from the single-actuator topics, its one actuator under
        the name None; a K-actuator one from the array topics (joints ``<a>_motor`` and
        ``<a>_load``, estimates and truth ``<a>.<name>``).
    motor_joint, load_joint : str
        The joints of the single-actuator topics.

    """

    def __init__(self, run: MultiScenario, motor_joint='motor_joint', load_joint='load_joint',
                 **kwargs):
        super().__init__('run_logger', **kwargs)
        self.run = run
        self.names = tuple(run.names)
        self.rows = {name: {} for name in self.names}          # stamp [ns] -> {column: value}
        self.estimates = {name: {} for name in self.names}     # stamp [ns] -> values
        self.estimate_names = {name: () for name in self.names}
        self.create_subscription(JointState, topics.TRUE_STATE, self._on_truth, ANALYSIS_QOS)
        self.create_subscription(JointState, topics.ESTIMATES, self._on_est, ANALYSIS_QOS)
        if run.k_form:
            self._joints = {}                                  # joint -> (actuator, column)
            for name in self.names:
                self._joints[f'{name}_motor'] = (name, 'theta_m_meas')
                self._joints[f'{name}_load'] = (name, 'theta_l_meas')
            self.create_subscription(JointState, topics.JOINT_STATES, self._on_joints,
                                     SENSOR_QOS)
            self.create_subscription(JointState, topics.TORQUE_COMMANDS, self._on_cmds,
                                     COMMAND_QOS)
        else:
            self.create_subscription(
                JointState, topics.MOTOR_STATE,
                lambda m: self._on_meas('theta_m_meas', motor_joint, m), SENSOR_QOS)
            self.create_subscription(
                JointState, topics.LOAD_STATE,
                lambda m: self._on_meas('theta_l_meas', load_joint, m), SENSOR_QOS)
            self.create_subscription(JointState, topics.TORQUE_COMMAND, self._on_cmd,
                                     COMMAND_QOS)

    def _row(self, name, msg):
        return self.rows[name].setdefault(stamp_to_ns(msg.header.stamp), {})

    def _split(self, msg):
        """``{actuator: {name: value}}`` of a named-values message (``<a>.<name>`` if K)."""
        values = named_values_to_dict(msg)
        if not self.run.k_form:
            return {None: values}
        out = {}
        for key, value in values.items():
            actuator, _, name = key.partition('.')
            out.setdefault(actuator, {})[name] = value
        return out

    def _on_truth(self, msg):
        for actuator, values in self._split(msg).items():
            if actuator in self.rows:
                self._row(actuator, msg).update(
                    {column: values[key] for key, column in TRUTH_COLUMNS.items()})

    def _on_est(self, msg):
        stamp = stamp_to_ns(msg.header.stamp)
        per = {}
        for key, value in zip(msg.name, msg.position):
            actuator, name = key.partition('.')[::2] if self.run.k_form else (None, key)
            own = per.setdefault(actuator, ([], []))
            own[0].append(name)
            own[1].append(float(value))
        for actuator, (names, values) in per.items():
            if actuator not in self.rows:
                continue
            self._row(actuator, msg)['setpoint'] = values[names.index('setpoint')]
            self.estimate_names[actuator] = tuple(names)
            self.estimates[actuator][stamp] = values

    def _on_meas(self, column, joint, msg):
        self._row(None, msg)[column] = pick_joint(msg, joint)[0]

    def _on_cmd(self, msg):
        self._row(None, msg)['tau_m'] = float(msg.effort[0])

    def _on_joints(self, msg):
        for joint, position in zip(msg.name, msg.position):
            if joint in self._joints:
                actuator, column = self._joints[joint]
                self._row(actuator, msg)[column] = float(position)

    def _on_cmds(self, msg):
        for joint, effort in zip(msg.name, msg.effort):
            if joint in self._joints and self._joints[joint][1] == 'theta_m_meas':
                self._row(self._joints[joint][0], msg)['tau_m'] = float(effort)

    def columns(self, n_steps: int, name: Optional[str] = None) -> Dict[str, np.ndarray]:
        """Return actuator ``name``'s record columns for samples 0..n_steps-1 (NaN if none)."""
        rows = self.rows[name]
        stamps = sorted(rows)[:n_steps]
        out = empty_columns(len(stamps))
        for i, stamp in enumerate(stamps):
            out['t'][i] = stamp * 1e-9
            for column, value in rows[stamp].items():
                out[column][i] = value
        return out

    def estimate_array(self, n_steps: int, name: Optional[str] = None) -> np.ndarray:
        """Return actuator ``name``'s estimates per sample ``(n_steps, n)`` (NaN if none)."""
        stamps = sorted(self.rows[name])[:n_steps]
        width = len(self.estimate_names[name])
        return np.array([self.estimates[name].get(s, [np.nan] * width) for s in stamps],
                        dtype=float).reshape(len(stamps), width)

    def logged(self, n_steps: int) -> dict:
        """Return ``{actuator: (columns, estimate_names, estimates)}`` of samples 0..n-1."""
        return {name: (self.columns(n_steps, name), self.estimate_names[name],
                       self.estimate_array(n_steps, name)) for name in self.names}


def logged_records(run: MultiScenario, logged: dict, wall_time: float,
                   counters) -> Dict[Optional[str], RunRecord]:
    """
    Return each actuator's :class:`RunRecord` of a ROS run (``source='ros'``, with metrics).

    Parameters
    ----------
    run : MultiScenario
        What ran.
    logged : dict
        :meth:`RunLogger.logged`.
    wall_time : float
        The loop's wall time [s].
    counters : dict
        The plant's counters (``configuration['plant_counters']`` of every record).

    Returns
    -------
    dict of str -> RunRecord
        In actuator order; a K-actuator run's records labelled ``<actuator>/<variant>``,
        a single-actuator one's (under None) by its variant.

    """
    records = {}
    for case in run.actuators:
        columns, names, estimates = logged[case.name]
        record = scenario_record(case.scenario, case.variant, columns, names, estimates,
                                 source='ros', wall_time=wall_time)
        if run.k_form:
            record.label = actuator_label(case.name, case.variant)
        record.configuration['plant_counters'] = counters
        records[case.name] = record
    return records
