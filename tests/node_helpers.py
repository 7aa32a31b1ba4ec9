"""Helpers for the node tests: a generic probe node and spinning until a deadline."""
from collections import defaultdict
import time

from rclpy.node import Node

from sea_adrc_ros.nodes.common import make_executor, spin_until  # noqa: F401 (re-export)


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
