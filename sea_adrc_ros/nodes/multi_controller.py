"""
K-actuator form of the controller node: one node, one batched core, ros2_control-style topics.

``controller_node`` with a non-empty ``actuators`` parameter (``[hip, knee, ankle]``) is a
:class:`MultiControllerNode` (docs/ros.md, "Many actuators"):

* in: ``joint_states`` (sensor_msgs/JointState with the motor and load joints of any
  actuators; a message may hold all 2K joints), ``setpoints`` (std_msgs/Float64MultiArray in
  ``actuators`` order, latched), ``emergency_stop``;
* out: ``torque_commands`` (sensor_msgs/JointState: name = motor joint, effort = torque, stamp
  = the answered sample's), ``effort_commands`` (std_msgs/Float64MultiArray in ``actuators``
  order, for a ros2_control forward_command_controller), ``controller/estimates`` (named
  values ``<actuator>.<name>``), ``/diagnostics`` (one status per actuator),
  ``controller/configuration``.

Every controller setting can be given per actuator as ``<actuator>.<setting>``
(``hip.controller``, ``hip.model.I_L``, ``hip.torque_limit``); an actuator without its own
value takes the node-level one. Settings whose default depends on the mode (the variant, the
bandwidths, ...) follow the node-level value only when it was changed from the node mode's
default or the actuator runs in the node's mode; otherwise they take the actuator's mode's
default. Joints default to ``<actuator>_motor`` / ``<actuator>_load``.

Each actuator has its own :class:`~sea_adrc_ros.core.safety.SafetyMonitor` (pairs matched per
actuator by stamp, time resets, staleness); the K controllers step together as one
:class:`~sea_adrc_ros.core.bank.ControllerBank` when all K pairs of a period are there (the
usual case: one ``joint_states`` with every joint), else each ready controller on its own.
A fault of one actuator (stale measurements, a non-finite output) zeroes that actuator's
torque; with ``stop_all_on_fault`` (default) every actuator's torque, until all are fresh
again, when each soft-engages. The lifecycle and the emergency stop act on all actuators.
"""
import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn
from sea_adrc_ros.core.bank import ControllerBank
from sea_adrc_ros.core.controllers import ControllerConfig, make_controller, VARIANTS
from sea_adrc_ros.core.health import Counters, ERROR, HealthWindow, WARN
from sea_adrc_ros.core.params import SEA_FIELDS, SeaParameters
from sea_adrc_ros.core.safety import SafetyMonitor, Sample, watchdog_period
from sea_adrc_ros.core.settings import (ACTUATOR_NODE_SETTINGS, ACTUATORS_SETTING,
                                        check_actuator_names, CONTROLLER_SETTINGS,
                                        MULTI_ACTUATOR_SETTINGS,
                                        NODE_SETTINGS, REALTIME_SETTINGS, setting,
                                        SettingError)
from sea_adrc_ros.nodes.managed import ManagedTorqueNode
from sea_adrc_ros.nodes.parameters import declare_actuator_settings, declare_settings
from sea_adrc_ros.nodes.process import (destroy_state_machine, guard_change_state_service,
                                        release_state_machine_on_shutdown, Throttle)
from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.msgs import (checked_stamp_ns, configuration_message, forward_command,
                                   joints_of, MessageRejected, named_values, REJECT_REASONS,
                                   sec_to_ns, set_stamp, setpoints_values, torque_commands)
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, COMMAND_QOS, CONFIGURATION_QOS, DIAGNOSTICS_QOS,
                                  EMERGENCY_STOP_QOS, SENSOR_QOS, SETPOINT_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64MultiArray, String

__all__ = ['MultiControllerNode', 'ActuatorState', 'check_actuator_names', 'EXTRA_ESTIMATES']

#: ROS parameter -> ControllerConfig field of the settings that define a controller.
CONFIG_PARAMETERS = {s.name: s.field for s in CONTROLLER_SETTINGS
                     if s.field not in ('mode', 'rate') and not s.field.startswith('model.')}
MODEL_PARAMETERS = tuple('model.' + f for f in SEA_FIELDS)
#: Every per-actuator controller setting (``<actuator>.<name>``), in the table's order.
ACTUATOR_CONTROLLER_SETTINGS = tuple(s for s in CONTROLLER_SETTINGS
                                     if s.name not in ('mode', 'rate'))
#: Values appended to each actuator's estimates (as in the single-actuator node).
EXTRA_ESTIMATES = ('setpoint', 'tau_m', 'tau_unsaturated', 'tau_load_hat')
JOINT_REJECTIONS = REJECT_REASONS + ('old_stamp',)
#: Topics whose publishers are counted: more than one is a WARN.
WATCHED_TOPICS = {'joint_states': topics.JOINT_STATES, 'setpoints': topics.SETPOINTS,
                  'clock': topics.CLOCK}


def _mode_dependent(s) -> bool:
    return s.node_default_for('force') != s.node_default_for('position')


class ActuatorState:
    """
    One actuator of the K-form node: its joints, safety monitor, setpoint and counters.

    Its controller lives in the node's :class:`ControllerBank` (index ``index``).
    """

    def __init__(self, index, name, mode, motor_joint, load_joint, safety: SafetyMonitor):
        self.index, self.name, self.mode = index, name, mode
        self.motor_joint, self.load_joint = motor_joint, load_joint
        self.safety = safety
        self.own = {}                   # its own settings (<name>.<setting>), as given
        self.setpoint = 0.0
        self.engage_pending = False
        self.velocities = {'motor': None, 'load': None}
        self.rejected = {'motor': dict.fromkeys(JOINT_REJECTIONS, 0),
                         'load': dict.fromkeys(JOINT_REJECTIONS, 0)}
        self.received = {'motor': 0, 'load': 0}
        self.steps = 0
        self.saturated_steps = 0
        self.stale_commands = 0
        self.output_faults = 0
        self.sent_torque = 0.0          # the last torque commanded [N m]
        self.health = HealthWindow(time.monotonic(), self.counters())

    def counters(self) -> Counters:
        """Return the counters the health window rates."""
        return Counters(self.steps, self.saturated_steps,
                        sum(sum(c.values()) for c in self.rejected.values()),
                        dict(self.received))


class MultiControllerNode(ManagedTorqueNode, LifecycleNode):
    """K SEAs controlled by one lifecycle node (see the module docstring)."""

    def __init__(self, **kwargs):
        super().__init__('controller_node', **kwargs)
        release_state_machine_on_shutdown(self)
        names = declare_settings(self, [ACTUATORS_SETTING])['actuators']
        if not names:
            raise ValueError('actuators is empty: use ControllerNode (one actuator)')
        self._setup(names)

    # -- construction (also called by ControllerNode when ``actuators`` is non-empty) -------
    def _setup(self, names):
        names = check_actuator_names(names)
        declare_settings(self, [setting('mode')])
        gp = self.get_parameter
        self.mode = gp('mode').value
        if self.mode not in VARIANTS:
            raise ValueError(f'mode must be one of {sorted(VARIANTS)}, got {self.mode!r}')
        declare_settings(self, [s for s in CONTROLLER_SETTINGS if s.name != 'mode'], self.mode)
        declare_settings(self, [s for s in NODE_SETTINGS if s.name not in ACTUATOR_NODE_SETTINGS]
                         + list(REALTIME_SETTINGS) + list(MULTI_ACTUATOR_SETTINGS[1:]),
                         self.mode)
        self.rate = float(gp('rate').value)
        self.trigger = gp('trigger').value
        self.stop_all_on_fault = bool(gp('stop_all_on_fault').value)
        joint_settings = [setting(n) for n in ACTUATOR_NODE_SETTINGS]
        self.actuators = []
        for k, name in enumerate(names):
            own_mode = declare_actuator_settings(self, name, [setting('mode')])
            mode = own_mode.get('mode', self.mode)
            if mode not in VARIANTS:
                raise ValueError(f'{name}.mode must be one of {sorted(VARIANTS)}, got {mode!r}')
            own = declare_actuator_settings(self, name, ACTUATOR_CONTROLLER_SETTINGS, mode)
            joints = declare_actuator_settings(self, name, joint_settings, mode)
            safety = SafetyMonitor(self.trigger, float(gp('measurement_timeout').value),
                                   sec_to_ns(gp('stamp_tolerance').value),
                                   jump_threshold=float(gp('time_jump_threshold').value))
            actuator = ActuatorState(k, name, mode, joints.get('motor_joint', f'{name}_motor'),
                                     joints.get('load_joint', f'{name}_load'), safety)
            actuator.own = own
            self.actuators.append(actuator)
        self.names = names
        joints = [j for a in self.actuators for j in (a.motor_joint, a.load_joint)]
        twice = sorted({j for j in joints if joints.count(j) > 1})
        if twice:
            raise ValueError(f'joints {twice} belong to more than one actuator')
        self._by_joint = {}
        for a in self.actuators:
            self._by_joint[a.motor_joint] = (a, 'motor')
            self._by_joint[a.load_joint] = (a, 'load')
        # the joint layout of the last joint_states (its names) and, if it holds both joints
        # of each actuator it names, (actuator, motor index, load index) per actuator
        self._layout_names = None
        self._layout = None
        self.bank = None
        self.lifecycle_state = 'unconfigured'
        self._candidates = {}
        self.has_setpoint = False
        self.fault_hold = set()          # indices of faulty actuators (stop_all_on_fault)
        self.estop_commanded = False
        self.estop_held = False
        self.estop_events = 0
        self.rejected = {'joint_states': dict.fromkeys(REJECT_REASONS, 0),
                         'setpoints': {'size_mismatch': 0, 'non_finite': 0}}
        self.publisher_counts = dict.fromkeys(WATCHED_TOPICS, 0)
        self._throttle = {key: Throttle(2.0) for key in ('joint_states', 'setpoints', 'stale',
                                                         'fault')}
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

        self._pub_cmd = self.create_publisher(JointState, topics.TORQUE_COMMANDS, COMMAND_QOS)
        self._cmd_all = torque_commands(0, [a.motor_joint for a in self.actuators],
                                        [0.0] * len(self.actuators))
        self._effort_msg = forward_command([0.0] * len(self.actuators), 'actuators')
        self._pub_effort = self.create_publisher(Float64MultiArray, topics.EFFORT_COMMANDS,
                                                 COMMAND_QOS)
        self._pub_est = (self.create_publisher(JointState, topics.ESTIMATES, ANALYSIS_QOS)
                         if gp('publish_estimates').value else None)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               DIAGNOSTICS_QOS)
        self._pub_config = self.create_publisher(String, topics.CONTROLLER_CONFIGURATION,
                                                 CONFIGURATION_QOS)
        self.create_subscription(Bool, topics.EMERGENCY_STOP, self._on_emergency_stop,
                                 EMERGENCY_STOP_QOS)
        self.create_subscription(Float64MultiArray, topics.SETPOINTS, self._on_setpoints,
                                 SETPOINT_QOS)
        self.create_subscription(JointState, topics.JOINT_STATES, self._on_joint_states,
                                 SENSOR_QOS)
        self._steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        if self.trigger == 'timer':
            self._timer = self.create_timer(1.0 / self.rate, self._on_timer, clock=self._steady)
        self._watchdog = self._make_watchdog()
        self._diag_timer = self.create_timer(float(gp('diagnostics_period').value),
                                             self._on_diagnostics_tick, clock=self._steady)
        self.realtime = apply_realtime(self.get_logger(), gp('realtime_priority').value,
                                       gp('lock_memory').value, gp('cpu_affinity').value)
        self._gc = GcControl(gp('gc_control').value)
        described = ', '.join(f'{a.name} ({a.mode}, {a.motor_joint}/{a.load_joint})'
                              for a in self.actuators)
        self.get_logger().info(f'{len(self.actuators)} actuators at {self.rate:g} Hz, trigger '
                               f'{self.trigger}: {described}; stop_all_on_fault '
                               f'{str(self.stop_all_on_fault).lower()}')
        guard_change_state_service(self)
        if gp('autostart').value:
            for trigger, label in ((self.trigger_configure, 'configure'),
                                   (self.trigger_activate, 'activate')):
                self._transition_error = None
                if trigger() != TransitionCallbackReturn.SUCCESS:
                    raise ValueError(f'autostart: {label} failed: {self._transition_error}')
        self._gc.start()

    # -- settings ------------------------------------------------------------------------------
    def _node_values(self) -> dict:
        return {s.name: self.get_parameter(s.name).value for s in ACTUATOR_CONTROLLER_SETTINGS}

    def _effective(self, actuator: ActuatorState, node_values: dict, own: dict) -> dict:
        """Return an actuator's controller settings: its own, else the node-level ones."""
        values = {}
        for s in ACTUATOR_CONTROLLER_SETTINGS:
            if own.get(s.name) is not None:
                values[s.name] = own[s.name]
                continue
            value = node_values[s.name]
            if actuator.mode != self.mode and _mode_dependent(s) \
                    and value == s.node_default_for(self.mode):
                value = s.node_default_for(actuator.mode)     # not chosen: its mode's default
            values[s.name] = value
        return values

    def _config_for(self, actuator: ActuatorState, node_values=None, own=None
                    ) -> ControllerConfig:
        values = self._effective(actuator, self._node_values() if node_values is None
                                 else node_values, actuator.own if own is None else own)
        settings = {field: values[name] for name, field in CONFIG_PARAMETERS.items()}
        model = SeaParameters.from_mapping({f: values['model.' + f] for f in SEA_FIELDS})
        return ControllerConfig.default(actuator.mode, rate=self.rate, model=model, **settings)

    def _design(self, actuator, node_values=None, own=None):
        """Design an actuator's controller; a failure raises ValueError naming it."""
        try:
            return make_controller(self._config_for(actuator, node_values, own))
        except (ValueError, TypeError) as exc:       # DesignError is a ValueError
            raise ValueError(f'{actuator.name}: {exc}') from None

    def configuration(self) -> dict:
        """Return what this node runs: each actuator's controller settings and joints."""
        values = {'actuators': list(self.names), 'node': self.get_fully_qualified_name()}
        values.update({s.name: self.get_parameter(s.name).value
                       for s in NODE_SETTINGS + REALTIME_SETTINGS + MULTI_ACTUATOR_SETTINGS[1:]
                       if s.name not in ACTUATOR_NODE_SETTINGS})
        for a in self.actuators:
            config = self.bank.controllers[a.index].config if self.bank is not None \
                else self._config_for(a)
            entry = config.as_settings()
            entry.update(motor_joint=a.motor_joint, load_joint=a.load_joint)
            values[a.name] = entry
        return values

    def publish_configuration(self):
        """Publish :meth:`configuration` (latched) on ``controller/configuration``."""
        self._pub_config.publish(configuration_message(self.configuration()))

    def _on_set_parameters(self, params) -> SetParametersResult:
        """Validate a change by designing every affected actuator's candidate controller."""
        node_values = self._node_values()
        owns = {a.name: dict(a.own) for a in self.actuators}
        by_name = {s.name: s for s in ACTUATOR_CONTROLLER_SETTINGS}
        node_settings = {s.name: s for s in NODE_SETTINGS + REALTIME_SETTINGS}
        affected = set()
        for p in params:
            head, _, tail = p.name.partition('.')
            if p.name in by_name:
                node_values[p.name] = p.value
                affected.update(a.name for a in self.actuators if owns[a.name].get(p.name) is None)
            elif head in owns and tail in by_name:
                actuator = self.actuators[self.names.index(head)]
                if p.value is not None:
                    try:
                        by_name[tail].check(p.value, actuator.mode)
                    except SettingError as exc:
                        return SetParametersResult(successful=False, reason=f'{head}.{exc}')
                owns[head][tail] = p.value
                affected.add(head)
            elif p.name in node_settings:
                try:
                    node_settings[p.name].check(p.value, self.mode)
                except SettingError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        candidates = {}
        for a in self.actuators:
            if a.name in affected:
                try:
                    candidates[a.index] = (self._design(a, node_values, owns[a.name]),
                                           owns[a.name])
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        self._candidates = candidates
        return SetParametersResult(successful=True)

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
        candidates, self._candidates = self._candidates, {}
        for k, (controller, own) in candidates.items():
            actuator = self.actuators[k]
            actuator.own = {n: v for n, v in own.items() if v is not None}
            if self.bank is not None:
                old = self.bank.controllers[k].config.variant
                self.bank.replace(k, controller, bumpless=True)   # state and ramps carried
                self.get_logger().info(f'{actuator.name}: controller reconfigured: {old} -> '
                                       f'{controller.config.variant}')
        if candidates:
            self.publish_configuration()

    # -- lifecycle -----------------------------------------------------------------------------
    def on_configure(self, state) -> TransitionCallbackReturn:
        """Design the K controllers (one bank); publish the configuration."""
        try:
            controllers = [self._design(a) for a in self.actuators]
        except ValueError as exc:
            self._transition_error = str(exc)
            self.get_logger().error(f'configure failed: {exc}')
            return TransitionCallbackReturn.FAILURE
        for c in controllers:
            c.disengage(0.0)                  # configured, not active: zero torque
        self.bank = ControllerBank(controllers)
        self.lifecycle_state = 'inactive'
        self.publish_configuration()
        self.get_logger().info('configured: ' + ', '.join(
            f'{a.name} {c.config.variant!r}' for a, c in zip(self.actuators, controllers)))
        return TransitionCallbackReturn.SUCCESS

    # -- the hooks of the lifecycle and e-stop contract (nodes/managed.py) --------------------
    TORQUE_SCOPE = ' on every actuator'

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
        return 'active: soft engage of each actuator at its next pair'

    # -- inputs --------------------------------------------------------------------------------
    def _warn(self, key, text):
        if self._throttle[key].ready():
            self.get_logger().warn(text)

    def _on_setpoints(self, msg: Float64MultiArray):
        try:
            values = setpoints_values(msg, len(self.actuators))
        except MessageRejected as exc:
            self.rejected['setpoints'][exc.category] += 1
            self._warn('setpoints', f'rejected setpoints ({exc.category}): {exc.reason}')
            return
        for a, value in zip(self.actuators, values):
            a.setpoint = value
        self.has_setpoint = True

    def _on_joint_states(self, msg: JointState):
        names = msg.name
        if names != self._layout_names:
            self._layout_names, self._layout = list(names), self._pair_layout(names)
        # the usual message (the layout of the last one, both joints of each actuator, all
        # finite) is taken pair by pair: one classification per actuator instead of one per
        # joint; anything else goes joint by joint, with its rejections
        if self._layout is None or not self._take_pairs(msg):
            self._take_joints(msg)

    def _pair_layout(self, names):
        """
        Return ``[(actuator, motor index, load index)]`` for the joints ``names``, or None.

        None unless the names are unique and hold both joints of every actuator they name
        (at least one); the actuators in the order their first joint comes in ``names``, as
        :meth:`_take_joints` takes them.
        """
        index = {name: i for i, name in enumerate(names)}
        if len(index) != len(names):
            return None
        layout = []
        for a in self.actuators:
            i_motor, i_load = index.get(a.motor_joint), index.get(a.load_joint)
            if i_motor is None and i_load is None:
                continue
            if i_motor is None or i_load is None:
                return None
            layout.append((a, i_motor, i_load))
        layout.sort(key=lambda entry: min(entry[1], entry[2]))
        return layout or None

    def _take_pairs(self, msg: JointState) -> bool:
        """
        Take a message of the known layout pair by pair; False (nothing taken) if unusual.

        The same decisions as :meth:`_take_joints` for this message: one stamp for all its
        joints, so an actuator's second joint is classified as its first was (``new`` after
        ``new`` or ``reset``, ``old`` after ``old``).
        """
        positions, velocities = msg.position, msg.velocity
        size = len(self._layout_names)
        if len(positions) != size or len(velocities) not in (0, size) \
                or not math.isfinite(sum(positions)) \
                or (velocities and not math.isfinite(sum(velocities))):
            return False
        try:
            stamp_ns = checked_stamp_ns(msg.header.stamp)
        except MessageRejected:
            return False
        now = time.monotonic()
        taken = []
        for a, i_motor, i_load in self._layout:
            safety = a.safety
            verdict = safety.classify(stamp_ns)
            if verdict == 'old':
                self._reject_old(a, 'motor', stamp_ns)
                self._reject_old(a, 'load', stamp_ns)
                continue
            if verdict == 'reset':
                self._time_reset(a, stamp_ns)
            self._store(a, 'motor', stamp_ns, positions[i_motor],
                        velocities[i_motor] if velocities else None, now)
            self._store(a, 'load', stamp_ns, positions[i_load],
                        velocities[i_load] if velocities else None, now)
            taken.append(a)
        if self.trigger == 'measurement':
            self._step_paired(taken)
        return True

    def _take_joints(self, msg: JointState):
        """Take a ``joint_states`` message joint by joint (any layout; rejections per joint)."""
        try:
            stamp_ns, joints = joints_of(msg)
        except MessageRejected as exc:
            self.rejected['joint_states'][exc.category] += 1
            self._warn('joint_states', f'rejected joint_states ({exc.category}): {exc.reason}')
            return
        now = time.monotonic()
        touched = []
        for joint, (position, velocity) in joints.items():
            entry = self._by_joint.get(joint)
            if entry is None:
                continue                  # another controller's joint: not ours
            actuator, role = entry
            if not math.isfinite(position):
                actuator.rejected[role]['non_finite'] += 1
                self._warn('joint_states', f'rejected {joint} ({actuator.name} {role}): '
                           f'position {position!r}')
                continue
            if self._take(actuator, role, stamp_ns, position, velocity, now) \
                    and actuator not in touched:
                touched.append(actuator)
        if not touched and not any(j in self._by_joint for j in joints):
            self.rejected['joint_states']['unknown_joint'] += 1
            self._warn('joint_states', f'joint_states holds none of our joints: {list(joints)}')
        if self.trigger == 'measurement':
            self._step_paired(touched)

    def _step_paired(self, actuators):
        """Measurement trigger: step those of ``actuators`` whose held samples now pair."""
        ready = []
        for a in actuators:
            pair = a.safety.measurement_pair()
            if pair is not None:
                ready.append((a, pair))
        if ready:
            self._step(ready)

    def _reject_old(self, actuator, role, stamp_ns):
        actuator.rejected[role]['old_stamp'] += 1
        self._warn('joint_states', f'rejected {actuator.name} {role} sample: stamp '
                   f'{stamp_ns} ns is not newer than the last answered '
                   f'{actuator.safety.last_stamp_ns}')

    def _time_reset(self, actuator, stamp_ns):
        self.get_logger().warn(f'{actuator.name}: time reset (stamp {stamp_ns * 1e-9:.9f} s far '
                               'behind the last answered one): observer re-initialised, soft '
                               'engage')
        if self.active:
            actuator.engage_pending = True

    def _take(self, actuator, role, stamp_ns, position, velocity, now) -> bool:
        verdict = actuator.safety.classify(stamp_ns)
        if verdict == 'old':
            self._reject_old(actuator, role, stamp_ns)
            return False
        if verdict == 'reset':
            self._time_reset(actuator, stamp_ns)
        self._store(actuator, role, stamp_ns, position, velocity, now)
        return True

    @staticmethod
    def _store(actuator, role, stamp_ns, position, velocity, now):
        """Hold an accepted sample of ``role`` ('motor' or 'load') and count it."""
        actuator.received[role] += 1
        actuator.velocities[role] = velocity
        sample = Sample(stamp_ns, position, now)
        if role == 'motor':
            actuator.safety.motor = sample
        else:
            actuator.safety.load = sample

    def _on_timer(self):
        now = time.monotonic()
        ready = []
        for a in self.actuators:
            pair = a.safety.timer_pair(now)
            if pair is not None:
                ready.append((a, pair))
        if ready:
            self._step(ready)

    # -- the step ------------------------------------------------------------------------------
    def _step(self, ready):
        """Step the ready actuators (all K at once: one batched bank step) and publish."""
        bank = self.bank
        if bank is None:
            return
        for a, (stamp_ns, theta_m, theta_l) in ready:
            if a.engage_pending:
                a.engage_pending = False
                controller = bank.controllers[a.index]
                if self.get_parameter('soft_engage').value:
                    velocities = (a.velocities['motor'], a.velocities['load'])
                    controller.engage((theta_m, theta_l),
                                      None if None in velocities else velocities,
                                      ramp_time=float(
                                          self.get_parameter('engage_ramp_time').value),
                                      setpoint=a.setpoint)
                else:
                    controller.reset()
        batched = len(ready) == len(self.actuators)
        if batched:
            ordered = sorted(ready, key=lambda item: item[0].index)
            torques = bank.step([(p[1], p[2]) for _, p in ordered],
                                [a.setpoint for a, _ in ordered]).tolist()
            ready = ordered
        else:
            torques = []
            for a, (_, theta_m, theta_l) in ready:
                try:
                    torques.append(bank.controllers[a.index].step((theta_m, theta_l),
                                                                  a.setpoint))
                except ValueError:
                    torques.append(math.nan)
        now = time.monotonic()
        # a batched step's flags are the bank's, in actuator order = the order of ``ready``
        # (each controller's flags are its own steps')
        saturated = bank.saturated.tolist() if batched else None
        groups = {}
        for i, ((a, (stamp_ns, _, _)), tau) in enumerate(zip(ready, torques)):
            if not math.isfinite(tau):
                controller = bank.controllers[a.index]
                a.output_faults += 1
                self._warn('fault', f'{a.name}: controller output not finite ({tau}); zero '
                           'torque, controller reset')
                controller.reset()
                a.engage_pending = self.active
                tau = 0.0
                self._fault(a)
            if a.safety.answered(stamp_ns, now):
                self.get_logger().info(f'{a.name}: fresh measurements again')
                self._clear_fault(a)
            a.steps += 1
            if saturated[i] if batched else bank.controllers[a.index].saturated:
                a.saturated_steps += 1
            groups.setdefault(stamp_ns, []).append((a, tau))
        for stamp_ns, entries in groups.items():
            self._publish(stamp_ns, entries)
        self._publish_efforts()
        if self._pub_est is not None:
            for stamp_ns, entries in groups.items():
                names, data = [], []
                for a, _ in entries:
                    c = bank.controllers[a.index]
                    unsaturated = float(bank.unsaturated_torque[a.index]) if batched \
                        else c.unsaturated_torque
                    values = list(c.estimates()) + [a.setpoint, a.sent_torque, unsaturated,
                                                    c.load_torque_estimate()]
                    names += [f'{a.name}.{n}' for n in c.estimate_names + EXTRA_ESTIMATES]
                    data += values
                self._pub_est.publish(named_values(stamp_ns, names=names, data=data))

    def _zeroed(self) -> bool:
        return self.estop_held or self.estop_commanded

    def _publish(self, stamp_ns, entries):
        """Publish one ``torque_commands`` for ``entries`` ((actuator, torque)), one stamp."""
        zero = self._zeroed() or (self.stop_all_on_fault and bool(self.fault_hold))
        efforts = []
        for a, tau in entries:
            if zero:
                tau = 0.0          # checked here, last, whatever else happened
            a.sent_torque = tau
            efforts.append(tau)
        if len(entries) == len(self.actuators):
            # every actuator, in order (one joint_states per period): one message reused,
            # as building a rosidl message costs more than publishing it
            msg = self._cmd_all
            set_stamp(msg.header.stamp, stamp_ns)
            msg.effort = efforts
        else:
            msg = torque_commands(stamp_ns, [a.motor_joint for a, _ in entries], efforts)
        self._pub_cmd.publish(msg)

    def _publish_efforts(self):
        msg = self._effort_msg
        msg.data = [a.sent_torque for a in self.actuators]
        self._pub_effort.publish(msg)

    def _publish_zero(self, actuators):
        groups = {}
        for a in actuators:
            groups.setdefault(max(a.safety.last_stamp_ns, 0), []).append((a, 0.0))
        for stamp_ns, entries in groups.items():
            self._publish(stamp_ns, entries)
        self._publish_efforts()

    def _fault(self, actuator):
        """Record an actuator's fault; with ``stop_all_on_fault`` zero every torque."""
        if not self.stop_all_on_fault or actuator.index in self.fault_hold:
            return
        if not self.fault_hold:
            self.get_logger().error(f'{actuator.name} faulted: zero torque on every actuator '
                                    'until all are fresh again (stop_all_on_fault)')
            if self.bank is not None:
                for c in self.bank.controllers:
                    c.disengage(0.0)
        self.fault_hold.add(actuator.index)

    def _clear_fault(self, actuator):
        if actuator.index not in self.fault_hold:
            return
        self.fault_hold.discard(actuator.index)
        if not self.fault_hold and self.active:
            self.get_logger().info('every actuator fresh again: soft engage of all')
            for a in self.actuators:
                a.engage_pending = True

    def _make_watchdog(self):
        timeout = self.actuators[0].safety.timeout
        return self.create_timer(watchdog_period(timeout), self._on_watchdog, clock=self._steady)

    def _on_watchdog(self):
        now = time.monotonic()
        stale = []
        for a in self.actuators:
            was_stale = a.safety.stale
            if not a.safety.watchdog(now):
                continue
            if not was_stale:
                self.get_logger().error(f'{a.name}: no fresh measurement pair for '
                                        f'{a.safety.timeout} s: zero torque')
            a.stale_commands += 1
            stale.append(a)
            self._fault(a)
        if stale:
            # stamped with each one's last ANSWERED pair (a lockstep plant never takes it as
            # the answer to the sample it waits on)
            held = stale if not (self.stop_all_on_fault and self.fault_hold) else self.actuators
            self._publish_zero(held)

    # -- diagnostics ---------------------------------------------------------------------------
    def _count_publishers(self):
        for key, topic in WATCHED_TOPICS.items():
            n = self.count_publishers(self.resolve_topic_name(topic))
            if n > 1 and n != self.publisher_counts[key]:
                self.get_logger().warn(f'{n} publishers on {topic}: a second driver, plant or '
                                       'replay on this graph? (one is expected)')
            self.publisher_counts[key] = n

    def diagnostic_statuses(self):
        """Return one DiagnosticStatus per actuator (also published on /diagnostics)."""
        now = time.monotonic()
        statuses = []
        extra = [self.resolve_topic_name(topic) for key, topic in WATCHED_TOPICS.items()
                 if self.publisher_counts[key] > 1]
        for a in self.actuators:
            c = self.bank.controllers[a.index] if self.bank is not None else None
            r = a.health.report(now, a.counters(), stale=a.safety.stale,
                                started=a.safety.last_step is not None,
                                output_faults=a.output_faults, has_setpoint=self.has_setpoint,
                                timeout=a.safety.timeout)
            level, message = r.level, r.message
            if self._zeroed():
                level, message = ERROR, 'emergency stop: zero torque'
            elif self.lifecycle_state != 'active':
                message = f'{self.lifecycle_state}: zero torque'
            elif self.fault_hold and a.index not in self.fault_hold:
                level = max(level, WARN)
                message = 'zero torque: another actuator faulted (stop_all_on_fault)'
            if extra:
                level = max(level, WARN)
                message = f'{message}; more than one publisher on {", ".join(extra)}'
            values = {
                'actuator': a.name, 'mode': a.mode,
                'controller': c.config.variant if c else '',
                'lifecycle_state': self.lifecycle_state, 'trigger': self.trigger,
                'emergency_stop': str(self._zeroed()).lower(),
                'stop_all_on_fault': str(self.stop_all_on_fault).lower(),
                'time_resets': str(a.safety.time_resets),
                'command_rate_hz': f'{r.command_rate:.1f}',
                'motor_rate_hz': f'{r.rates["motor"]:.1f}',
                'load_rate_hz': f'{r.rates["load"]:.1f}',
                'steps': str(a.steps), 'stale': str(a.safety.stale),
                'stale_zero_commands': str(a.stale_commands),
                'saturated_fraction': f'{r.saturated_fraction:.4f}' if r.steps else '0',
                'output_faults': str(a.output_faults),
                'last_torque_nm': repr(a.sent_torque), 'setpoint': repr(a.setpoint),
                'torque_limit_nm': repr(c.config.torque_limit if c else math.nan),
            }
            for role, counts in a.rejected.items():
                for reason, n in counts.items():
                    values[f'rejected.{role}.{reason}'] = str(n)
            statuses.append(DiagnosticStatus(
                level=bytes([level]),
                name=f'{self.get_fully_qualified_name()}: {a.name} SEA {a.mode} controller',
                message=message, hardware_id=f'{a.motor_joint}+{a.load_joint}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        return statuses

    def _on_diagnostics_tick(self):
        self._count_publishers()
        self._publish_diagnostics()
        self._gc.collect()

    def _publish_diagnostics(self):
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.status = self.diagnostic_statuses()
        self._pub_diag.publish(msg)

    def destroy_node(self):
        """Destroy the node (and its lifecycle state machine); give GC back."""
        self._gc.stop()
        super().destroy_node()
        destroy_state_machine(self)

    @property
    def rejected_total(self) -> int:
        """All rejected input messages and joints so far."""
        return sum(sum(c.values()) for c in self.rejected.values()) + \
            sum(sum(sum(c.values()) for c in a.rejected.values()) for a in self.actuators)
