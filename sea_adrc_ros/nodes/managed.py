"""
The lifecycle and emergency-stop contract both controller nodes share (issue 8, docs/ros.md).

:class:`~sea_adrc_ros.nodes.controller_node.ControllerNode` (one actuator) and
:class:`~sea_adrc_ros.nodes.multi_controller.MultiControllerNode` (K actuators) are
``rclpy.lifecycle`` nodes with one contract:

* **activate** arms a soft engage at the next measurement pair (each actuator's own pair);
  it is refused while an emergency stop is in force and clears a released one;
* **deactivate** ramps every torque to zero over ``stop_ramp_time``, then answers with zero;
* **cleanup** and **error** drop the controllers (pairs are no longer answered);
  **shutdown** commands zero torque once first;
* ``emergency_stop`` ``true`` zeroes every torque at once and deactivates; ``false``
  releases it, and the torque stays zero until the next activation.

Each node provides the hooks over its controllers: :meth:`_controllers`, :meth:`_arm_engage`,
:meth:`_drop_controllers`, :meth:`_command_zero_once` and :meth:`_activation_text`.
"""
from rclpy.lifecycle import TransitionCallbackReturn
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
    * ``_publish_diagnostics()``: publish the node's status now.
    """

    TORQUE_SCOPE = ''
    """What the e-stop zeroes, in its log line ('' one actuator, ' on every actuator' K)."""

    # -- lifecycle ---------------------------------------------------------------------------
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
            self.get_logger().error(f'EMERGENCY STOP: zero torque{self.TORQUE_SCOPE} until '
                                    'released (false) and activated again')
        else:
            self.get_logger().warn('emergency stop released: zero torque until the next '
                                   'activation')
        self._publish_diagnostics()
