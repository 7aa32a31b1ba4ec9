"""
A flood of time resets (issue 23, cases 23 and 7): a bounded log, every reset still counted.

A driver whose clock keeps jumping back (two clocks interleaved, a load clock far behind the
motor's) makes the controller re-engage on every jump; each used to be one WARN line (1,679
in a few seconds). They are throttled like rejections: at most one line per throttle period,
and the next line that goes out says how many were suppressed, so the lines plus the counts
they report add up to every reset. The diagnostics count every reset. Both topic bindings.
"""
import time

from diagnostic_msgs.msg import DiagnosticArray
from node_helpers import make_executor, MS, Probe, spin_for, spin_until
import pytest
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.controller_node import ControllerNode
from sea_adrc_ros.ros.msgs import joint_state, stamp_to_ns
from sea_adrc_ros.ros.qos import COMMAND_QOS, DIAGNOSTICS_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

RESETS = 40            # time resets in the flood
PERIOD_S = 2.0         # the nodes' log throttle period [s] (docs/errors.md)
FLAPS = 15             # stale -> fresh cycles of a flapping encoder
DRIVER_S = 10_000      # the driver's clock before it keeps jumping back [ms]
RESET_WORDS = 'time reset'    # both bindings' WARN


class Rig:
    """The controller node in one binding and a probe that sends pairs and reads answers."""

    def __init__(self, ctx, binding, timeout=30.0):
        params = {'measurement_timeout': timeout}
        if binding == 'K form':
            params['actuators'] = ['hip']
        self.binding = binding
        self.node = ControllerNode(context=ctx, parameter_overrides=[
            Parameter(k, value=v) for k, v in params.items()])
        self.probe = p = Probe(ctx)
        if binding == 'K form':
            self.topics = [p.publisher('joint_states', JointState, SENSOR_QOS)]
            self.commands = 'torque_commands'
        else:
            self.topics = [p.publisher('motor/joint_state', JointState, SENSOR_QOS),
                           p.publisher('load/joint_state', JointState, SENSOR_QOS)]
            self.commands = 'motor/torque_command'
        p.listen(self.commands, JointState, COMMAND_QOS)
        p.listen('/diagnostics', DiagnosticArray, DIAGNOSTICS_QOS)
        self.ex = make_executor(ctx)
        self.ex.add_node(self.node)
        self.ex.add_node(p)
        assert spin_until(self.ex, lambda: all(t.get_subscription_count() for t in self.topics)
                          and p.count_publishers('/' + self.commands), timeout=5.0)

    def send(self, stamp_ns) -> bool:
        """Publish one motor/load pair stamped ``stamp_ns``; return whether it was answered."""
        if self.binding == 'K form':
            msg = JointState(name=['hip_motor', 'hip_load'], position=[0.0, 0.0])
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 10**9)
            self.topics[0].publish(msg)
        else:
            self.topics[0].publish(joint_state(stamp_ns, 'motor_joint', 0.0))
            self.topics[1].publish(joint_state(stamp_ns, 'load_joint', 0.0))
        received = self.probe.received[self.commands]
        return spin_until(self.ex, lambda: any(
            stamp_to_ns(c.header.stamp) == stamp_ns for c in received[-3:]), timeout=5.0)

    def time_resets_diagnosed(self) -> str:
        """Publish the diagnostics; return the first actuator's ``time_resets`` value."""
        statuses = self.probe.received['/diagnostics']
        n = len(statuses)
        self.node._publish_diagnostics()
        assert spin_until(self.ex, lambda: len(statuses) > n, 5.0)
        return {kv.key: kv.value for kv in statuses[-1].status[0].values}['time_resets']

    def close(self):
        self.ex.shutdown()
        self.node.destroy_node()
        self.probe.destroy_node()


@pytest.fixture
def rig(ros_context):
    made = []

    def make(binding, **params):
        made.append(Rig(ros_context, binding, **params))
        return made[-1]
    yield make
    for r in made:
        r.close()


def _suppressed(line) -> int:
    """Return the count of suppressed lines a throttled line reports (0 if none)."""
    head, sep, _ = line.partition(' more like this suppressed')
    return int(head.rsplit('(', 1)[1]) if sep else 0


@pytest.mark.parametrize('binding', ['single', 'K form'])
def test_a_flood_of_time_resets_logs_a_bounded_number_of_lines(rig, capfd, binding):
    r = rig(binding)
    capfd.readouterr()
    start = time.monotonic()
    for i in range(RESETS):
        assert r.send((DRIVER_S + i) * MS)        # one clock ...
        assert r.send((i + 1) * MS)               # ... and one far behind it: a time reset
    elapsed = time.monotonic() - start
    assert r.node.safety.time_resets == RESETS
    assert r.time_resets_diagnosed() == str(RESETS)
    flood = [line for line in capfd.readouterr().err.splitlines() if RESET_WORDS in line]
    print(f'{len(flood)} lines for {RESETS} resets in {elapsed:.2f} s')
    assert 1 <= len(flood) <= 1 + int(elapsed / PERIOD_S) + 1, flood
    assert '[WARN]' in flood[0] and _suppressed(flood[0]) == 0
    # one throttle period later, the next reset's line reports the ones suppressed
    spin_for(r.ex, PERIOD_S)
    assert r.send((DRIVER_S + RESETS) * MS) and r.send((RESETS + 1) * MS)
    assert r.time_resets_diagnosed() == str(RESETS + 1)
    last = [line for line in capfd.readouterr().err.splitlines() if RESET_WORDS in line]
    assert len(last) == 1, last
    lines = flood + last
    assert len(lines) + sum(_suppressed(line) for line in lines) == RESETS + 1, lines


@pytest.mark.parametrize('binding', ['single', 'K form'])
def test_a_flapping_encoder_logs_stale_and_fresh_a_bounded_number_of_times(rig, capfd,
                                                                           binding):
    """Each pair after a silence longer than the timeout: stale (ERROR), then fresh again."""
    r = rig(binding, timeout=0.005)
    capfd.readouterr()
    a = r.node.actuators[0]
    start = time.monotonic()
    for i in range(FLAPS):
        zeros = a.stale_commands
        assert r.send((i + 1) * MS)
        assert spin_until(r.ex, lambda: a.stale_commands > zeros, timeout=5.0)  # stale again
    elapsed = time.monotonic() - start
    err = capfd.readouterr().err.splitlines()
    stale = [line for line in err if 'no fresh measurement pair' in line]
    fresh = [line for line in err if 'fresh measurements again' in line]
    print(f'{len(stale)} stale and {len(fresh)} fresh lines for {FLAPS} flaps in {elapsed:.2f} s')
    bound = 1 + int(elapsed / PERIOD_S) + 1
    assert 1 <= len(stale) <= bound and len(fresh) <= bound, (stale, fresh)
    assert a.stale_commands >= FLAPS
