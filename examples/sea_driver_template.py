#!/usr/bin/env python3
r"""
A minimal SEA hardware driver that follows the controller's contract.

The contract is docs/ros.md, "The hardware driver's side of the contract". Copy this file
and replace :class:`SimulatedHardware` with your actuator's I/O.

What it does, every ``1/rate`` s on a steady-clock timer:

1. read both encoders at ONE instant and publish ONE ``sensor_msgs/JointState`` on
   ``/joint_states`` with both joints (motor angle theta_M [rad] on the motor side of the
   gearbox, load angle theta_L [rad]; velocities [rad/s] if you have them), ``header.stamp`` =
   the sampling instant;
2. apply the latest ``motor/torque_command`` (``effort[0]`` [N m] for the motor joint), held
   until the next one (zero-order hold);
3. its own watchdog: no command for ``command_timeout`` s -> zero torque (the controller's
   watchdog cannot help if the controller itself dies).

Signs (the model the controller uses, docs/controllers.md): a positive motor torque tau_M
increases theta_M; the spring torque on the load is ``k (theta_M / N - theta_L)``, positive
when the motor side leads; a positive external torque on the load increases theta_L.

Run it against the controller (one message with both joints, so both state topics are
remapped onto ``/joint_states``)::

    python3 examples/sea_driver_template.py --ros-args -p rate:=1000.0
    ros2 run sea_adrc_ros controller_node --ros-args -p motor_joint:=sea_motor \\
        -p load_joint:=sea_load -r motor/joint_state:=/joint_states \\
        -r load/joint_state:=/joint_states
"""
import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.nodes.common import run_main
from sea_adrc_ros.ros.msgs import MessageRejected, torque_from_command
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState


class SimulatedHardware:
    """
    Stand-in for the actuator's I/O: replace ``read`` and ``write`` with your bus calls.

    Here the Table 1 SEA (``core.plant.SeaPlant``), advanced by the wall time between reads.
    """

    def __init__(self, rate: float, load_torque=None):
        self.dt = 1.0 / rate
        self.plant = SeaPlant(SeaParameters(), self.dt, load_torque=load_torque)
        self.torque = 0.0

    def read(self):
        """Return ``(theta_m, omega_m, theta_l, omega_l)`` [rad, rad/s] sampled now."""
        theta_m, theta_l = self.plant.measure()
        x = self.plant.x
        return theta_m, float(x[2]), theta_l, float(x[3])

    def write(self, torque: float):
        """Command the motor torque [N m] (held until the next write)."""
        self.torque = float(torque)

    def advance(self):
        """Advance the simulation one period with the held torque (simulation only)."""
        self.plant.step(self.torque)


class SeaDriver(Node):
    """The driver node: sample, publish, apply the latest command, own watchdog."""

    def __init__(self, hardware=None, **kwargs):
        super().__init__('sea_driver', **kwargs)
        self.rate = float(self.declare_parameter('rate', 1000.0).value)
        self.motor_joint = self.declare_parameter('motor_joint', 'sea_motor').value
        self.load_joint = self.declare_parameter('load_joint', 'sea_load').value
        self.command_timeout = float(self.declare_parameter('command_timeout', 0.05).value)
        self.hardware = hardware or SimulatedHardware(self.rate)
        self.samples = 0
        self.commands = 0
        self.watchdog_zeros = 0
        self.last_torque = 0.0
        self._last_command = -math.inf     # monotonic time of the last valid command [s]
        self._pub = self.create_publisher(JointState, '/joint_states', SENSOR_QOS)
        self.create_subscription(JointState, 'motor/torque_command', self._on_command,
                                 COMMAND_QOS)
        self._msg = JointState()
        self._msg.name = [self.motor_joint, self.load_joint]
        self.create_timer(1.0 / self.rate, self._on_tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'SEA driver at {self.rate:g} Hz, joints {self.motor_joint!r}/'
                               f'{self.load_joint!r}, command timeout {self.command_timeout} s')

    def _on_tick(self):
        if time.monotonic() - self._last_command > self.command_timeout:
            if self.last_torque != 0.0 or self.commands:
                self.watchdog_zeros += 1
            self.last_torque = 0.0
            self.hardware.write(0.0)        # driver-side watchdog: no fresh command
        if hasattr(self.hardware, 'advance'):
            self.hardware.advance()
        theta_m, omega_m, theta_l, omega_l = self.hardware.read()
        msg = self._msg
        msg.header.stamp = self.get_clock().now().to_msg()   # the sampling instant
        msg.position = [theta_m, theta_l]
        msg.velocity = [omega_m, omega_l]
        self._pub.publish(msg)
        self.samples += 1

    def _on_command(self, msg: JointState):
        try:
            _, torque = torque_from_command(msg, self.motor_joint)
        except MessageRejected as exc:
            self.get_logger().warn(f'torque command rejected: {exc.reason}',
                                   throttle_duration_sec=2.0)
            return
        self._last_command = time.monotonic()
        self.commands += 1
        self.last_torque = torque
        self.hardware.write(torque)


def main(args=None):
    """Run the driver until SIGINT/SIGTERM."""
    return run_main(SeaDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
