"""
Recorder benchmarks: throughput vs the bare mcap writer, loss at 6 x 1 kHz, file size.

Run::

    .venv/bin/python benchmarks/bench_recorder.py              # 60 s loss run (default)
    .venv/bin/python benchmarks/bench_recorder.py --seconds 10 # short

Figures (median of ``--repeats`` runs where repeated):

1. messages/s of the bare ``mcap`` writer (zstd) writing the same serialized JointState
   bytes -- the baseline -- then of :class:`BagWriter` and of the recorder node end to end
   (rclpy publisher -> DDS -> raw subscription -> drain -> BagWriter, one executor, one
   process), each as a ratio to the baseline;
2. loss at 6 topics x 1 kHz for ``--seconds`` of real time: a publisher *process* on a
   steady 1 ms schedule, the installed ``recorder_node`` in another process (target 0 lost);
3. file size per minute of that recording.
"""
import argparse
import io
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import time

TOPICS = ['motor/joint_state', 'load/joint_state', 'setpoint', 'motor/torque_command',
          'controller/estimates', 'plant/true_state']
DOMAIN = int(os.environ.get('SEA_BENCH_DOMAIN', '201'))
# Private namespace: other ROS processes on the same domain cannot leak into the counts.
NAMESPACE = f'/sea_bench_{os.getpid()}'


def joint_state_bytes():
    """Exact CDR of a typical measurement JointState (taken from a raw subscription)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node('bench_bytes', context=ctx)
    got = []
    node.create_subscription(JointState, 'b', lambda m: got.append(m), 10, raw=True)
    pub = node.create_publisher(JointState, 'b', 10)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    msg = JointState(name=['motor'], position=[0.123], velocity=[4.56])
    msg.header.frame_id = 'motor'
    deadline = time.monotonic() + 5
    while not got and time.monotonic() < deadline:
        pub.publish(msg)
        ex.spin_once(timeout_sec=0.05)
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    return got[0]


def bench_bare_mcap(data, n):
    from mcap.writer import CompressionType, Writer
    out = io.BytesIO()
    writer = Writer(out, compression=CompressionType.ZSTD)
    writer.start(profile='ros2')
    schema = writer.register_schema('sensor_msgs/msg/JointState', 'ros2msg', b'')
    channel = writer.register_channel('/motor/joint_state', 'cdr', schema)
    t0 = time.perf_counter()
    for i in range(n):
        writer.add_message(channel, i, data, i)
    writer.finish()
    return n / (time.perf_counter() - t0)


def bench_bag_writer(data, n, tmp):
    from sea_adrc_ros.bag.writer import BagWriter
    path = os.path.join(tmp, f'bw_{time.monotonic_ns()}.mcap')
    t0 = time.perf_counter()
    with BagWriter(path) as bag:
        ch = bag.add_topic('/motor/joint_state', 'sensor_msgs/msg/JointState')
        for i in range(n):
            bag.write(ch, data, i, i, i)
    rate = n / (time.perf_counter() - t0)
    os.remove(path)
    return rate


def bench_recorder(data, n_steps, tmp):
    """Publish n_steps x 6 topics as fast as possible; time until all are recorded."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from sea_adrc_ros.nodes.recorder_node import make_recorder
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    node = rclpy.create_node('bench_pub', context=ctx, namespace=NAMESPACE)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    pubs = [node.create_publisher(JointState, t, qos) for t in TOPICS]
    path = os.path.join(tmp, f'rec_{time.monotonic_ns()}.mcap')
    rec = make_recorder(ctx, path, topics=TOPICS, namespace=NAMESPACE, qos_depth=5000)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(rec)
    if not rec.wait_until_subscribed(ex, timeout_sec=5):
        raise RuntimeError('recorder did not subscribe')
    total = n_steps * len(TOPICS)
    burst = 50  # steps per executor turn
    t0 = time.perf_counter()
    k = 0
    while k < n_steps:
        for _ in range(min(burst, n_steps - k)):
            for pub in pubs:
                pub.publish(data)
            k += 1
        ex.spin_once(timeout_sec=0.0)
    deadline = time.monotonic() + 10
    while rec.stats()['messages'] < total and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.001)
    elapsed = time.perf_counter() - t0
    got = rec.stats()['messages']
    ex.remove_node(rec)
    rec.destroy_node()
    ex.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=ctx)
    os.remove(path)
    return got / elapsed, total - got


# -- loss run: publisher process ---------------------------------------------------------------
def run_publisher(seconds, rate_hz, namespace):
    """Publish the 6 topics at ``rate_hz`` on absolute steady deadlines; print the count."""
    import rclpy
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    rclpy.init()
    node = rclpy.create_node('bench_plant', namespace=namespace)
    sensor = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    pubs = []
    for topic in TOPICS:
        if topic == 'setpoint':
            pubs.append(node.create_publisher(Float64, topic, reliable))
        else:
            pubs.append(node.create_publisher(
                JointState, topic, reliable if topic == 'motor/torque_command' else sensor))
    deadline = time.monotonic() + 20
    while any(p.get_subscription_count() == 0 for p in pubs):
        if time.monotonic() > deadline:
            print('publisher: no recorder', flush=True)
            return 2
        time.sleep(0.01)
    time.sleep(0.5)  # let the recorder's side of discovery settle too
    js = JointState(name=['joint'], position=[0.0], velocity=[0.0])
    period = 1.0 / rate_hz
    t0 = time.monotonic()
    n = int(seconds * rate_hz)
    late = 0
    for k in range(n):
        due = t0 + k * period
        wait = due - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        elif wait < -0.005:
            late += 1
        js.header.stamp.sec, js.header.stamp.nanosec = divmod(k, 1_000_000_000)
        js.position[0] = float(k)
        for pub in pubs:
            pub.publish(Float64(data=float(k)) if pub.msg_type is Float64 else js)
        if k and k % (10 * int(rate_hz)) == 0:
            print(f'publisher: {k / rate_hz:.0f} s, {k} steps', flush=True)
    print(f'published {n} steps x {len(pubs)} topics ({late} steps >5 ms late)', flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def loss_run(seconds, rate_hz, tmp):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN), PYTHONUNBUFFERED='1')
    path = os.path.join(tmp, 'loss.mcap')
    recorder = subprocess.Popen(
        [os.path.join(os.path.dirname(sys.executable), 'recorder_node'), '--ros-args',
         '-r', f'__ns:={NAMESPACE}',
         '-p', f'output:={path}', '-p', 'topics:=[' + ','.join(TOPICS) + ']'],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        publisher = subprocess.run(
            [sys.executable, __file__, '--role', 'publisher', '--seconds', str(seconds),
             '--rate', str(rate_hz), '--namespace', NAMESPACE], env=env, text=True,
            timeout=seconds + 120,
            stdout=None)
        time.sleep(0.5)  # last messages in flight
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
    finally:
        if recorder.poll() is None:
            recorder.kill()
    if publisher.returncode != 0:
        raise RuntimeError(f'publisher failed ({publisher.returncode})')
    from sea_adrc_ros.bag.reader import BagReader
    reader = BagReader(path)
    n = int(seconds * rate_hz)
    counts = {t[len(NAMESPACE) + 1:]: info.count for t, info in reader.topics.items()}
    lost = {t: n - counts.get(t, 0) for t in TOPICS}
    size = os.path.getsize(path)
    return lost, counts, size, reader.complete


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.strip().split('\n')[0])
    parser.add_argument('--seconds', type=float, default=60.0,
                        help='duration of the 6 x 1 kHz loss run [s] (default 60)')
    parser.add_argument('--rate', type=float, default=1000.0, help='publish rate [Hz]')
    parser.add_argument('--repeats', type=int, default=3, help='repeats of each throughput')
    parser.add_argument('--messages', type=int, default=200_000,
                        help='messages per writer throughput run')
    parser.add_argument('--role', choices=['main', 'publisher'], default='main',
                        help=argparse.SUPPRESS)
    parser.add_argument('--namespace', default=NAMESPACE, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.role == 'publisher':
        return run_publisher(args.seconds, args.rate, args.namespace)

    tmp = tempfile.mkdtemp(prefix='sea_bench_')
    data = joint_state_bytes()
    print(f'JointState CDR: {len(data)} bytes (raw subscription)')
    bases, bws = [], []
    for _ in range(args.repeats):  # interleaved, so machine load drifts hit both alike
        bases.append(bench_bare_mcap(data, args.messages))
        bws.append(bench_bag_writer(data, args.messages, tmp))
    base, bw = statistics.median(bases), statistics.median(bws)
    print(f'bare mcap writer (zstd):          {base:10.0f} msg/s   (baseline, 1.00)')
    print(f'BagWriter (zstd):                 {bw:10.0f} msg/s   ({bw / base:.2f} x baseline)')
    runs = [bench_recorder(data, 10_000, tmp) for _ in range(args.repeats)]
    rec = statistics.median(r[0] for r in runs)
    missing = max(r[1] for r in runs)
    print(f'recorder node end to end:         {rec:10.0f} msg/s   ({rec / base:.2f} x baseline;'
          f' 6 topics, in-process publisher, {missing} missing)')

    print(f'loss run: 6 topics x {args.rate:.0f} Hz for {args.seconds:.0f} s '
          '(publisher process -> recorder_node process)')
    lost, counts, size, complete = loss_run(args.seconds, args.rate, tmp)
    total_lost = sum(lost.values())
    print(f'lost: {total_lost} of {int(args.seconds * args.rate) * len(TOPICS)} '
          f'({lost}); file complete: {complete}')
    print(f'file size: {size / 1e6:.2f} MB for {args.seconds:.0f} s -> '
          f'{size / 1e6 / args.seconds * 60:.2f} MB per minute (zstd)')
    return 0 if total_lost == 0 else 1


if __name__ == '__main__':
    raise SystemExit(main())
