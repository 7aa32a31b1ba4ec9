"""Helpers shared by the recorder/replay tests (real rclpy, no mocks)."""
import json

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, String

SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                        reliability=ReliabilityPolicy.BEST_EFFORT)
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                         reliability=ReliabilityPolicy.RELIABLE)
SETPOINT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
CONFIGURATION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                               reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.TRANSIENT_LOCAL)

# topic -> (type, QoS the test publisher offers)
PACKAGE_TOPICS = {
    '/motor/joint_state': (JointState, SENSOR_QOS),
    '/load/joint_state': (JointState, SENSOR_QOS),
    '/setpoint': (Float64, SETPOINT_QOS),
    '/motor/torque_command': (JointState, COMMAND_QOS),
    '/controller/estimates': (JointState, SENSOR_QOS),
    '/plant/true_state': (JointState, SENSOR_QOS),
    '/clock': (Clock, SENSOR_QOS),
    '/diagnostics': (DiagnosticArray, COMMAND_QOS),
    '/controller/configuration': (String, CONFIGURATION_QOS),
    '/plant/configuration': (String, CONFIGURATION_QOS),
}


def make_message(topic, k):
    """Build a message for ``topic`` whose content encodes the step ``k`` (all fields used)."""
    cls = PACKAGE_TOPICS[topic][0]
    if cls is Float64:
        return Float64(data=0.5 * k)
    if cls is String:
        return String(data=f'{{"topic": "{topic}", "k": {k}}}')
    if cls is Clock:
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(1_000_000 * (k + 1), 1_000_000_000)
        return msg
    if cls is DiagnosticArray:
        msg = DiagnosticArray()
        msg.header.stamp.sec = k
        msg.status = [DiagnosticStatus(level=DiagnosticStatus.WARN, name='sea/plant',
                                       message=f'step {k}', hardware_id='sim',
                                       values=[KeyValue(key='k', value=str(k))])]
        return msg
    msg = JointState()
    msg.header.stamp.sec, msg.header.stamp.nanosec = k, 7
    msg.header.frame_id = topic
    if topic in ('/controller/estimates', '/plant/true_state'):
        msg.name = ['theta_m', 'omega_m', 'f1_hat']
        msg.position = [0.1 * k, -0.2 * k, 1e-3 * k]
    elif topic == '/motor/torque_command':
        msg.name = ['motor']
        msg.effort = [0.01 * k]
    else:
        msg.name = ['joint']
        msg.position = [0.001 * k]
        msg.velocity = [2.0 * k]
    return msg


def step_of(topic, msg):
    """Inverse of :func:`make_message`: the step a (deserialized) message was made for."""
    if topic == '/setpoint':
        return round(msg.data / 0.5)
    if topic == '/clock':
        return round((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) / 1_000_000) - 1
    if topic.endswith('/configuration'):
        return json.loads(msg.data)['k']
    return msg.header.stamp.sec


def close_executor(executor):
    """Destroy every node of ``executor``, then shut it down (fixture teardown)."""
    for node in list(executor.get_nodes()):
        executor.remove_node(node)
        node.destroy_node()
    executor.shutdown()
