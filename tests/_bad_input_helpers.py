"""Helpers of the bad-input and fuzz tests (issue 9): bags to damage, console scripts to run."""
import contextlib
import os
import struct
import subprocess
import sys

from mcap.writer import Writer
from sea_adrc_ros.bag.writer import BagWriter

VENV_BIN = os.path.dirname(sys.executable)


def float64_cdr(value):
    """Exact CDR of std_msgs/Float64 (little endian)."""
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


def write_float64_bag(path, n=300, chunk_size=1024, start_ns=0, period_ns=1_000_000,
                      topic='/setpoint', compression='zstd'):
    """Write a complete bag of ``n`` Float64 messages ``0, 1, ...`` on ``topic``; return path."""
    with BagWriter(str(path), chunk_size=chunk_size, compression=compression) as bag:
        channel = bag.add_topic(topic, 'std_msgs/msg/Float64')
        for k in range(n):
            bag.write(channel, float64_cdr(float(k)), start_ns + k * period_ns)
    return str(path)


def write_json_bag(path, n=50):
    """Write a foreign (non-ROS) bag: one JSON channel with a jsonschema schema (Foxglove's)."""
    with open(path, 'wb') as stream:
        writer = Writer(stream, chunk_size=512)
        writer.start(profile='', library='a foreign writer')
        schema = writer.register_schema('Pose', 'jsonschema',
                                        b'{"type": "object", "properties": {"x": {}}}')
        channel = writer.register_channel('/pose', 'json', schema, {'origin': 'foreign'})
        for k in range(n):
            writer.add_message(channel, log_time=k, publish_time=k, sequence=k,
                               data=f'{{"x": {k}}}'.encode())
        writer.finish()
    return str(path)


def float64_values(reader, topic='/setpoint'):
    """Return the Float64 values of ``topic`` in a :class:`BagReader`, in log-time order."""
    return [struct.unpack('<d', m.data[4:12])[0] for m in reader.messages(topics=[topic])]


def run_console(name, *args, cwd=None, env=None, timeout=60):
    """Run the venv's console script ``name`` with ``args``; return the CompletedProcess."""
    return subprocess.run([os.path.join(VENV_BIN, name), *map(str, args)], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=timeout)


def error_lines(stderr):
    """Return the non-empty stderr lines that report an error (``... error: ...``)."""
    return [line for line in stderr.splitlines() if 'error:' in line]


def assert_one_line_error(code, stderr, *words):
    """
    Check the issue-9 rule: non-zero exit, no traceback, one error line holding ``words``.

    ``stderr`` may hold other lines (progress, ROS log lines), but exactly one error line.
    """
    assert code != 0, stderr
    assert 'Traceback' not in stderr, stderr
    lines = error_lines(stderr)
    assert len(lines) == 1, stderr
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def write_run_bag(path, n=60, compression='zstd', chunk_size=2048):
    """Write a small recorded run: motor/load JointState pairs, setpoint and command."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64
    with BagWriter(str(path), chunk_size=chunk_size, compression=compression) as bag:
        motor = bag.add_topic('/motor/joint_state', 'sensor_msgs/msg/JointState')
        load = bag.add_topic('/load/joint_state', 'sensor_msgs/msg/JointState')
        command = bag.add_topic('/motor/torque_command', 'sensor_msgs/msg/JointState')
        setpoint = bag.add_topic('/setpoint', 'std_msgs/msg/Float64')
        bag.write(setpoint, serialize_message(Float64(data=0.5)), 0)
        for k in range(n):
            t_ns = 1_000_000 * k
            for channel, name, value in ((motor, 'motor_joint', 0.01 * k),
                                         (load, 'load_joint', 0.0005 * k)):
                msg = JointState(name=[name], position=[value])
                msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t_ns, 10 ** 9)
                bag.write(channel, serialize_message(msg), t_ns)
            cmd = JointState(name=['motor_joint'], effort=[1e-3 * k])
            cmd.header.stamp.sec, cmd.header.stamp.nanosec = divmod(t_ns, 10 ** 9)
            bag.write(command, serialize_message(cmd), t_ns + 1000)
    return str(path)


@contextlib.contextmanager
def tmpfs_folder(folder, options):
    """
    Mount a tmpfs with ``options`` (``'ro,size=64k'``, ``'size=256k'``) on ``folder``.

    Root may mount (these tests run as root here and in CI); where it cannot, the test fails
    with the reason instead of being skipped, so a case of issue 9 is never silently lost.
    Unmounted afterwards (lazily: a recorder process may still hold a file open).
    """
    folder.mkdir(exist_ok=True)
    done = subprocess.run(['mount', '-t', 'tmpfs', '-o', options, 'tmpfs', str(folder)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f'this test mounts a tmpfs ({options}) and needs root or '
                           f'CAP_SYS_ADMIN: {done.stderr.strip()}')
    try:
        yield folder
    finally:
        subprocess.run(['umount', '-l', str(folder)], check=True)
