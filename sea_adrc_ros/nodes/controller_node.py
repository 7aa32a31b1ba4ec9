"""
SEA controller node: joint states and setpoints in, motor torque commands out, K >= 1 SEAs.

One managed (lifecycle) node for one actuator or many, on one
:class:`~sea_adrc_ros.core.bank.ControllerBank`. Its topics are a binding
(:mod:`sea_adrc_ros.nodes.controller_topics`): with ``actuators`` empty, the single-actuator
topics (``motor/joint_state``, ``load/joint_state``, ``setpoint``, ``motor/torque_command``);
with ``actuators: [hip, knee, ...]``, the array topics (``joint_states``, ``setpoints``,
``torque_commands``, ``effort_commands``) and ``<actuator>.<setting>`` parameters
(:mod:`sea_adrc_ros.nodes.controller_arrays`). Everything else is this one class.

``autostart`` (default) configures and activates it at start. *Configure* designs the
controllers from the parameters; *activate* arms a soft engage (each observer starts from its
actuator's next measurement pair, the torque ramps in over ``engage_ramp_time``);
*deactivate* ramps the torques to zero over ``stop_ramp_time`` and then answers every pair
with zero torque; *cleanup* drops the controllers (pairs are not answered).
``emergency_stop`` (std_msgs/Bool, reliable, transient local) ``true`` zeroes every command
from the next one on, whatever else is in progress, until ``false`` and a new activation
(:mod:`sea_adrc_ros.nodes.managed`).

Each actuator has its own :class:`~sea_adrc_ros.core.safety.SafetyMonitor` (which stamps are
accepted, which pair is answered, when the measurements are stale: all decided there, with
this node's monotonic times passed in). Callbacks only validate and store; the triggered
step (a measurement pair with matching stamps, or a timer tick) computes the torques (all K
at once as one batched bank step when every actuator's pair is there, else each ready
controller on its own), publishes them stamped with the measurement each answers, and
publishes the estimates. A fault of one actuator (stale measurements, a non-finite output)
zeroes its torque; in the K form with ``stop_all_on_fault`` (default) every actuator's,
until all are fresh again, when each soft-engages. A parameter change is validated by
designing every affected actuator's candidate controller with the core
(:class:`~sea_adrc_ros.nodes.parameters.CandidateSettings`); the candidates are swapped in
bumplessly (``transfer_state_from``) only if all of them succeed.
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sea_adrc_ros.core.bank import ControllerBank
from sea_adrc_ros.core.config import ControllerConfig
from sea_adrc_ros.core.controllers import make_controller
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.safety import SafetyMonitor
from sea_adrc_ros.core.settings import (ACTUATORS_SETTING, CONTROLLER_SETTINGS, MODEL_PREFIX,
                                        NODE_SETTINGS, REALTIME_SETTINGS, setting, VARIANTS)
from sea_adrc_ros.nodes.controller_arrays import ArrayTopics
from sea_adrc_ros.nodes.controller_health import actuator_statuses, count_publishers
from sea_adrc_ros.nodes.controller_topics import (ACTUATOR_CONTROLLER_SETTINGS, EXTRA_ESTIMATES,
                                                  SingleTopics)
from sea_adrc_ros.nodes.managed import ManagedTorqueNode
from sea_adrc_ros.nodes.parameters import (CandidateSettings, declare_settings,
                                           guard_parameters, TOLERANCE_RULE)
from sea_adrc_ros.nodes.process import (destroy_state_machine, guard_change_state_service,
                                        release_state_machine_on_shutdown, run_main, ThrottledLog)
from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import configuration_message, sec_to_ns
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS,
                                  EMERGENCY_STOP_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, String

__all__ = ['ControllerNode', 'CONFIG_PARAMETERS', 'MODEL_FIELDS', 'EXTRA_ESTIMATES', 'main']

MODEL_FIELDS = SEA_FIELDS   # the controller's model: model.I_M ... model.N
#: ROS parameter -> ControllerConfig field, for the parameters that define the controller
#: (from the one table, core.settings; mode and rate are read-only and set at start).
CONFIG_PARAMETERS = {s.name: s.field for s in CONTROLLER_SETTINGS
                     if s.field not in ('mode', 'rate') and not s.field.startswith(MODEL_PREFIX)}


def _index_of(entry) -> int:
    return entry[0].index


class ControllerNode(ManagedTorqueNode, LifecycleNode):
    """ADRC controllers of K >= 1 series elastic actuators (docs/ros.md for the contract)."""

    def __init__(self, **kwargs):
        super().__init__('controller_node', **kwargs)
        release_state_machine_on_shutdown(self)
        names = declare_settings(self, [ACTUATORS_SETTING])['actuators']
        self.binding = ArrayTopics(self, names) if names else SingleTopics(self)
        self.TORQUE_SCOPE = self.binding.TORQUE_SCOPE
        declare_settings(self, [setting('mode')])
        gp = self.get_parameter
        self.mode = gp('mode').value
        if self.mode not in VARIANTS:
            raise ValueError(f'mode must be one of {sorted(VARIANTS)}, got {self.mode!r}')
        declare_settings(self, [s for s in CONTROLLER_SETTINGS if s.name != 'mode'], self.mode)
        declare_settings(self, list(self.binding.NODE_LEVEL), self.mode)
        self.rate = float(gp('rate').value)
        self.trigger = gp('trigger').value
        # held samples, last answered pair, staleness (raises ValueError for a bad trigger)
        self.actuators, owns = self.binding.declare_actuators(self.mode, self._safety_monitor)
        self.stop_all_on_fault = self.binding.stop_all_on_fault
        self.settings = CandidateSettings(
            self, ACTUATOR_CONTROLLER_SETTINGS, NODE_SETTINGS + REALTIME_SETTINGS, self.mode,
            [(a.name, a.mode, own) for a, own in zip(self.actuators, owns)], self._design)
        self.rejected = self.binding.rejected
        self.bank = None                # designed by on_configure
        self.lifecycle_state = 'unconfigured'
        self.has_setpoint = False
        self.fault_hold = set()         # indices of faulty actuators (stop_all_on_fault)
        self.estop_commanded = False    # the latest emergency_stop message
        self.estop_held = False         # zero torque until released AND activated again
        self.estop_events = 0
        self.publisher_counts = dict.fromkeys(self.binding.WATCHED_TOPICS, 0)
        self._log = ThrottledLog(self.get_logger(), 2.0)   # every repeated line, per key
        self.add_on_set_parameters_callback(self.settings.propose)
        guard_parameters(self, [TOLERANCE_RULE])   # last: it runs first (no unset, tolerances)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self.binding.create_publishers()
        self._pub_est = (self.create_publisher(JointState, topics.ESTIMATES, ANALYSIS_QOS)
                         if gp('publish_estimates').value else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self._pub_config = self.create_publisher(String, topics.CONTROLLER_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self.create_subscription(Bool, topics.EMERGENCY_STOP, self._on_emergency_stop,
                                 EMERGENCY_STOP_QOS)
        self.binding.create_subscriptions()
        self._steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.trigger == 'timer':
            self._timer = self.create_timer(1.0 / self.rate, self._on_timer, clock=self._steady)
        self._watchdog = self._make_watchdog()
        self._diag_timer = self.create_timer(float(gp('diagnostics_period').value),
                                             self._on_diagnostics_tick, clock=self._steady)
        self.realtime = apply_realtime(self.get_logger(), gp('realtime_priority').value,
                                       gp('lock_memory').value, gp('cpu_affinity').value)
        self._gc = GcControl(gp('gc_control').value)
        self.get_logger().info(self.binding.describe())
        guard_change_state_service(self)
        if gp('autostart').value:
            self._autostart()
        self._gc.start()

    def _safety_monitor(self) -> SafetyMonitor:
        gp = self.get_parameter
        return SafetyMonitor(self.trigger, float(gp('measurement_timeout').value),
                             sec_to_ns(gp('stamp_tolerance').value),
                             jump_threshold=float(gp('time_jump_threshold').value))

    # -- the one actuator of the single-actuator form (tests and tools read these) ----------
    @property
    def controller(self):
        """Return the first (single form: the) actuator's controller, None unconfigured."""
        return self.bank.controllers[0] if self.bank is not None else None

    @property
    def safety(self) -> SafetyMonitor:
        """Return the first (single form: the) actuator's safety monitor."""
        return self.actuators[0].safety

    @property
    def stale(self) -> bool:
        """Whether the watchdog holds zero torque on the first (the) actuator."""
        return self.actuators[0].safety.stale

    steps = property(lambda self: self.actuators[0].steps,
                     doc='Steps of the first (the) actuator.')
    saturated_steps = property(lambda self: self.actuators[0].saturated_steps,
                               doc='Saturated steps of the first (the) actuator.')
    stale_commands = property(lambda self: self.actuators[0].stale_commands,
                              doc='Watchdog zero commands of the first (the) actuator.')
    output_faults = property(lambda self: self.actuators[0].output_faults,
                             doc='Non-finite outputs of the first (the) actuator.')
    _setpoint = property(lambda self: self.actuators[0].setpoint,
                         doc='Setpoint of the first (the) actuator.')
    _engage_pending = property(lambda self: self.actuators[0].engage_pending,
                               doc='Whether the first (the) actuator engages at its next pair.')

    # -- settings ----------------------------------------------------------------------------
    def _config(self, k: int, values: dict) -> ControllerConfig:
        settings = {field: values[name] for name, field in CONFIG_PARAMETERS.items()}
        model = SeaParameters.from_mapping({f: values['model.' + f] for f in MODEL_FIELDS})
        return ControllerConfig.default(self.actuators[k].mode, rate=self.rate, model=model,
                                        **settings)

    def _design(self, k: int, values: dict):
        return make_controller(self._config(k, values))

    def actuator_config(self, k: int) -> ControllerConfig:
        """Return actuator ``k``'s controller configuration (from the parameters if none)."""
        if self.bank is not None:
            return self.bank.controllers[k].config
        return self._config(k, self.settings.values(k))

    def configuration(self) -> dict:
        """Return what this node runs: the controllers' settings (and joints), the node's own."""
        return self.binding.configuration()

    def publish_configuration(self):
        """Publish :meth:`configuration` (latched) on ``controller/configuration``."""
        self._pub_config.publish(configuration_message(self.configuration()))

    def _on_parameters_set(self, params):
        for p in params:
            if p.name == 'measurement_timeout':
                for a in self.actuators:
                    a.safety.timeout = float(p.value)
                self.destroy_timer(self._watchdog)
                self._watchdog = self._make_watchdog()
            elif p.name == 'stamp_tolerance':
                for a in self.actuators:
                    a.safety.tolerance_ns = sec_to_ns(p.value)
            elif p.name == 'time_jump_threshold':
                for a in self.actuators:
                    a.safety.jump_threshold = float(p.value)
        candidates = self.settings.commit()
        for k, controller in candidates.items():
            if self.bank is not None:
                old = self.bank.controllers[k].config
                self.bank.replace(k, controller, bumpless=True)   # state and ramps carried
                self.get_logger().info(self.binding.reconfigured_text(
                    self.actuators[k], old, controller, params))
        if candidates or any(p.name in self.binding.CONFIGURATION_SETTINGS for p in params):
            self.publish_configuration()

    # -- lifecycle ---------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Design the K controllers (one bank); publish the configuration."""
        try:
            controllers = self.settings.build_all()
        except ValueError as exc:
            self._transition_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        for c in controllers:
            c.disengage(0.0)                  # configured, not active: zero torque
        self.bank = ControllerBank(controllers)
        self.lifecycle_state = 'inactive'
        self.publish_configuration()
        self.get_logger().info(self.binding.configured_text(controllers))
        return TransitionCallbackReturn.SUCCESS

    # the hooks of the lifecycle and e-stop contract (nodes/managed.py)
    def _controllers(self) -> list:
        return [] if self.bank is None else list(self.bank.controllers)

    def _arm_engage(self, armed: bool):
        for a in self.actuators:
            a.engage_pending = armed

    def _drop_controllers(self):
        self.bank = None

    def _command_zero_once(self):
        self._publish_zero(self.actuators)

    def _activation_text(self) -> str:
        return self.binding.activation_text()

    # -- inputs (decoded by the binding): validate and store -------------------------------
    def warn_throttled(self, key, text, level='warn'):
        self._log.log(key, text, level)

    def _say(self, event, a, **fields) -> str:
        return self.binding.TEXTS[event].format(name=a.name, **fields)

    def reject_old(self, a, role, stamp_ns):
        a.rejected[role]['old_stamp'] += 1
        self.warn_throttled(self.binding.throttle_key(role), self._say(
            'old', a, role=role, stamp_ns=stamp_ns, last=a.safety.last_stamp_ns))

    def time_reset(self, a, role, stamp_ns):
        self.warn_throttled('reset', self._say('reset', a, role=role, stamp_s=stamp_ns * 1e-9,
                                               threshold=a.safety.jump_threshold))
        if self.active:
            a.engage_pending = True

    def accept_sample(self, a, role, stamp_ns, position, velocity, now) -> bool:
        """Classify a decoded sample of actuator ``a``; hold it unless it is old."""
        verdict = a.safety.classify(stamp_ns)
        if verdict == 'old':
            self.reject_old(a, role, stamp_ns)
            return False
        if verdict == 'reset':
            self.time_reset(a, role, stamp_ns)
        a.store(role, stamp_ns, position, velocity, now)
        return True

    def step_paired(self, actuators):
        """Measurement trigger: step those of ``actuators`` whose held samples now pair."""
        ready = []
        for a in actuators:
            pair = a.safety.measurement_pair()
            if pair is not None:
                ready.append((a, pair))
        if ready:
            self._step(ready)

    def _on_timer(self):
        now = time.monotonic()
        ready = []
        for a in self.actuators:
            pair = a.safety.timer_pair(now)
            if pair is not None:   # None when stale: the watchdog commands zero torque
                ready.append((a, pair))
        if ready:
            self._step(ready)

    # -- the step ----------------------------------------------------------------------------
    def _engage(self, a, controller, theta_m, theta_l):
        a.engage_pending = False
        if self.get_parameter('soft_engage').value:
            velocities = (a.velocities['motor'], a.velocities['load'])
            controller.engage((theta_m, theta_l), None if None in velocities else velocities,
                              ramp_time=float(self.get_parameter('engage_ramp_time').value),
                              setpoint=a.setpoint)
        else:
            controller.reset()   # the zero state at full torque (the paper's start)

    def _step(self, ready):
        """Step the ready actuators (all K > 1 at once: one batched bank step) and publish."""
        bank = self.bank
        if bank is None:
            return           # unconfigured: nothing to answer with
        controllers = bank.controllers
        for a, (_, theta_m, theta_l) in ready:
            if a.engage_pending:
                self._engage(a, controllers[a.index], theta_m, theta_l)
        # K = 1 (and a partial period) takes each controller's own step: the same numbers
        # as the batched one, faster for one
        batched = len(ready) == len(controllers) > 1
        errors = None
        if batched:
            ready.sort(key=_index_of)
            torques = bank.step([(p[1], p[2]) for _, p in ready],
                                [a.setpoint for a, _ in ready]).tolist()
            # the flags are the bank's, in actuator order = the order of ``ready``
            saturated = bank.saturated.tolist()
        else:
            torques, saturated = [], None
            for a, (_, theta_m, theta_l) in ready:
                try:
                    torques.append(controllers[a.index].step((theta_m, theta_l), a.setpoint))
                except ValueError as exc:
                    torques.append(math.nan)
                    errors = errors or {}
                    errors[a.index] = str(exc)
        now = time.monotonic()
        groups = {}
        for i, (a, pair) in enumerate(ready):
            stamp_ns, tau, controller = pair[0], torques[i], controllers[a.index]
            if not math.isfinite(tau):
                # the controller diverged (or refused its input): never send it, start afresh
                a.output_faults += 1
                detail = errors.get(a.index, tau) if errors else tau
                self.warn_throttled('fault', self._say('fault', a, tau=tau, detail=detail),
                                    self.binding.FAULT_LEVEL)
                controller.reset()
                a.engage_pending = self.active
                tau = 0.0
                self._fault(a)
            if a.safety.answered(stamp_ns, now):
                self.warn_throttled('fresh', self._say('fresh', a), 'info')
                self._clear_fault(a)
            a.steps += 1
            if saturated[i] if batched else controller.saturated:
                a.saturated_steps += 1
            entries = groups.get(stamp_ns)
            if entries is None:
                groups[stamp_ns] = [(a, tau)]
            else:
                entries.append((a, tau))
        for stamp_ns, entries in groups.items():
            self._publish(stamp_ns, entries)
        self.binding.published()
        if self._pub_est is not None:
            unsaturated = bank.unsaturated_torque.tolist() if batched else None
            for stamp_ns, entries in groups.items():
                rows = []
                for a, _ in entries:
                    c = controllers[a.index]
                    values = c.estimates().tolist()
                    values += (a.setpoint, a.sent_torque,
                               unsaturated[a.index] if batched else c.unsaturated_torque,
                               c.load_torque_estimate())
                    rows.append((a, c, values))
                self._pub_est.publish(self.binding.estimates_message(stamp_ns, rows))

    def _publish(self, stamp_ns, entries):
        """Publish the torques of ``entries`` ((actuator, torque)), all answering one stamp."""
        if self.zeroed() or (self.stop_all_on_fault and self.fault_hold):
            # checked here, last, whatever a transition or parameter change did
            entries = [(a, 0.0) for a, _ in entries]
        for a, tau in entries:
            a.sent_torque = tau
        self.binding.publish(stamp_ns, entries)

    def _publish_zero(self, actuators):
        groups = {}
        for a in actuators:
            groups.setdefault(max(a.safety.last_stamp_ns, 0), []).append((a, 0.0))
        for stamp_ns, entries in groups.items():
            self._publish(stamp_ns, entries)
        self.binding.published()

    # -- diagnostics (nodes/controller_health.py) -------------------------------------------
    def _count_publishers(self):
        """Count the publishers of the watched topics; WARN when one gets a second."""
        count_publishers(self, self.binding.WATCHED_TOPICS)

    def diagnostic_statuses(self) -> list:
        """Return one DiagnosticStatus per actuator (also published on /diagnostics)."""
        return actuator_statuses(self)

    def diagnostic_status(self) -> DiagnosticStatus:
        """Return the first (single form: the) actuator's health report."""
        return self.diagnostic_statuses()[0]

    def _on_diagnostics_tick(self):
        self._count_publishers()
        self._publish_diagnostics()
        self._gc.collect()         # the safe point: between measurement callbacks

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = self.diagnostic_statuses()
        self._pub_diag.publish(msg)

    def destroy_node(self):
        """Destroy the node (and its lifecycle state machine); give GC back to the process."""
        self._gc.stop()
        super().destroy_node()
        destroy_state_machine(self)

    @property
    def rejected_total(self) -> int:
        """All rejected input messages and joints so far."""
        return self.binding.own_rejections() + \
            sum(sum(sum(c.values()) for c in a.rejected.values()) for a in self.actuators)


def main(args=None):
    """Entry point of ``ros2 run sea_adrc_ros controller_node``."""
    return run_main(ControllerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
