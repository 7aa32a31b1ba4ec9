"""
Realtime mode: achieved rate and jitter of the controller's timer, next to a bare timer.

Runs, in one events executor, (a) a bare rclpy steady-clock timer (baseline) and (b) the
realtime loop: plant node (timing=realtime) + controller node (trigger=timer), both at the
rate, for a few seconds; times each command at reception. A tick is "on time" if it comes
0.5..1.5 periods after the previous one; p99 |interval - period| is the jitter.
Targets: >= 99.5 % ticks on time at 1 kHz.
"""
import os
import statistics
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.nodes.common import make_executor, spin_until
from sea_adrc_ros.ros.qos import COMMAND_QOS
from sensor_msgs.msg import JointState

REPEATS = int(os.environ.get('BENCH_REPEATS', 3))
SECONDS = float(os.environ.get('BENCH_SECONDS', 3.0))
DOMAIN = int(os.environ.get('BENCH_DOMAIN', 153))


def _stats(times, rate):
    period = 1.0 / rate
    iv = [b - a for a, b in zip(times, times[1:])]
    expected = max(1, round((times[-1] - times[0]) * rate))
    on_time = sum(1 for d in iv if 0.5 * period <= d <= 1.5 * period)
    dev = sorted(abs(d - period) for d in iv)
    return {'rate': len(iv) / (times[-1] - times[0]), 'on_time': on_time / expected,
            'p99_dev_ms': 1e3 * dev[int(0.99 * len(dev))], 'max_dev_ms': 1e3 * dev[-1]}


def bare_timer(rate):
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        node = Node('bare', context=ctx)
        times = []
        node.create_timer(1.0 / rate, lambda: times.append(time.perf_counter()),
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        ex = make_executor(ctx)
        ex.add_node(node)
        spin_until(ex, lambda: len(times) >= SECONDS * rate, timeout=SECONDS * 3, period=0.01)
        return _stats(times, rate)
    finally:
        rclpy.try_shutdown(context=ctx)


def realtime_loop(rate):
    from sea_adrc_ros.nodes.controller_node import ControllerNode
    from sea_adrc_ros.nodes.plant_node import PlantNode
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    try:
        plant = PlantNode(context=ctx, parameter_overrides=[
            Parameter('timing', value='realtime'), Parameter('rate', value=rate),
            Parameter('publish_truth', value=False)])
        ctrl = ControllerNode(context=ctx, parameter_overrides=[
            Parameter('trigger', value='timer'), Parameter('rate', value=rate),
            Parameter('controller', value='model_eso'), Parameter('publish_estimates',
                                                                  value=False)])
        probe = Node('probe', context=ctx)
        times = []
        probe.create_subscription(JointState, 'motor/torque_command',
                                  lambda m: times.append(time.perf_counter()), COMMAND_QOS)
        ex = make_executor(ctx)
        for n in (plant, ctrl, probe):
            ex.add_node(n)
        spin_until(ex, lambda: len(times) >= SECONDS * rate, timeout=SECONDS * 3, period=0.01)
        stats = _stats(times[10:], rate)
        stats['stale'] = ctrl.stale_commands
        return stats
    finally:
        rclpy.try_shutdown(context=ctx)


def main():
    print(f'realtime, {SECONDS:g} s per run, median of {REPEATS} repeats (events executor)')
    for rate in (500.0, 1000.0):
        for label, fn in (('bare timer      ', bare_timer), ('plant+controller', realtime_loop)):
            runs = [fn(rate) for _ in range(REPEATS)]
            med = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
            print(f'  {rate:6g} Hz {label} achieved {med["rate"]:7.1f} Hz, on time '
                  f'{100 * med["on_time"]:6.2f} %, p99 |dev| {med["p99_dev_ms"]:.3f} ms, '
                  f'max {med["max_dev_ms"]:.2f} ms', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
