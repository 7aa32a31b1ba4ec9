"""
SEA controller node: joint states and setpoint in, motor torque command out.

Thin wrapper around :func:`sea_adrc_ros.core.controllers.make_controller` and
:class:`sea_adrc_ros.core.safety.SafetyMonitor` (which stamps are accepted, which pair is
answered, when the measurements are stale: all decided there, with this node's monotonic
times passed in). Callbacks only validate and store; the triggered step (a measurement pair
with matching stamps, or a timer tick) computes the torque, publishes it stamped with the
measurement it answers, and publishes the estimates. A parameter change is validated by
designing a candidate controller with the core; it is swapped in bumplessly
(``transfer_state_from``) only if that succeeds.
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.node import Node
from sea_adrc_ros.core.controllers import ControllerConfig, make_controller, VARIANTS
from sea_adrc_ros.core.health import Counters, HealthWindow
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.safety import SafetyMonitor, Sample, watchdog_period
from sea_adrc_ros.core.settings import (CONTROLLER_SETTINGS, MODEL_PREFIX, NODE_SETTINGS, setting,
                                        SettingError)
from sea_adrc_ros.nodes.common import declare_settings, run_main, Throttle
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (configuration_message, forward_command, MessageRejected,
                                   named_values, pick_joint, REJECT_REASONS, sec_to_ns, set_stamp,
                                   setpoint_value, stamp_to_ns, torque_command)
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, COMMAND_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS,
                                  SENSOR_QOS, SETPOINT_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray, String

__all__ = ['ControllerNode', 'CONFIG_PARAMETERS', 'MODEL_FIELDS', 'EXTRA_ESTIMATES', 'main']

MODEL_FIELDS = SEA_FIELDS   # the controller's model: model.I_M ... model.N
#: ROS parameter -> ControllerConfig field, for the parameters that define the controller
#: (from the one table, core.settings; mode and rate are read-only and set at start).
CONFIG_PARAMETERS = {s.name: s.field for s in CONTROLLER_SETTINGS
                     if s.field not in ('mode', 'rate') and not s.field.startswith(MODEL_PREFIX)}
#: Values appended to ``controller/estimates`` after the controller's own estimates.
EXTRA_ESTIMATES = ('setpoint', 'tau_m', 'tau_unsaturated', 'tau_load_hat')


class ControllerNode(Node):
    """ADRC controller of a series elastic actuator (see docs/ros.md for the contract)."""

    def __init__(self, **kwargs):
        super().__init__('controller_node', **kwargs)
        self._declare()
        gp = self.get_parameter
        self.mode = gp('mode').value
        self.rate = float(gp('rate').value)
        self.trigger = gp('trigger').value
        # held samples, last answered pair, staleness (raises ValueError for a bad trigger)
        self.safety = SafetyMonitor(self.trigger, float(gp('measurement_timeout').value),
                                    sec_to_ns(gp('stamp_tolerance').value))
        self.motor_joint = gp('motor_joint').value
        self.load_joint = gp('load_joint').value
        self.controller = make_controller(self._config_from(self._current_values()))
        self._candidate = None
        self._configured = set(self._current_values()) | {s.name for s in NODE_SETTINGS}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._setpoint = 0.0
        self.has_setpoint = False
        self.steps = 0
        self.stale_commands = 0
        self.saturated_steps = 0
        self.output_faults = 0
        self.rejected = {topic: dict.fromkeys(REJECT_REASONS + ('old_stamp',), 0)
                         for topic in ('motor', 'load', 'setpoint')}
        self.received = {'motor': 0, 'load': 0, 'setpoint': 0}
        self._health = HealthWindow(time.monotonic(), self._counters())
        self._throttle = {topic: Throttle(2.0) for topic in ('motor', 'load', 'setpoint',
                                                             'stale', 'fault')}

        self._pub_cmd = self.create_publisher(JointState, topics.TORQUE_COMMAND, COMMAND_QOS)
        self._cmd_msg = torque_command(0, self.motor_joint, 0.0)
        self._est_msg = None   # reused named-value message of controller self._est_for
        self._est_for = None
        self._pub_fwd = (self.create_publisher(Float64MultiArray, 'forward_command',
                                               COMMAND_QOS)
                         if gp('forward_command').value else None)
        self._pub_est = (self.create_publisher(JointState, topics.ESTIMATES, ANALYSIS_QOS)
                         if gp('publish_estimates').value else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, '/diagnostics', DIAGNOSTICS_QOS)
        self._pub_config = self.create_publisher(String, topics.CONTROLLER_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self.create_subscription(Float64, 'setpoint', self._on_setpoint, SETPOINT_QOS)
        self.create_subscription(JointState, topics.MOTOR_STATE, self._on_motor, SENSOR_QOS)
        self.create_subscription(JointState, topics.LOAD_STATE, self._on_load, SENSOR_QOS)

        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.trigger == 'timer':
            self._timer = self.create_timer(1.0 / self.rate, self._on_timer, clock=steady)
        self._steady = steady
        self._watchdog = self._make_watchdog()
        self._diag_timer = self.create_timer(float(gp('diagnostics_period').value),
                                             self._publish_diagnostics, clock=steady)
        self.publish_configuration()
        self.get_logger().info(
            f'{self.mode} controller {self.controller.config.variant!r} at {self.rate:g} Hz, '
            f'trigger {self.trigger}, joints {self.motor_joint!r}/{self.load_joint!r}')

    # -- parameters ------------------------------------------------------------------------
    def _declare(self):
        """Declare every parameter from the one table (core.settings), mode first."""
        declare_settings(self, [setting('mode')])
        mode = self.get_parameter('mode').value
        if mode not in VARIANTS:
            raise ValueError(f'mode must be one of {sorted(VARIANTS)}, got {mode!r}')
        declare_settings(self, [s for s in CONTROLLER_SETTINGS if s.name != 'mode'], mode)
        declare_settings(self, NODE_SETTINGS, mode)

    def configuration(self) -> dict:
        """Return what this node runs: the controller's settings and the node's own."""
        values = self.controller.config.as_settings()
        values.update({s.name: self.get_parameter(s.name).value for s in NODE_SETTINGS})
        values['node'] = self.get_fully_qualified_name()
        return values

    def publish_configuration(self):
        """Publish :meth:`configuration` (latched) on ``controller/configuration``."""
        self._pub_config.publish(configuration_message(self.configuration()))

    def _current_values(self) -> dict:
        names = list(CONFIG_PARAMETERS) + ['model.' + f for f in MODEL_FIELDS]
        return {n: self.get_parameter(n).value for n in names}

    def _config_from(self, values: dict) -> ControllerConfig:
        settings = {field: values[name] for name, field in CONFIG_PARAMETERS.items()}
        model = SeaParameters.from_mapping({f: values['model.' + f] for f in MODEL_FIELDS})
        return ControllerConfig.default(self.mode, rate=self.rate, model=model, **settings)

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = self._current_values()
        changed = False
        node_settings = {s.name: s for s in NODE_SETTINGS}
        for p in params:
            if p.name in values:
                values[p.name] = p.value
                changed = True
            elif p.name in node_settings:
                try:
                    node_settings[p.name].check(p.value, self.mode)
                except SettingError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        self._candidate = None
        if changed:
            try:
                self._candidate = make_controller(self._config_from(values))
            except (ValueError, TypeError) as exc:   # DesignError is a ValueError
                return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    @property
    def stale(self) -> bool:
        """Whether the watchdog holds zero torque (no fresh pair for the timeout)."""
        return self.safety.stale

    def _make_watchdog(self):
        """Create the stale-data check timer: four per measurement timeout, at most 500 Hz."""
        return self.create_timer(watchdog_period(self.safety.timeout), self._on_watchdog,
                                 clock=self._steady)

    def _on_parameters_set(self, params):
        for p in params:
            if p.name == 'measurement_timeout':
                self.safety.timeout = float(p.value)
                self.destroy_timer(self._watchdog)
                self._watchdog = self._make_watchdog()
            elif p.name == 'stamp_tolerance':
                self.safety.tolerance_ns = sec_to_ns(p.value)
        if self._candidate is not None:
            new, self._candidate = self._candidate, None
            new.transfer_state_from(self.controller)
            old = self.controller.config
            self.controller = new
            self.get_logger().info(
                f'controller reconfigured: {old.variant} -> {new.config.variant} '
                f'({", ".join(p.name for p in params)})')
        if any(p.name in self._configured for p in params):
            self.publish_configuration()

    # -- inputs: validate and store --------------------------------------------------------
    def _reject(self, topic, exc: MessageRejected):
        self.rejected[topic][exc.category] += 1
        if self._throttle[topic].ready():
            self.get_logger().warn(f'rejected {topic} message ({exc.category}): {exc.reason}')

    def _on_setpoint(self, msg: Float64):
        try:
            self._setpoint = setpoint_value(msg)
        except MessageRejected as exc:
            self._reject('setpoint', exc)
            return
        self.has_setpoint = True
        self.received['setpoint'] += 1

    def _on_motor(self, msg: JointState):
        sample = self._take('motor', msg, self.motor_joint)
        if sample is not None:
            self.safety.motor = sample
            if self.trigger == 'measurement':
                self._try_pair()

    def _on_load(self, msg: JointState):
        sample = self._take('load', msg, self.load_joint)
        if sample is not None:
            self.safety.load = sample
            if self.trigger == 'measurement':
                self._try_pair()

    def _take(self, topic, msg, joint):
        try:
            position, _ = pick_joint(msg, joint)
        except MessageRejected as exc:
            self._reject(topic, exc)
            return None
        stamp_ns = stamp_to_ns(msg.header.stamp)
        if not self.safety.accepts(stamp_ns):
            last = self.safety.last_stamp_ns
            self._reject(topic, MessageRejected('old_stamp', f'stamp {stamp_ns} ns is not newer '
                                                f'than the last answered {last}'))
            return None
        self.received[topic] += 1
        return Sample(stamp_ns, position, time.monotonic())

    def _try_pair(self):
        pair = self.safety.measurement_pair()
        if pair is not None:
            self._step(*pair)

    # -- the step --------------------------------------------------------------------------
    def _on_timer(self):
        pair = self.safety.timer_pair(time.monotonic())
        if pair is not None:   # None when stale: the watchdog commands zero torque
            self._step(*pair)

    def _step(self, stamp_ns: int, theta_m: float, theta_l: float):
        ctrl = self.controller
        try:
            tau = ctrl.step((theta_m, theta_l), self._setpoint)
        except ValueError as exc:
            tau = math.nan
            error = str(exc)
        else:
            error = None
        if not math.isfinite(tau):
            # the controller diverged (or refused its input): never send it, start afresh
            self.output_faults += 1
            if self._throttle['fault'].ready():
                self.get_logger().error(f'controller output not finite ({error or tau}); '
                                        'commanding zero torque and resetting the controller')
            ctrl.reset()
            tau = 0.0
        if self.safety.answered(stamp_ns, time.monotonic()):
            self.get_logger().info('fresh measurements again: control resumed')
        self.steps += 1
        if ctrl.saturated:
            self.saturated_steps += 1
        self._publish_command(stamp_ns, tau)
        if self._pub_est is not None:
            est = list(ctrl.estimates()) + [self._setpoint, tau, ctrl.unsaturated_torque,
                                            ctrl.load_torque_estimate()]
            msg = self._est_msg
            if msg is None or self._est_for is not ctrl:   # names change with the controller
                msg = self._est_msg = named_values(
                    stamp_ns, names=ctrl.estimate_names + EXTRA_ESTIMATES, data=est)
                self._est_for = ctrl
            else:
                set_stamp(msg.header.stamp, stamp_ns)
                msg.position = est
            self._pub_est.publish(msg)

    def _publish_command(self, stamp_ns: int, tau: float):
        # one message reused (rosidl message construction costs more than publishing)
        msg = self._cmd_msg
        set_stamp(msg.header.stamp, stamp_ns)
        msg.effort = [tau]
        self._pub_cmd.publish(msg)
        if self._pub_fwd is not None:
            self._pub_fwd.publish(forward_command([tau], self.motor_joint))

    def _on_watchdog(self):
        was_stale = self.safety.stale
        if not self.safety.watchdog(time.monotonic()):
            return   # fresh, or not started (nothing to hold)
        if not was_stale:
            self.get_logger().error(f'no fresh measurement pair for {self.safety.timeout} s: '
                                    'commanding zero torque')
        self.stale_commands += 1
        self._publish_command(self.get_clock().now().nanoseconds, 0.0)

    # -- diagnostics -----------------------------------------------------------------------
    def _counters(self) -> Counters:
        return Counters(self.steps, self.saturated_steps, self.rejected_total,
                        dict(self.received))

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the current health report (also published on /diagnostics)."""
        r = self._health.report(time.monotonic(), self._counters(), stale=self.stale,
                                started=self.safety.last_step is not None,
                                output_faults=self.output_faults,
                                has_setpoint=self.has_setpoint, timeout=self.safety.timeout)
        cfg = self.controller.config
        values = {
            'mode': self.mode, 'controller': cfg.variant, 'trigger': self.trigger,
            'command_rate_hz': f'{r.command_rate:.1f}',
            'motor_rate_hz': f'{r.rates["motor"]:.1f}', 'load_rate_hz': f'{r.rates["load"]:.1f}',
            'setpoint_rate_hz': f'{r.rates["setpoint"]:.1f}',
            'steps': str(self.steps), 'stale': str(self.stale),
            'stale_zero_commands': str(self.stale_commands),
            'saturated_fraction': f'{r.saturated_fraction:.4f}' if r.steps else '0',
            'output_faults': str(self.output_faults),
            'last_torque_nm': repr(self.controller.last_torque),
            'setpoint': repr(self._setpoint),
            'torque_limit_nm': repr(cfg.torque_limit),
        }
        for topic, counts in self.rejected.items():
            for reason, n in counts.items():
                values[f'rejected.{topic}.{reason}'] = str(n)
        return DiagnosticStatus(
            level=bytes([r.level]), name=f'{self.get_name()}: SEA {self.mode} controller',
            message=r.message, hardware_id=f'{self.motor_joint}+{self.load_joint}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._pub_diag.publish(msg)

    @property
    def rejected_total(self) -> int:
        """All rejected input messages so far."""
        return sum(sum(c.values()) for c in self.rejected.values())


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros controller_node``."""
    return run_main(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
