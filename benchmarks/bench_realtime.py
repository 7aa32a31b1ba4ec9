"""
Real-time mode: on-time ticks at 1 kHz with the real-time options on and off (issues 8 and 12).

Eight loops, each with the options off and on, each in fresh processes (SCHED_FIFO, mlockall
and the garbage-collector setting are per process):

* ``bare timer``: one rclpy steady-clock timer, nothing else (the baseline);
* ``bare timer -> probe``: the same timer publishing a one-joint JointState, its arrivals at a
  probe in the same process counted, as the loops' commands are (one DDS hop, no work);
* ``plant+controller, 1 process``: plant node (timing=realtime) and controller node
  (trigger=timer) in one events executor, the test probe beside them;
* ``plant | controller, 2 processes``: ``plant_node`` as its own process (as a driver would
  be), the controller and the probe in the benchmark's child;
* ``K form, 1 actuator, 1 process`` and ``12 actuators, 1 process`` (issue 12 item 6): the
  K-form plant node (``actuators: [a0, ...]``, timing=realtime) and the K-form controller node
  (trigger=timer, one batched bank) in one events executor, the probe counting
  ``torque_commands``; K = 1 is the reference K = 12 is compared with;
* ``K form, 1 actuator, 2 processes`` and ``12 actuators, 2 processes``: the same with the
  K-form ``plant_node`` as its own process, as a robot's driver would be (the controller and
  the probe in the benchmark's child).

Options on = ``realtime_priority`` 50 (SCHED_FIFO), ``lock_memory`` (mlockall) and
``gc_control`` (gc frozen after start, collected at the diagnostics tick); the bare timer gets
the same through ``nodes.realtime.apply_realtime`` and ``GcControl``. Options off =
``realtime_priority`` 0, no mlockall, automatic garbage collection.

A tick is on time if it comes 0.5..1.5 periods after the previous one (commands at the probe
for the loops, timer callbacks for the bare timer); the on-time share is over the ticks the
run should have had. Printed: medians of the repeats, and each loop's points below the bare
timer with the same options (the target: within 0.2 points, >= 99.5 % where the bare timer
reaches it), and below the bare timer -> probe (the same hop the loops' commands take, so
the rest is the loops' own work). The repeats are interleaved: every case once, then every
case again. The K loops also print the measurement->command latency p50/p99 [ms]: the
probe's arrival time minus the command's stamp (= the answered sample's stamp), both system
time on one machine. Then issue 12's two targets with the measured
figures (PASS/MISS, not asserted), in one and in two processes: on-time ticks of K = 12
within 0.5 points of K = 1, and p99 latency of K = 12 <= 1.5 x that of K = 1.

Environment: ``BENCH_REPEATS``, ``BENCH_SECONDS``, ``BENCH_RATES`` change the run;
``BENCH_LOOPS`` (comma list of ``bare, bare_hop, one_process, two_processes, k1, k12,
k1_2p, k12_2p``) and
``BENCH_OPTIONS`` (``off``, ``on`` or ``off,on``) select what runs (default: everything, as
``make bench`` runs it). ``BENCH_FRESH=0`` runs every case in one child process, one after
the other (the options of one case then stay for the next: the figures are not fresh-process
figures); the smoke test uses it to run every loop with both option sets in one process.
``BENCH_TRIGGER`` (``timer``, the default, or ``measurement``: the node's default) is the
controllers' ``trigger``: with ``timer`` the command leaves at the controller's own tick,
with ``measurement`` right after each measurement arrives.
"""
import json
import os
import statistics
import subprocess
import sys
import time

REPEATS = int(os.environ.get('BENCH_REPEATS', 3))
SECONDS = float(os.environ.get('BENCH_SECONDS', 3.0))
RATES = [float(r) for r in os.environ.get('BENCH_RATES', '1000').split(',')]
PRIORITY = 50
ALL_LOOPS = ('bare', 'bare_hop', 'one_process', 'two_processes', 'k1', 'k12', 'k1_2p',
             'k12_2p')
LABELS = {'bare': 'bare timer', 'bare_hop': 'bare timer -> probe (1 DDS hop)',
          'one_process': 'plant+controller, 1 process',
          'two_processes': 'plant | controller, 2 processes',
          'k1': 'K form, 1 actuator, 1 process', 'k12': '12 actuators, 1 process',
          'k1_2p': 'K form, 1 actuator, 2 processes', 'k12_2p': '12 actuators, 2 processes'}
ACTUATOR_COUNTS = {'k1': 1, 'k12': 12, 'k1_2p': 1, 'k12_2p': 12}  # K-form loops: actuators
K_PAIRS = (('k1', 'k12'), ('k1_2p', 'k12_2p'))   # (K = 1, K = 12) compared by the targets
PLANT_PROCESS = ('two_processes', 'k1_2p', 'k12_2p')   # loops whose plant_node is a process
ON_TIME_TARGET_POINTS = 0.5                 # K = 12 on time within this of K = 1 [points]
LATENCY_TARGET_RATIO = 1.5                  # K = 12 p99 latency <= this x K = 1's


def _selection(variable, allowed, default):
    """Return the comma list in environment ``variable`` (or ``default``), checked."""
    chosen = [v.strip() for v in os.environ.get(variable, ','.join(default)).split(',')
              if v.strip()]
    unknown = [v for v in chosen if v not in allowed]
    if unknown or not chosen:
        raise SystemExit(f'{variable}: {unknown or "nothing"} not in {list(allowed)}')
    return [v for v in allowed if v in chosen]          # the canonical order


LOOPS = _selection('BENCH_LOOPS', ALL_LOOPS, ALL_LOOPS)
OPTIONS = [v == 'on' for v in _selection('BENCH_OPTIONS', ('off', 'on'), ('off', 'on'))]
FRESH = os.environ.get('BENCH_FRESH', '1') != '0'
TRIGGER = os.environ.get('BENCH_TRIGGER', 'timer')    # the controllers' trigger parameter
if TRIGGER not in ('timer', 'measurement'):
    raise SystemExit(f'BENCH_TRIGGER: {TRIGGER!r} not in [timer, measurement]')


def _stats(times, rate):
    period = 1.0 / rate
    iv = [b - a for a, b in zip(times, times[1:])]
    expected = max(1, round((times[-1] - times[0]) * rate))
    on_time = sum(1 for d in iv if 0.5 * period <= d <= 1.5 * period)
    dev = sorted(abs(d - period) for d in iv)
    return {'rate': len(iv) / (times[-1] - times[0]), 'on_time': on_time / expected,
            'p99_dev_ms': 1e3 * dev[int(0.99 * len(dev))], 'max_dev_ms': 1e3 * dev[-1]}


def _latency_stats(latencies_ns):
    """Return p50 and p99 [ms] of measurement->command latencies [ns]."""
    ordered = sorted(latencies_ns)
    return {'latency_p50_ms': 1e-6 * ordered[len(ordered) // 2],
            'latency_p99_ms': 1e-6 * ordered[int(0.99 * len(ordered))]}


def _rt_parameters(on):
    from rclpy.parameter import Parameter
    return [Parameter('realtime_priority', value=PRIORITY if on else 0),
            Parameter('lock_memory', value=bool(on)), Parameter('gc_control', value=bool(on))]


def _ordinary_scheduling():
    """Give a new process SCHED_OTHER (it applies its own options, on its executor's thread)."""
    os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))


def _plant_process(rate, on, extra):
    """
    Start ``plant_node`` (timing=realtime) as its own process, as a driver would be.

    It starts at SCHED_OTHER even when this process is at SCHED_FIFO already (an earlier case
    with ``BENCH_FRESH=0``): inherited, SCHED_FIFO would reach every thread of the plant, the
    DDS threads too, and two such processes livelocked the 2-core machine (docs/ros.md).
    """
    bin_dir = os.path.dirname(sys.executable)
    return subprocess.Popen(
        [f'{bin_dir}/plant_node', '--ros-args', '-p', 'timing:=realtime',
         '-p', f'rate:={rate}', '-p', 'publish_truth:=false',
         '-p', f'realtime_priority:={PRIORITY if on else 0}',
         '-p', f'lock_memory:={str(on).lower()}',
         '-p', f'gc_control:={str(on).lower()}', *extra],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=_ordinary_scheduling)


def child(loop, rate, on):
    """Run one loop in this (fresh) process; return its statistics."""
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from sea_adrc_ros.nodes.process import make_executor, spin_until
    from sea_adrc_ros.nodes.realtime import apply_realtime, GcControl
    from sea_adrc_ros.ros import contract as topics
    from sea_adrc_ros.ros.qos import COMMAND_QOS
    from sensor_msgs.msg import JointState

    ctx = Context()
    rclpy.init(context=ctx)
    plant_process = ex = None
    nodes = []
    try:
        times, latencies_ns = [], []
        if loop == 'bare':
            node = Node('bare', context=ctx)
            applied = apply_realtime(node.get_logger(), PRIORITY if on else 0, on, '')
            gc_control = GcControl(on)
            node.create_timer(1.0 / rate, lambda: times.append(time.perf_counter()),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            nodes.append(node)
            gc_control.start()
        elif loop == 'bare_hop':
            # the bare timer measured as the loops are: its messages' arrivals at a probe
            node = Node('bare', context=ctx)
            applied = apply_realtime(node.get_logger(), PRIORITY if on else 0, on, '')
            gc_control = GcControl(on)
            publisher = node.create_publisher(JointState, topics.TORQUE_COMMANDS, COMMAND_QOS)
            message = JointState(name=['bare'], effort=[0.0])
            node.create_timer(1.0 / rate, lambda: publisher.publish(message),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
            probe = Node('probe', context=ctx)
            probe.create_subscription(JointState, topics.TORQUE_COMMANDS,
                                      lambda m: times.append(time.perf_counter()),
                                      COMMAND_QOS)
            nodes += [node, probe]
            gc_control.start()
        elif loop in ACTUATOR_COUNTS:
            from sea_adrc_ros.nodes.controller_node import ControllerNode
            names = [f'a{i}' for i in range(ACTUATOR_COUNTS[loop])]
            actuators = Parameter('actuators', value=names)
            if loop in PLANT_PROCESS:
                plant_process = _plant_process(rate, on, [
                    '-p', f'actuators:=[{", ".join(names)}]'])
            else:
                from sea_adrc_ros.nodes.plant_node import PlantNode
                nodes.append(PlantNode(context=ctx, parameter_overrides=[
                    actuators, Parameter('timing', value='realtime'),
                    Parameter('rate', value=rate),
                    Parameter('publish_truth', value=False)] + _rt_parameters(on)))
            controller = ControllerNode(context=ctx, parameter_overrides=[
                actuators, Parameter('trigger', value=TRIGGER), Parameter('rate', value=rate),
                Parameter('controller', value='model_eso'),
                Parameter('publish_estimates', value=False)] + _rt_parameters(on))
            applied = controller.realtime
            probe = Node('probe', context=ctx)
            probe_clock = probe.get_clock()     # system time, as the plant's stamps

            def on_commands(msg):
                times.append(time.perf_counter())
                stamp = msg.header.stamp
                latencies_ns.append(probe_clock.now().nanoseconds
                                    - (stamp.sec * 1_000_000_000 + stamp.nanosec))
            probe.create_subscription(JointState, topics.TORQUE_COMMANDS, on_commands,
                                      COMMAND_QOS)
            nodes += [controller, probe]
        else:
            from sea_adrc_ros.nodes.controller_node import ControllerNode
            if loop == 'one_process':
                from sea_adrc_ros.nodes.plant_node import PlantNode
                nodes.append(PlantNode(context=ctx, parameter_overrides=[
                    Parameter('timing', value='realtime'), Parameter('rate', value=rate),
                    Parameter('publish_truth', value=False)] + _rt_parameters(on)))
            else:
                plant_process = _plant_process(rate, on, [])
            controller = ControllerNode(context=ctx, parameter_overrides=[
                Parameter('trigger', value=TRIGGER), Parameter('rate', value=rate),
                Parameter('controller', value='model_eso'),
                Parameter('publish_estimates', value=False)] + _rt_parameters(on))
            applied = controller.realtime
            probe = Node('probe', context=ctx)
            probe.create_subscription(JointState, 'motor/torque_command',
                                      lambda m: times.append(time.perf_counter()),
                                      COMMAND_QOS)
            nodes += [controller, probe]
        ex = make_executor(ctx)
        for n in nodes:
            ex.add_node(n)
        # discovery and start-up first (the two-process loop needs the plant's samples)
        spin_until(ex, lambda: len(times) >= 50, timeout=30.0, period=0.01)
        del times[:]
        del latencies_ns[:]
        spin_until(ex, lambda: len(times) >= SECONDS * rate, timeout=SECONDS * 3, period=0.01)
        stats = _stats(times, rate)
        if latencies_ns:
            stats.update(_latency_stats(latencies_ns))
        stats['applied'] = applied
        return stats
    finally:
        if plant_process is not None:
            plant_process.terminate()
            plant_process.wait(timeout=10)
        # the executor before its nodes, the nodes before the context (events executor)
        if ex is not None:
            ex.shutdown()
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown(context=ctx)


def _run_children(rate, cases):
    """
    Run ``cases`` ((loop, options on) pairs) in order in one fresh child process.

    Returns
    -------
    list of dict
        Each case's statistics, in order.

    """
    specs = [f'{loop}:{"on" if on else "off"}' for loop, on in cases]
    done = subprocess.run([sys.executable, __file__, '--child', str(rate), *specs],
                          capture_output=True, text=True,
                          timeout=len(cases) * (120 + 3 * SECONDS))
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith('{')]
    if done.returncode != 0 or len(lines) != len(cases):
        raise RuntimeError(f'{" ".join(specs)} at {rate} Hz: exit {done.returncode}\n'
                           f'{done.stderr[-2000:]}')
    return [json.loads(ln) for ln in lines]


def _run_all(rate, cases):
    """Return ``{case: [statistics of each repeat]}``, fresh processes unless BENCH_FRESH=0."""
    runs = {case: [] for case in cases}
    if FRESH:
        # repeats interleaved (every case once, then again): a change of the machine's
        # background load during the run then falls on every case alike
        for _ in range(REPEATS):
            for case in cases:
                runs[case].append(_run_children(rate, [case])[0])
    else:
        repeated = [case for case in cases for _ in range(REPEATS)]
        for case, stats in zip(repeated, _run_children(rate, repeated)):
            runs[case].append(stats)
    return runs


def _target_lines(rate, on, label, k1, k12):
    """Return issue 12's two target lines for K = 12 against K = 1 (medians of the repeats)."""
    head = f'  {rate:6g} Hz options {"on " if on else "off"} target ({label})'
    gap = 100 * (k1['on_time'] - k12['on_time'])
    ratio = k12['latency_p99_ms'] / k1['latency_p99_ms']
    return [f'{head} on time: K = 12 {100 * k12["on_time"]:6.2f} %, K = 1 '
            f'{100 * k1["on_time"]:6.2f} %, {gap:+.2f} points below K = 1 (target: within '
            f'{ON_TIME_TARGET_POINTS:g}): {"PASS" if gap <= ON_TIME_TARGET_POINTS else "MISS"}',
            f'{head} p99 latency: K = 12 {k12["latency_p99_ms"]:.3f} ms, K = 1 '
            f'{k1["latency_p99_ms"]:.3f} ms, {ratio:.2f} x (target: <= '
            f'{LATENCY_TARGET_RATIO:g} x): {"PASS" if ratio <= LATENCY_TARGET_RATIO else "MISS"}']


def main():
    from sea_adrc_ros.ros.domain import isolate_environment
    domain = isolate_environment()       # a free, locked domain for every child
    print(f'real time: {SECONDS:g} s per run, median of {REPEATS} repeats, events executor, '
          f'controller trigger {TRIGGER}, '
          f'ROS domain {domain}; options on = SCHED_FIFO {PRIORITY} + mlockall + gc control',
          flush=True)
    for rate in RATES:
        results = {}
        all_runs = _run_all(rate, [(loop, on) for on in OPTIONS for loop in LOOPS])
        for on in OPTIONS:
            for loop in LOOPS:
                runs = all_runs[(loop, on)]
                keys = ['rate', 'on_time', 'p99_dev_ms', 'max_dev_ms']
                if loop in ACTUATOR_COUNTS:
                    keys += ['latency_p50_ms', 'latency_p99_ms']
                med = {k: statistics.median(r[k] for r in runs) for k in keys}
                results[(loop, on)] = med
                applied = runs[-1]['applied']
                refused = [k for k, v in applied.items() if v.startswith('refused')]
                behind = latency = ''
                if loop != 'bare' and ('bare', on) in results:
                    gap = 100 * (results[('bare', on)]['on_time'] - med['on_time'])
                    behind = f', {gap:+.2f} points below the bare timer'
                if loop not in ('bare', 'bare_hop') and ('bare_hop', on) in results:
                    gap = 100 * (results[('bare_hop', on)]['on_time'] - med['on_time'])
                    behind += f' ({gap:+.2f} below it -> probe)'
                if loop in ACTUATOR_COUNTS:
                    latency = (f', measurement->command p50 {med["latency_p50_ms"]:.3f} ms, '
                               f'p99 {med["latency_p99_ms"]:.3f} ms')
                print(f'  {rate:6g} Hz options {"on " if on else "off"} {LABELS[loop]:32s} '
                      f'achieved {med["rate"]:7.1f} Hz, on time {100 * med["on_time"]:6.2f} %, '
                      f'p99 |dev| {med["p99_dev_ms"]:.3f} ms, max {med["max_dev_ms"]:.2f} ms'
                      f'{behind}{latency}'
                      f'{"  (refused: " + ", ".join(refused) + ")" if refused else ""}',
                      flush=True)
            for one, twelve in K_PAIRS:
                if (one, on) in results and (twelve, on) in results:
                    for line in _target_lines(rate, on, LABELS[twelve], results[(one, on)],
                                              results[(twelve, on)]):
                        print(line, flush=True)
    return 0


if __name__ == '__main__':
    if len(sys.argv) >= 4 and sys.argv[1] == '--child':
        # --child RATE LOOP:on|off [LOOP:on|off ...]: one JSON line per case, in order
        for spec in sys.argv[3:]:
            loop_name, options = spec.split(':')
            print(json.dumps(child(loop_name, float(sys.argv[2]), options == 'on')),
                  flush=True)
        sys.exit(0)
    sys.exit(main())
