"""
The lifecycle, emergency-stop and watchdog contract of the controller node (docs/ros.md).

:class:`~sea_adrc_ros.nodes.controller_node.ControllerNode` (K >= 1 actuators) is an
``rclpy.lifecycle`` node with one contract:

* **activate** arms a soft engage at the next measurement pair (each actuator's own pair);
  it is refused while an emergency stop is in force and clears a released one;
* **deactivate** ramps every torque to zero over ``stop_ramp_time``, then answers with zero;
* **cleanup** and **error** drop the controllers (pairs are no longer answered);
  **shutdown** commands zero torque once first;
* ``emergency_stop`` ``true`` zeroes every torque at once and deactivates; ``false``
  releases it, and the torque stays zero until the next activation;
* the watchdog zeroes an actuator's torque when its measurements are stale; a fault (stale,
  or a non-finite output) with ``stop_all_on_fault`` zeroes every actuator's until all are
  fresh again, when each soft-engages.

The node provides the hooks over its controllers (listed in :class:`ManagedTorqueNode`).
"""
import time

from rclpy.lifecycle import TransitionCallbackReturn
from sea_adrc_ros.core.safety import watchdog_period
from sea_adrc_ros.ros import contract as topics
from std_msgs.msg import Bool

__all__ = ['ManagedTorqueNode']


class ManagedTorqueNode:
    """
    Lifecycle transitions and the emergency stop for a node that commands motor torques.

    A mixin placed before ``LifecycleNode`` in the bases. The node keeps
    ``lifecycle_state`` (a name), ``estop_commanded``, ``estop_held``, ``estop_events`` and
    ``_transition_error``, and defines these hooks over its controllers:

    * ``_controllers() -> list``: the live controllers (empty when unconfigured);
    * ``_arm_engage(armed)``: arm (or disarm) the soft engage at each actuator's next pair;
    * ``_drop_controllers()``: forget the controllers (no pair is answered until the next
      configure);
    * ``_command_zero_once()``: publish one zero-torque command to every actuator;
    * ``_activation_text() -> str``: the log line of a successful activation;
    * ``_publish_diagnostics()``: publish the node's status now;
    * ``_publish_zero(actuators)``: command zero torque to ``actuators`` (each stamped with
      its last answered pair);
    * ``_say(event, actuator, **fields) -> str``: the log line of ``event`` ('stale').

    For the watchdog and the fault hold it keeps ``actuators`` (each with its ``safety``
    monitor), ``bank``, ``fault_hold``, ``stop_all_on_fault`` and ``_steady``.
    """

    TORQUE_SCOPE = ''
    """What the e-stop zeroes, in its log line (the node sets its topic binding's)."""

    # -- lifecycle ---------------------------------------------------------------------------
    def _autostart(self):
        """Configure and activate at start; a failure raises its reason (one line)."""
        for trigger, label in ((self.trigger_configure, 'configure'),
                               (self.trigger_activate, 'activate')):
            self._transition_error = None
            if trigger() != TransitionCallbackReturn.SUCCESS:
                raise ValueError(f'autostart: {label} failed: {self._transition_error}')

    def on_activate(self, state) -> TransitionCallbackReturn:
        """Arm the soft engage at the next pair; refused while an emergency stop is in force."""
        if self.estop_commanded:
            self._transition_error = 'emergency stop in force: publish false on ' \
                f'{topics.EMERGENCY_STOP} first'
            self.get_logger().error(f'activate refused: {self._transition_error}')
            return TransitionCallbackReturn.FAILURE
        if self.estop_held:
            self.estop_held = False
            self.get_logger().warn('emergency stop released by activation')
        self._arm_engage(True)
        self.lifecycle_state = 'active'
        self.get_logger().info(self._activation_text())
        return TransitionCallbackReturn.SUCCESS

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        """Ramp every torque to zero over ``stop_ramp_time``, then answer with zero torque."""
        self._deactivate()
        return TransitionCallbackReturn.SUCCESS

    def _deactivate(self, ramp_time=None):
        ramp = float(self.get_parameter('stop_ramp_time').value if ramp_time is None
                     else ramp_time)
        self._arm_engage(False)
        for controller in self._controllers():
            controller.disengage(ramp)
        self.lifecycle_state = 'inactive'
        self.get_logger().info(f'inactive: torque ramps to zero over {ramp:g} s')

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        """Drop the controllers: pairs are no longer answered."""
        self._drop_controllers()
        self.lifecycle_state = 'unconfigured'
        self.get_logger().info('cleaned up: unconfigured')
        return TransitionCallbackReturn.SUCCESS

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        """Command zero torque once and stop answering."""
        if self._controllers() and self.context.ok():
            self._command_zero_once()
        self._drop_controllers()
        self.lifecycle_state = 'finalized'
        return TransitionCallbackReturn.SUCCESS

    def on_error(self, state) -> TransitionCallbackReturn:
        """Any transition error: zero torque, back to unconfigured."""
        self._drop_controllers()
        self.lifecycle_state = 'unconfigured'
        self.get_logger().error('lifecycle error: zero torque, unconfigured')
        return TransitionCallbackReturn.SUCCESS

    @property
    def active(self) -> bool:
        """Return True in the lifecycle state 'active' (the controllers' torques go out)."""
        return self.lifecycle_state == 'active'

    # -- emergency stop ----------------------------------------------------------------------
    def _on_emergency_stop(self, msg: Bool):
        stop = bool(msg.data)
        if stop == self.estop_commanded:
            return
        self.estop_commanded = stop
        self.estop_events += 1
        if stop:
            self.estop_held = True
            self._arm_engage(False)
            for controller in self._controllers():
                controller.disengage(0.0)
            if self.active:
                self.lifecycle_state = 'inactive'
                self.trigger_deactivate()
            self.warn_throttled('estop', f'EMERGENCY STOP: zero torque{self.TORQUE_SCOPE} '
                                'until released (false) and activated again', 'error')
        else:
            self.warn_throttled('estop released', 'emergency stop released: zero torque '
                                'until the next activation')
        self._publish_diagnostics()

    # -- faults and the watchdog -------------------------------------------------------------
    def zeroed(self) -> bool:
        return self.estop_held or self.estop_commanded

    def _fault(self, actuator):
        """Record an actuator's fault; with ``stop_all_on_fault`` zero every torque."""
        if not self.stop_all_on_fault or actuator.index in self.fault_hold:
            return
        if not self.fault_hold:
            self.warn_throttled('hold', f'{actuator.name} faulted: zero torque on every '
                                'actuator until all are fresh again (stop_all_on_fault)', 'error')
            if self.bank is not None:
                for c in self.bank.controllers:
                    c.disengage(0.0)
        self.fault_hold.add(actuator.index)

    def _clear_fault(self, actuator):
        if actuator.index not in self.fault_hold:
            return
        self.fault_hold.discard(actuator.index)
        if not self.fault_hold and self.active:
            self.warn_throttled('hold released', 'every actuator fresh again: soft engage of '
                                'all', 'info')
            for a in self.actuators:
                a.engage_pending = True

    def _make_watchdog(self):
        """Create the stale-data check timer: four per measurement timeout, at most 500 Hz."""
        return self.create_timer(watchdog_period(self.actuators[0].safety.timeout),
                                 self._on_watchdog, clock=self._steady)

    def _on_watchdog(self):
        now = time.monotonic()
        stale = []
        for a in self.actuators:
            was_stale = a.safety.stale
            if not a.safety.watchdog(now):
                continue     # fresh, or not started (nothing to hold)
            if not was_stale:
                self.warn_throttled('stale', self._say('stale', a, timeout=a.safety.timeout),
                                    'error')
            a.stale_commands += 1
            stale.append(a)
            self._fault(a)
        if stale:
            # Stamped with each one's last ANSWERED pair: a driver applies it (latest
            # command), but a lockstep plant never takes it as the answer to the sample it
            # waits on.
            held = stale if not (self.stop_all_on_fault and self.fault_hold) else self.actuators
            self._publish_zero(held)
