"""
SEA controller node: joint states and setpoint in, motor torque command out.

A managed (lifecycle) node: ``autostart`` (default) configures and activates it at start.
*Configure* designs the controller from the parameters; *activate* arms a soft engage (the
observer starts from the next measurement pair, the torque ramps in over
``engage_ramp_time``); *deactivate* ramps the torque to zero over ``stop_ramp_time`` and then
answers every pair with zero torque; *cleanup* drops the controller (pairs are not answered).
``emergency_stop`` (std_msgs/Bool, reliable, transient local) ``true`` zeroes every command
from the next one on, whatever else is in progress, until ``false`` and a new activation.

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
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sea_adrc_ros.core.controllers import ControllerConfig, make_controller, VARIANTS
from sea_adrc_ros.core.health import Counters, ERROR, HealthWindow, WARN
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.safety import SafetyMonitor, Sample, watchdog_period
from sea_adrc_ros.core.settings import (ACTUATORS_SETTING, CONTROLLER_SETTINGS, MODEL_PREFIX,
                                        NODE_SETTINGS, REALTIME_SETTINGS, setting,
                                        SettingError)
from sea_adrc_ros.nodes.managed import ManagedTorqueNode
from sea_adrc_ros.nodes.parameters import declare_settings
from sea_adrc_ros.nodes.process import (destroy_state_machine, guard_change_state_service,
                                        release_state_machine_on_shutdown, run_main, Throttle)
from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (configuration_message, forward_command, MessageRejected,
                                   named_values, pick_joint, REJECT_REASONS, sec_to_ns, set_stamp,
                                   setpoint_value, stamp_to_ns, torque_command)
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, COMMAND_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS,
                                  EMERGENCY_STOP_QOS, SENSOR_QOS, SETPOINT_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64, Float64MultiArray, String

__all__ = ['ControllerNode', 'CONFIG_PARAMETERS', 'MODEL_FIELDS', 'EXTRA_ESTIMATES', 'main']

MODEL_FIELDS = SEA_FIELDS   # the controller's model: model.I_M ... model.N
#: ROS parameter -> ControllerConfig field, for the parameters that define the controller
#: (from the one table, core.settings; mode and rate are read-only and set at start).
CONFIG_PARAMETERS = {s.name: s.field for s in CONTROLLER_SETTINGS
                     if s.field not in ('mode', 'rate') and not s.field.startswith(MODEL_PREFIX)}
#: Values appended to ``controller/estimates`` after the controller's own estimates.
EXTRA_ESTIMATES = ('setpoint', 'tau_m', 'tau_unsaturated', 'tau_load_hat')
#: The rejection counters that can happen, per input (diagnostics list only these).
JOINT_REJECTIONS = REJECT_REASONS + ('old_stamp',)
SETPOINT_REJECTIONS = ('non_finite',)
#: Topics whose publishers are counted: more than one is a WARN and a diagnostics entry.
WATCHED_TOPICS = {'motor': topics.MOTOR_STATE, 'load': topics.LOAD_STATE,
                  'setpoint': topics.SETPOINT, 'clock': topics.CLOCK}


class ControllerNode(ManagedTorqueNode, LifecycleNode):
    """ADRC controller of a series elastic actuator (see docs/ros.md for the contract)."""

    def __init__(self, **kwargs):
        super().__init__('controller_node', **kwargs)
        release_state_machine_on_shutdown(self)
        actuators = declare_settings(self, [ACTUATORS_SETTING])['actuators']
        if actuators:
            # the K-actuator form (nodes/multi_controller.py): same node, other topics
            from sea_adrc_ros.nodes.multi_controller import MultiControllerNode
            self.__class__ = MultiControllerNode
            # rclpy bound the transition callbacks (on_configure, ...) of this class: rebind
            self._callbacks = {state: getattr(self, callback.__name__)
                               for state, callback in self._callbacks.items()}
            self._setup(actuators)
            return
        self._declare()
        gp = self.get_parameter
        self.mode = gp('mode').value
        self.rate = float(gp('rate').value)
        self.trigger = gp('trigger').value
        # held samples, last answered pair, staleness (raises ValueError for a bad trigger)
        self.safety = SafetyMonitor(self.trigger, float(gp('measurement_timeout').value),
                                    sec_to_ns(gp('stamp_tolerance').value),
                                    jump_threshold=float(gp('time_jump_threshold').value))
        self.motor_joint = gp('motor_joint').value
        self.load_joint = gp('load_joint').value
        self.controller = None          # designed by on_configure
        self.lifecycle_state = 'unconfigured'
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
        self.estop_commanded = False    # the latest emergency_stop message
        self.estop_held = False         # zero torque until released AND activated again
        self.estop_events = 0
        self._engage_pending = False    # soft engage at the next pair (activation, time reset)
        self._velocities = {'motor': None, 'load': None}
        self.rejected = {'motor': dict.fromkeys(JOINT_REJECTIONS, 0),
                         'load': dict.fromkeys(JOINT_REJECTIONS, 0),
                         'setpoint': dict.fromkeys(SETPOINT_REJECTIONS, 0)}
        self.received = {'motor': 0, 'load': 0, 'setpoint': 0}
        self.publisher_counts = dict.fromkeys(WATCHED_TOPICS, 0)
        self._health = HealthWindow(time.monotonic(), self._counters())
        self._throttle = {topic: Throttle(2.0) for topic in ('motor', 'load', 'setpoint',
                                                             'stale', 'fault')}

        self._pub_cmd = self.create_publisher(JointState, topics.TORQUE_COMMAND, COMMAND_QOS)
        self._cmd_msg = torque_command(0, self.motor_joint, 0.0)
        self._est_msg = None   # reused named-value message of controller self._est_for
        self._est_for = None
        self._pub_fwd = (self.create_publisher(Float64MultiArray, topics.FORWARD_COMMAND,
                                               COMMAND_QOS)
                         if gp('forward_command').value else None)
        self._pub_est = (self.create_publisher(JointState, topics.ESTIMATES, ANALYSIS_QOS)
                         if gp('publish_estimates').value else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self._pub_config = self.create_publisher(String, topics.CONTROLLER_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self.create_subscription(Bool, topics.EMERGENCY_STOP, self._on_emergency_stop,
                                 EMERGENCY_STOP_QOS)
        self.create_subscription(Float64, topics.SETPOINT, self._on_setpoint, SETPOINT_QOS)
        self.create_subscription(JointState, topics.MOTOR_STATE, self._on_motor, SENSOR_QOS)
        self.create_subscription(JointState, topics.LOAD_STATE, self._on_load, SENSOR_QOS)

        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.trigger == 'timer':
            self._timer = self.create_timer(1.0 / self.rate, self._on_timer, clock=steady)
        self._steady = steady
        self._watchdog = self._make_watchdog()
        self._diag_timer = self.create_timer(float(gp('diagnostics_period').value),
                                             self._on_diagnostics_tick, clock=steady)
        self.realtime = apply_realtime(self.get_logger(), gp('realtime_priority').value,
                                       gp('lock_memory').value, gp('cpu_affinity').value)
        self._gc = GcControl(gp('gc_control').value)
        self.get_logger().info(
            f'{self.mode} controller at {self.rate:g} Hz, trigger {self.trigger}, joints '
            f'{self.motor_joint!r}/{self.load_joint!r}, torque limit '
            f'{gp("torque_limit").value:g} N m, rate limit {gp("torque_rate_limit").value:g} '
            f'N m/s, real time {self.realtime}')
        guard_change_state_service(self)
        if gp('autostart').value:
            self._transition(self.trigger_configure, 'configure')
            self._transition(self.trigger_activate, 'activate')
        self._gc.start()

    def _transition(self, trigger, name):
        """Run a lifecycle transition at start; a failure raises its reason (one line)."""
        self._transition_error = None
        if trigger() != TransitionCallbackReturn.SUCCESS:
            raise ValueError(f'autostart: {name} failed: {self._transition_error}')

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Design the controller from the parameters; publish the configuration."""
        try:
            self.controller = make_controller(self._config_from(self._current_values()))
        except (ValueError, TypeError) as exc:   # DesignError is a ValueError
            self._transition_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        self.controller.disengage(0.0)         # configured, not active: zero torque
        self.lifecycle_state = 'inactive'
        self.publish_configuration()
        self.get_logger().info(f'configured: {self.mode} {self.controller.config.variant!r}')
        return TransitionCallbackReturn.SUCCESS

    # -- the hooks of the lifecycle and e-stop contract (nodes/managed.py) ------------------
    def _controllers(self) -> list:
        return [] if self.controller is None else [self.controller]

    def _arm_engage(self, armed: bool):
        self._engage_pending = armed

    def _drop_controllers(self):
        self.controller = None

    def _command_zero_once(self):
        self._publish_command(max(self.safety.last_stamp_ns, 0), 0.0)

    def _activation_text(self) -> str:
        return ('active: soft engage at the next measurement pair '
                f'(ramp {self.get_parameter("engage_ramp_time").value:g} s)')

    # -- parameters ------------------------------------------------------------------------
    def _declare(self):
        """Declare every parameter from the one table (core.settings), mode first."""
        declare_settings(self, [setting('mode')])
        mode = self.get_parameter('mode').value
        if mode not in VARIANTS:
            raise ValueError(f'mode must be one of {sorted(VARIANTS)}, got {mode!r}')
        declare_settings(self, [s for s in CONTROLLER_SETTINGS if s.name != 'mode'], mode)
        declare_settings(self, NODE_SETTINGS + REALTIME_SETTINGS, mode)

    def configuration(self) -> dict:
        """Return what this node runs: the controller's settings and the node's own."""
        config = self.controller.config if self.controller is not None else \
            self._config_from(self._current_values())
        values = config.as_settings()
        values.update({s.name: self.get_parameter(s.name).value
                       for s in NODE_SETTINGS + REALTIME_SETTINGS})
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
        node_settings = {s.name: s for s in NODE_SETTINGS + REALTIME_SETTINGS}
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
            elif p.name == 'time_jump_threshold':
                self.safety.jump_threshold = float(p.value)
        if self._candidate is not None:
            new, self._candidate = self._candidate, None
            if self.controller is not None:
                new.transfer_state_from(self.controller)   # bumpless, ramps included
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
            position, velocity = pick_joint(msg, joint)
            stamp_ns = stamp_to_ns(msg.header.stamp)
        except MessageRejected as exc:
            self._reject(topic, exc)
            return None
        verdict = self.safety.classify(stamp_ns)
        if verdict == 'old':
            last = self.safety.last_stamp_ns
            self._reject(topic, MessageRejected('old_stamp', f'stamp {stamp_ns} ns is not newer '
                                                f'than the last answered {last}'))
            return None
        if verdict == 'reset':
            self.get_logger().warn(
                f'time reset on {topic}: stamp {stamp_ns * 1e-9:.9f} s is more than '
                f'{self.safety.jump_threshold:g} s behind the last answered one (driver restart '
                'or looping replay): observer re-initialised, soft engage')
            if self.active:
                self._engage_pending = True
        self.received[topic] += 1
        self._velocities[topic] = velocity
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
        if ctrl is None:
            return           # unconfigured: nothing to answer with
        if self._engage_pending:
            self._engage_pending = False
            if self.get_parameter('soft_engage').value:
                velocities = (self._velocities['motor'], self._velocities['load'])
                ctrl.engage((theta_m, theta_l), None if None in velocities else velocities,
                            ramp_time=float(self.get_parameter('engage_ramp_time').value),
                            setpoint=self._setpoint)
            else:
                ctrl.reset()         # the zero state at full torque (the paper's start)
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
            if self.active:
                self._engage_pending = True
            tau = 0.0
        if self.safety.answered(stamp_ns, time.monotonic()):
            self.get_logger().info('fresh measurements again: control resumed')
        self.steps += 1
        if ctrl.saturated:
            self.saturated_steps += 1
        tau = self._publish_command(stamp_ns, tau)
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

    def _publish_command(self, stamp_ns: int, tau: float) -> float:
        """Publish the torque (zero while an emergency stop is held); return what was sent."""
        if self.estop_held or self.estop_commanded:
            tau = 0.0      # checked here, last, whatever a transition or parameter change did
        # one message reused (rosidl message construction costs more than publishing)
        msg = self._cmd_msg
        set_stamp(msg.header.stamp, stamp_ns)
        msg.effort = [tau]
        self._pub_cmd.publish(msg)
        if self._pub_fwd is not None:
            self._pub_fwd.publish(forward_command([tau], self.motor_joint))
        return tau

    def _on_watchdog(self):
        was_stale = self.safety.stale
        if not self.safety.watchdog(time.monotonic()):
            return   # fresh, or not started (nothing to hold)
        if not was_stale:
            self.get_logger().error(f'no fresh measurement pair for {self.safety.timeout} s: '
                                    'commanding zero torque')
        self.stale_commands += 1
        # Stamped with the last ANSWERED pair: a driver applies it (latest command), but a
        # lockstep plant never takes it as the answer to the sample it waits on.
        self._publish_command(max(self.safety.last_stamp_ns, 0), 0.0)

    # -- diagnostics -----------------------------------------------------------------------
    def _counters(self) -> Counters:
        return Counters(self.steps, self.saturated_steps, self.rejected_total,
                        dict(self.received))

    def _count_publishers(self):
        """Count the publishers of the watched topics; WARN when one gets a second."""
        for key, topic in WATCHED_TOPICS.items():
            n = self.count_publishers(self.resolve_topic_name(topic))
            if n > 1 and n != self.publisher_counts[key]:
                self.get_logger().warn(f'{n} publishers on {topic}: a second driver, plant or '
                                       'replay on this graph? (one is expected)')
            self.publisher_counts[key] = n

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the current health report (also published on /diagnostics)."""
        r = self._health.report(time.monotonic(), self._counters(), stale=self.stale,
                                started=self.safety.last_step is not None,
                                output_faults=self.output_faults,
                                has_setpoint=self.has_setpoint, timeout=self.safety.timeout)
        level, message = r.level, r.message
        extra = [self.resolve_topic_name(topic) for key, topic in WATCHED_TOPICS.items()
                 if self.publisher_counts[key] > 1]
        if self.estop_held or self.estop_commanded:
            level, message = ERROR, 'emergency stop: zero torque'
        elif self.lifecycle_state != 'active':
            message = f'{self.lifecycle_state}: zero torque'
        if extra:
            level = max(level, WARN)
            message = f'{message}; more than one publisher on {", ".join(extra)}'
        ctrl = self.controller
        values = {
            'mode': self.mode, 'controller': ctrl.config.variant if ctrl else '',
            'lifecycle_state': self.lifecycle_state, 'trigger': self.trigger,
            'emergency_stop': str(self.estop_held or self.estop_commanded).lower(),
            'emergency_stop_events': str(self.estop_events),
            'time_resets': str(self.safety.time_resets),
            'command_rate_hz': f'{r.command_rate:.1f}',
            'motor_rate_hz': f'{r.rates["motor"]:.1f}', 'load_rate_hz': f'{r.rates["load"]:.1f}',
            'setpoint_rate_hz': f'{r.rates["setpoint"]:.1f}',
            'steps': str(self.steps), 'stale': str(self.stale),
            'stale_zero_commands': str(self.stale_commands),
            'saturated_fraction': f'{r.saturated_fraction:.4f}' if r.steps else '0',
            'output_faults': str(self.output_faults),
            'last_torque_nm': repr(ctrl.last_torque if ctrl else 0.0),
            'setpoint': repr(self._setpoint),
            'torque_limit_nm': repr(ctrl.config.torque_limit if ctrl else math.nan),
        }
        for key, topic in WATCHED_TOPICS.items():
            values[f'publishers.{self.resolve_topic_name(topic)}'] = \
                str(self.publisher_counts[key])
        for topic, counts in self.rejected.items():
            for reason, n in counts.items():
                values[f'rejected.{topic}.{reason}'] = str(n)
        return DiagnosticStatus(
            level=bytes([level]),
            name=f'{self.get_fully_qualified_name()}: SEA {self.mode} controller',
            message=message, hardware_id=f'{self.motor_joint}+{self.load_joint}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()])

    def _on_diagnostics_tick(self):
        self._count_publishers()
        self._publish_diagnostics()
        self._gc.collect()         # the safe point: between measurement callbacks

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = [self.diagnostic_status()]
        self._pub_diag.publish(msg)

    def destroy_node(self):
        """Destroy the node and give automatic garbage collection back to the process."""
        self._gc.stop()
        super().destroy_node()
        destroy_state_machine(self)

    @property
    def rejected_total(self) -> int:
        """All rejected input messages so far."""
        return sum(sum(c.values()) for c in self.rejected.values())


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros controller_node``."""
    return run_main(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
