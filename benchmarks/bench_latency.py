"""
Measurement -> command latency of the controller node, next to a bare rclpy echo node.

A source publishes a motor/load JointState pair at 500 Hz and times the command answering
each pair (matched by stamp): round trip source -> node -> source, in one process (one events
executor) and across processes (the node in a subprocess). The baseline is an echo node
that answers the load message with a JointState at once, with no computation.
Prints p50/p99 [us], median of repeats, and the ratio to the echo. Target: p99 <= 1.5x echo.
"""
import os
import statistics
import subprocess
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.process import make_executor, spin_until
from sea_adrc_ros.ros.msgs import joint_state, stamp_to_ns, torque_command
from sea_adrc_ros.ros.qos import COMMAND_QOS, SENSOR_QOS
from sensor_msgs.msg import JointState

REPEATS = int(os.environ.get('BENCH_REPEATS', 3))
SAMPLES = int(os.environ.get('BENCH_SAMPLES', 1000))
RATE = 500.0
DOMAIN = int(os.environ.get('BENCH_DOMAIN', 151))


class Echo(Node):
    """The baseline: answer each load sample with a command, no computation."""

    def __init__(self, **kwargs):
        super().__init__('echo', **kwargs)
        self.pub = self.create_publisher(JointState, 'motor/torque_command', COMMAND_QOS)
        self.create_subscription(JointState, 'load/joint_state', self.on_load, SENSOR_QOS)

    def on_load(self, msg):
        self.pub.publish(torque_command(stamp_to_ns(msg.header.stamp), 'motor_joint', 0.0))


class Source(Node):
    """Publishes pairs on a steady timer and records the round trip of each answer."""

    def __init__(self, **kwargs):
        super().__init__('source', **kwargs)
        self.m = self.create_publisher(JointState, 'motor/joint_state', SENSOR_QOS)
        self.ld = self.create_publisher(JointState, 'load/joint_state', SENSOR_QOS)
        self.create_subscription(JointState, 'motor/torque_command', self.on_cmd, COMMAND_QOS)
        self.sent, self.rtt, self.k = {}, [], 0
        self.timer = None

    def start(self):
        from rclpy.clock import Clock, ClockType
        self.timer = self.create_timer(1.0 / RATE, self.tick,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def tick(self):
        if self.k >= SAMPLES:
            return
        self.k += 1
        stamp = self.k * 1_000_000
        self.sent[stamp] = time.perf_counter_ns()
        self.m.publish(joint_state(stamp, 'motor_joint', 1e-4 * self.k))
        self.ld.publish(joint_state(stamp, 'load_joint', 1e-5 * self.k))

    def on_cmd(self, msg):
        t = self.sent.pop(stamp_to_ns(msg.header.stamp), None)
        if t is not None:
            self.rtt.append((time.perf_counter_ns() - t) / 1000.0)


def _percentiles(values):
    v = sorted(values)
    return v[len(v) // 2], v[min(len(v) - 1, int(0.99 * len(v)))]


def _one_process(kind):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        if kind == 'controller':
            from sea_adrc_ros.nodes.controller_node import ControllerNode
            node = ControllerNode(context=ctx, parameter_overrides=[
                Parameter('controller', value='model_eso'),
                Parameter('measurement_timeout', value=30.0)])
        else:
            node = Echo(context=ctx)
        src = Source(context=ctx)
        ex = make_executor(ctx)
        ex.add_node(node)
        ex.add_node(src)
        spin_until(ex, lambda: src.ld.get_subscription_count() > 0
                   and src.count_publishers('/motor/torque_command') > 0, timeout=10)
        return _measure(src, ex)
    finally:
        rclpy.try_shutdown(context=ctx)


def _measure(src, ex):
    """Send SAMPLES pairs from ``src`` and return the round-trip percentiles and count."""
    src.start()
    spin_until(ex, lambda: len(src.rtt) >= SAMPLES or (src.k >= SAMPLES and not src.sent),
               timeout=SAMPLES / RATE + 10, period=0.01)
    return _percentiles(src.rtt), len(src.rtt)


_ECHO_MAIN = (
    'import rclpy, sys; sys.path.insert(0, {here!r}); from bench_latency import Echo; '
    'from sea_adrc_ros.nodes.process import run_main; sys.exit(run_main(Echo))')


def _two_processes(kind):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN + 1), PYTHONUNBUFFERED='1')
    here = os.path.dirname(os.path.abspath(__file__))
    if kind == 'controller':
        cmd = [sys.executable, '-m', 'sea_adrc_ros.nodes.controller_node', '--ros-args', '-p',
               'controller:=model_eso', '-p', 'measurement_timeout:=30.0']
    else:
        cmd = [sys.executable, '-c', _ECHO_MAIN.format(here=here)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN + 1)
    try:
        src = Source(context=ctx)
        ex = make_executor(ctx)
        ex.add_node(src)
        spin_until(ex, lambda: src.ld.get_subscription_count() > 0
                   and src.count_publishers('/motor/torque_command') > 0, timeout=30)
        spin_until(ex, lambda: False, timeout=1.0)   # discovery settles both ways
        return _measure(src, ex)
    finally:
        rclpy.try_shutdown(context=ctx)
        proc.send_signal(2)
        proc.wait(10)


def main():
    print(f'measurement -> command round trip [us], {SAMPLES} pairs at {RATE:g} Hz, '
          f'median of {REPEATS} repeats')
    for label, fn in (('one process ', _one_process), ('two processes', _two_processes)):
        res = {}
        for kind in ('echo', 'controller'):
            runs = [fn(kind) for _ in range(REPEATS)]
            p50 = statistics.median(r[0][0] for r in runs)
            p99 = statistics.median(r[0][1] for r in runs)
            n = min(r[1] for r in runs)
            res[kind] = (p50, p99)
            print(f'  {label} {kind:10s} p50 {p50:8.1f}  p99 {p99:8.1f}  (answered {n})',
                  flush=True)
        ratio = res['controller'][1] / res['echo'][1]
        print(f'  {label} p99 controller/echo = {ratio:.2f} (target <= 1.5: '
              f'{"met" if ratio <= 1.5 else "NOT met"})')
    return 0


if __name__ == '__main__':
    sys.exit(main())
