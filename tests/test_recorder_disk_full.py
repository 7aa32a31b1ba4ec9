"""
Issue 9: a full disk (``ENOSPC``) while recording stops with one line and loses no chunk.

Two disks: a size-limited file object under :class:`BagWriter` (runs anywhere), and a small
tmpfs under the real ``recorder_node`` process (root may mount one; where it cannot, the test
fails with the reason). Either way the file keeps every message up to its last complete
chunk: ``recover`` gets a gap-free prefix of what was sent.
"""
import errno
import io
import os
import subprocess

from _bad_input_helpers import assert_one_line_error, float64_cdr, float64_values
from _bad_input_helpers import tmpfs_folder, VENV_BIN
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sea_adrc_ros.bag.reader import BagReader, recover
from sea_adrc_ros.bag.writer import BagWriter
from sea_adrc_ros.nodes.process import spin_until
from std_msgs.msg import Float64

RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class FullDisk(io.RawIOBase):
    """A binary file that takes ``capacity`` bytes, then fails every write with ENOSPC."""

    def __init__(self, path, capacity):
        super().__init__()
        self._file = open(path, 'wb', buffering=0)
        self.capacity = capacity

    def writable(self):
        return True

    def write(self, data):
        room = self.capacity - self._file.tell()
        if room <= 0:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return self._file.write(bytes(data[:room]))   # a short write, like a filling disk

    def tell(self):
        return self._file.tell()

    def close(self):
        self._file.close()
        super().close()


def test_the_writer_on_a_full_disk_leaves_every_finished_chunk(tmp_path):
    path = tmp_path / 'full.mcap'
    disk = FullDisk(path, capacity=20_000)
    bag = BagWriter(str(path), chunk_size=1024, file=disk)
    channel = bag.add_topic('/setpoint', 'std_msgs/msg/Float64')
    written = 0
    with pytest.raises(OSError) as raised:
        for k in range(100_000):
            bag.write(channel, float64_cdr(float(k)), 1000 + k)
            written += 1
    assert raised.value.errno == errno.ENOSPC
    bag.abandon()   # what the recorder does: nothing more is written
    bag.abandon()
    bag.close()     # idempotent after abandon: no second ENOSPC
    assert os.path.getsize(path) == 20_000
    reader = BagReader(path)
    assert not reader.complete
    values = float64_values(reader)
    assert 0 < len(values) < written
    assert values == [float(k) for k in range(len(values))]   # a gap-free prefix
    recover(str(path), str(tmp_path / 'fixed.mcap'))
    assert float64_values(BagReader(tmp_path / 'fixed.mcap')) == values


@pytest.fixture
def tiny_disk(tmp_path):
    """Yield a folder on a 256 KiB tmpfs (mounted for the test; root only)."""
    with tmpfs_folder(tmp_path / 'tiny', 'size=256k') as folder:
        yield folder


def test_recorder_node_on_a_full_disk_stops_with_one_line(ros_context, ros_env, tiny_disk,
                                                          tmp_path):
    out = tiny_disk / 'run.mcap'
    proc = subprocess.Popen(
        [os.path.join(VENV_BIN, 'recorder_node'), '--ros-args', '-p', f'output:={out}',
         '-p', 'topics:=[setpoint]', '-p', 'compression:=none', '-p', 'chunk_size:=4096',
         '-p', 'flush_period:=0.05'],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    node = rclpy.create_node('disk_full_publisher', context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    sent = 0
    try:
        pub = node.create_publisher(Float64, '/setpoint', RELIABLE)
        assert spin_until(executor, lambda: pub.get_subscription_count() > 0, 15.0), \
            'the recorder never subscribed'
        # send until the recorder gives up
        while proc.poll() is None and sent < 200_000:
            for _ in range(100):
                pub.publish(Float64(data=float(sent)))
                sent += 1
            executor.spin_once(timeout_sec=0.002)
        stdout, stderr = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
        node.destroy_node()
        executor.shutdown()
    assert proc.returncode == 1, stderr
    line = assert_one_line_error(1, stderr, 'recording stopped: cannot write', str(out),
                                 'No space left on device', 'sea_bag recover')
    assert stderr.count('No space left') == 1 and line, stderr   # not twice (issue 9)
    partial = BagReader(out)   # the linear scan: every complete chunk, nothing after
    assert not partial.complete
    kept = float64_values(partial)
    fixed = tmp_path / 'fixed.mcap'
    recover(str(out), str(fixed))
    values = float64_values(BagReader(fixed))
    assert values == kept
    # 256 KiB hold about 4,400 Float64 messages (43-byte records plus 16-byte index entries)
    # in 4 KiB chunks: all but the unfinished last chunk are kept (values sent, increasing:
    # DDS may drop some of a reliable burst on the way)
    assert 3500 < len(values) < sent
    assert all(b > a for a, b in zip(values, values[1:]))
    assert os.path.getsize(out) > 256 * 1024 - 2 * 4096
