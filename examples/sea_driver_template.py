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

K actuators (``-p actuators:="[hip, knee, ankle]"``; docs/ros.md, "Many actuators"): one
``/joint_states`` with the 2K joints ``<name>_motor`` / ``<name>_load``, and the commands of
``torque_commands`` (one entry per motor joint, ``effort`` [N m]), each actuator with its own
zero-order hold and watchdog::

    python3 examples/sea_driver_template.py --ros-args -p actuators:="[hip, knee, ankle]"
    ros2 run sea_adrc_ros controller_node --ros-args -p actuators:="[hip, knee, ankle]" \\
        -r joint_states:=/joint_states
"""
import math
import time

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.core.params import SeaParameters
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.nodes.process import run_main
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
        self.actuators = list(self.declare_parameter(
            'actuators', Parameter.Type.STRING_ARRAY).get_parameter_value().string_array_value)
        self.command_timeout = float(self.declare_parameter('command_timeout', 0.05).value)
        if self.actuators:        # K form: joints <name>_motor / <name>_load
            self.joints = [(f'{a}_motor', f'{a}_load') for a in self.actuators]
            command_topic = 'torque_commands'
        else:
            self.joints = [(self.declare_parameter('motor_joint', 'sea_motor').value,
                            self.declare_parameter('load_joint', 'sea_load').value)]
            command_topic = 'motor/torque_command'
        self.motor_joint, self.load_joint = self.joints[0]
        self.hardware = hardware or [SimulatedHardware(self.rate) for _ in self.joints]
        if not isinstance(self.hardware, (list, tuple)):
            self.hardware = [self.hardware]
        self.samples = 0
        self.commands = 0
        self.watchdog_zeros = 0
        self.last_torques = [0.0] * len(self.joints)
        self._last_command = [-math.inf] * len(self.joints)   # monotonic time [s], per motor
        self._index = {motor: i for i, (motor, _) in enumerate(self.joints)}
        self._pub = self.create_publisher(JointState, '/joint_states', SENSOR_QOS)
        self.create_subscription(JointState, command_topic, self._on_command, COMMAND_QOS)
        self._msg = JointState()
        self._msg.name = [joint for pair in self.joints for joint in pair]
        self.create_timer(1.0 / self.rate, self._on_tick,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'SEA driver at {self.rate:g} Hz, joints {self._msg.name}, '
                               f'command timeout {self.command_timeout} s')

    @property
    def last_torque(self) -> float:
        """Return the first actuator's held torque [N m] (the single-actuator form's)."""
        return self.last_torques[0]

    def _on_tick(self):
        now = time.monotonic()
        positions, velocities = [], []
        for i, hardware in enumerate(self.hardware):
            if now - self._last_command[i] > self.command_timeout:
                if self.last_torques[i] != 0.0 or self.commands:
                    self.watchdog_zeros += 1
                self.last_torques[i] = 0.0
                hardware.write(0.0)        # driver-side watchdog: no fresh command
            if hasattr(hardware, 'advance'):
                hardware.advance()
            theta_m, omega_m, theta_l, omega_l = hardware.read()
            positions += [theta_m, theta_l]
            velocities += [omega_m, omega_l]
        msg = self._msg
        msg.header.stamp = self.get_clock().now().to_msg()   # the sampling instant
        msg.position = positions
        msg.velocity = velocities
        self._pub.publish(msg)
        self.samples += 1

    def _on_command(self, msg: JointState):
        now = time.monotonic()
        for motor, i in self._index.items():
            if motor not in msg.name:
                continue                   # a command for other actuators only
            try:
                _, torque = torque_from_command(msg, motor)
            except MessageRejected as exc:
                self.get_logger().warn(f'torque command rejected: {exc.reason}',
                                       throttle_duration_sec=2.0)
                continue
            self._last_command[i] = now
            self.commands += 1
            self.last_torques[i] = torque
            self.hardware[i].write(torque)


def main(args=None):
    """Run the driver until SIGINT/SIGTERM."""
    return run_main(SeaDriver, args)


if __name__ == '__main__':
    raise SystemExit(main())
