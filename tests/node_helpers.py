"""Helpers for the node tests: a probe node, a controller rig, spinning until a deadline."""
from collections import defaultdict
import time

from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.nodes.process import make_executor, spin_until  # noqa: F401 (re-export)
from sea_adrc_ros.ros.msgs import joint_state, stamp_to_ns
from sea_adrc_ros.ros.qos import (ANALYSIS_QOS, COMMAND_QOS, DIAGNOSTICS_QOS, EMERGENCY_STOP_QOS,
                                  SENSOR_QOS, SETPOINT_QOS)
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool, Float64


class Probe(Node):
    """A test-side node: subscribes to topics and records what arrives, publishes on demand."""

    def __init__(self, context, name='probe'):
        super().__init__(name, context=context)
        self.received = defaultdict(list)
        self._pubs = {}

    def listen(self, topic, msg_type, qos, callback=None):
        """Record every message on ``topic`` into ``self.received[topic]``."""
        def on_msg(msg, topic=topic):
            self.received[topic].append(msg)
            if callback is not None:
                callback(msg)
        return self.create_subscription(msg_type, topic, on_msg, qos)

    def publisher(self, topic, msg_type, qos):
        """Return a publisher on ``topic`` (created once)."""
        if topic not in self._pubs:
            self._pubs[topic] = self.create_publisher(msg_type, topic, qos)
        return self._pubs[topic]

    def connected(self, topic):
        """Whether our publisher on ``topic`` sees at least one subscription."""
        return self._pubs[topic].get_subscription_count() > 0


def spin_for(executor, seconds):
    """Spin for ``seconds`` of wall time (to let messages that should NOT come, not come)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.01)


MS = 1_000_000


class ControllerRig:
    """The controller node plus a probe: plant, setpoint source, lifecycle client, e-stop."""

    def __init__(self, ctx, listen_estimates=False, **params):
        self.node = ControllerNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.probe = p = Probe(ctx)
        self.motor = p.publisher('motor/joint_state', JointState, SENSOR_QOS)
        self.load = p.publisher('load/joint_state', JointState, SENSOR_QOS)
        self.setpoint = p.publisher('setpoint', Float64, SETPOINT_QOS)
        self.estop = p.publisher('emergency_stop', Bool, EMERGENCY_STOP_QOS)
        p.listen('motor/torque_command', JointState, COMMAND_QOS)
        if listen_estimates:
            p.listen('controller/estimates', JointState, ANALYSIS_QOS)
        p.listen('/diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
        self.change = p.create_client(ChangeState, '/controller_node/change_state')
        self.get = p.create_client(GetState, '/controller_node/get_state')
        self.ex = make_executor(ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(p)
        assert spin_until(self.ex, lambda: self.motor.get_subscription_count()
                          and self.load.get_subscription_count()
                          and self.setpoint.get_subscription_count()
                          and self.estop.get_subscription_count()
                          and p.count_publishers('/motor/torque_command')
                          and self.change.service_is_ready(), timeout=5.0)
        self.k = 0

    @property
    def commands(self):
        return self.probe.received['motor/torque_command']

    def transition(self, transition_id) -> bool:
        future = self.change.call_async(ChangeState.Request(
            transition=Transition(id=transition_id)))
        assert spin_until(self.ex, future.done, timeout=5.0)
        return future.result().success

    def state(self) -> str:
        future = self.get.call_async(GetState.Request())
        assert spin_until(self.ex, future.done, timeout=5.0)
        return future.result().current_state.label

    def send(self, theta_m=0.0, theta_l=0.0, stamp_ns=None, timeout=0.3):
        """
        Publish the next pair; return the answer's torque, or None if none comes in time.

        Stamped ``k`` ms (k counts the pairs sent) unless ``stamp_ns`` is given.
        """
        self.k += 1
        stamp = self.k * MS if stamp_ns is None else stamp_ns
        self.motor.publish(joint_state(stamp, 'motor_joint', theta_m))
        self.load.publish(joint_state(stamp, 'load_joint', theta_l))
        answer = []

        def answered():
            answer[:] = [c for c in self.commands[-3:] if stamp_to_ns(c.header.stamp) == stamp]
            return bool(answer)
        if not spin_until(self.ex, answered, timeout=timeout):
            return None
        return answer[-1].effort[0]

    def status(self):
        """Publish and return the controller's DiagnosticStatus as (level, message, values)."""
        n = len(self.probe.received['/diagnostics'])
        self.node._publish_diagnostics()
        assert spin_until(self.ex, lambda: len(self.probe.received['/diagnostics']) > n, 5.0)
        s = self.probe.received['/diagnostics'][-1].status[0]
        return s.level[0], s.message, {kv.key: kv.value for kv in s.values}

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


def closing_factory(ctx, rig_class):
    """
    Yield a factory of ``rig_class(ctx, **params)`` rigs, then close every one (a fixture body).

    Use as ``yield from closing_factory(ros_context, SomeRig)`` in a fixture.
    """
    made = []

    def make(**params):
        made.append(rig_class(ctx, **params))
        return made[-1]
    yield make
    for r in made:
        r.close()
