"""
Only the controller node, driven by a hardware-driver stand-in written here.

The driver is a plain rclpy node around ``core.plant.SeaPlant`` (not the package's plant node),
publishing what a real driver would: ONE ``/joint_states`` with both joints; the controller's
two state topics are remapped onto it. The loop must equal the offline runner exactly.
"""
from dataclasses import replace
import os

from node_helpers import make_executor, spin_until
import numpy as np
from rclpy.node import Node
from sea_adrc_ros.core.plant import SeaPlant
from sea_adrc_ros.core.runner import run_scenario
from sea_adrc_ros.core.scenario import load_scenario
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS, SETPOINT_QOS
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

HERE = os.path.dirname(os.path.abspath(__file__))


class Driver(Node):
    """A driver: samples both encoders into one JointState, applies the commanded effort."""

    def __init__(self, context, plant, steps, setpoint_profile):
        super().__init__('sea_driver', context=context)
        self.plant, self.steps, self.k = plant, steps, 0
        self.profile = setpoint_profile
        self.thetas, self.taus = [], []
        self.js = self.create_publisher(JointState, '/joint_states', SENSOR_QOS)
        self.sp = self.create_publisher(Float64, '/setpoint', SETPOINT_QOS)
        self.create_subscription(JointState, '/motor/torque_command', self.on_cmd,
                                 COMMAND_QOS)

    def sample(self):
        t = self.plant.t
        # setpoint(t_k) goes out just before sample k (the events executor delivers in order)
        self.sp.publish(Float64(data=self.profile.value(t)))
        y = self.plant.measure()
        self.thetas.append(y)
        msg = JointState()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(round(t * 1e9), 10 ** 9)
        msg.name = ['sea_load', 'sea_motor', 'wrist']     # any order, extra joints
        msg.position = [y[1], y[0], 0.0]
        msg.velocity = [float(self.plant.x[3]), float(self.plant.x[2]), 0.0]
        self.pending = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        self.js.publish(msg)

    def on_cmd(self, msg):
        if (msg.header.stamp.sec, msg.header.stamp.nanosec) != self.pending:
            return
        assert list(msg.name) == ['sea_motor']
        tau = msg.effort[0]
        self.taus.append(tau)
        self.plant.step(tau)
        self.k += 1
        if self.k < self.steps:
            self.sample()


def test_controller_alone_with_a_joint_states_driver_equals_offline(ros_context):
    scenario = replace(load_scenario(os.path.join(HERE, '..', 'config', 'scenarios',
                                                  'force_nominal.yaml')), duration=0.3)
    variant = 'model_eso'
    cfg = scenario.controller_config(variant)
    from rclpy.parameter import Parameter
    from sea_adrc_ros.core.profiles import profile_from_spec
    ctrl = ControllerNode(
        context=ros_context,
        cli_args=['--ros-args', '-r', 'motor/joint_state:=/joint_states',
                  '-r', 'load/joint_state:=/joint_states'],
        parameter_overrides=[Parameter('controller', value=variant),
                             Parameter('motor_joint', value='sea_motor'),
                             Parameter('load_joint', value='sea_load'),
                             Parameter('measurement_timeout', value=30.0),
                             # the offline runner's controller: zero state, no limits
                             Parameter('soft_engage', value=False),
                             Parameter('torque_limit', value=float('inf')),
                             Parameter('torque_rate_limit', value=float('inf'))])
    plant = SeaPlant(scenario.plant, cfg.dt, load_torque=scenario.load_torque,
                     noise_std_deg=scenario.noise_std_deg, seed=scenario.seed)
    # setpoint: a step inside the short run, published before each sample by the driver
    sp_spec = {'type': 'step', 'time': 0.1, 'initial': 0.0, 'final': 1.0}
    driver = Driver(ros_context, plant, scenario.steps, profile_from_spec(sp_spec))
    ex = make_executor(ros_context)
    ex.add_node(ctrl)
    ex.add_node(driver)
    assert spin_until(ex, lambda: driver.js.get_subscription_count() >= 2
                      and driver.sp.get_subscription_count()
                      and driver.count_publishers('/motor/torque_command'), timeout=10.0)
    try:
        driver.sample()
        assert spin_until(ex, lambda: driver.k >= scenario.steps, timeout=60.0), driver.k
    finally:
        ex.shutdown()
        ctrl.destroy_node()
        driver.destroy_node()
    # the same loop offline
    offline = run_scenario(replace(scenario, setpoint=sp_spec), variant)
    np.testing.assert_allclose(driver.taus, offline.columns['tau_m'], rtol=0, atol=1e-12)
    assert ctrl.rejected_total == 0 and ctrl.steps == scenario.steps
    assert np.ptp(driver.taus) > 0
