"""
MCAP recorder node: raw subscriptions -> rosbag2-compatible ``.mcap`` (ROS 2 Jazzy).

Python API (for the bringup, tests and tools)
---------------------------------------------
::

    from sea_adrc_ros.nodes.recorder_node import RecorderNode, make_recorder

    recorder = make_recorder(context, 'run.mcap', topics=None, namespace=None,
                             use_sim_time=True, compression='zstd')   # -> RecorderNode
    executor.add_node(recorder)          # the executor of the other nodes (SingleThreaded or
                                         # rclpy.experimental.EventsExecutor)
    recorder.wait_until_subscribed(executor, timeout_sec=2.0)   # optional, before stepping
    ...                                  # spin: the recorder's timers run in the executor
    recorder.close()                     # drain, finish the file (also done by destroy_node)
    recorder.stats()                     # {'messages': n, 'topics': {...}, 'sequence_gaps': 0}

``RecorderNode(context=..., parameter_overrides=[Parameter('output', value='run.mcap'), ...])``
is the same thing with plain rclpy arguments. Parameters (all read-only after start):

``topics`` (string[], default :data:`DEFAULT_TOPICS`; ``['all']`` = every non-hidden topic),
``output`` (``*.mcap`` file or a bag folder; '' = ``sea_<date>.mcap``), ``compression``
(``zstd``|``lz4``|``none``), ``chunk_size`` [bytes], ``qos_depth`` [messages],
``drain_period`` [s], ``discovery_period`` [s], ``flush_period`` [s], ``max_batch``
[messages].

How it records (details and measured figures: docs/recording.md)
----------------------------------------------------------------
- Raw subscriptions: the CDR bytes from DDS go to the file as they are.
- The subscription QoS follows rosbag2's rule (reliable / transient local only if every
  publisher offers it), keep-last ``qos_depth``.
- Topics without a publisher yet are subscribed when one appears (graph poll every
  ``discovery_period``).
- A steady timer (``drain_period``) takes everything waiting on a helper node's subscriptions
  and writes it in DDS reception order: one executor callback per period, not per message.
- ``log_time`` is the reception time on the node's clock (the last ``/clock`` with
  ``use_sim_time``), ``publish_time`` the DDS source timestamp.
- The open chunk is finished at least every ``flush_period``; SIGINT/SIGTERM close the file.
- Bad output (an existing file, a read-only folder, a parent that is a file) stops the node
  in its constructor with one line; a write error while recording (a full disk: ``ENOSPC``)
  stops it with one line and exit code 1, writing nothing more, so the file keeps everything
  up to its last complete chunk (``sea_bag recover``).
"""
import argparse
import datetime
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from sea_adrc_ros.bag.qos_yaml import adapt_request_to_offers, profile_from_rclpy, profile_to_rclpy
from sea_adrc_ros.bag.writer import BagWriter, DEFAULT_CHUNK_SIZE
from sea_adrc_ros.core.errors import (add_version_argument, help_line, settings_epilog,
                                      without_ros_arguments)
from sea_adrc_ros.core.settings import RECORDER_SETTINGS
from sea_adrc_ros.nodes.parameters import declare_settings, guard_parameters
from sea_adrc_ros.nodes.process import run_main, spin_until
from sea_adrc_ros.ros import contract as topics
from sea_adrc_ros.ros.contract import message_class

__all__ = ['DEFAULT_TOPICS', 'RecorderNode', 'RecordingStopped', 'build_parser', 'main',
           'make_recorder']

#: The package's topics (docs/ros.md, Topics), relative to the recorder's namespace.
DEFAULT_TOPICS = list(topics.PACKAGE_TOPICS)
CLOCK_TOPIC = '/clock'
# Keep-last depth of every recorder subscription: a lockstep sim may publish hundreds of steps
# between two turns of the recorder in a busy executor; 1000 keeps a burst of 1 s at 1 kHz.
DEFAULT_QOS_DEPTH = 1000
DEFAULT_DISCOVERY_PERIOD = 0.1  # [s] graph poll for late topics (steady clock)
DEFAULT_FLUSH_PERIOD = 1.0      # [s] max age of an unfinished chunk (bounds SIGKILL loss)
DEFAULT_DRAIN_PERIOD = 0.005    # [s] take-and-write period (steady clock); 5 at 1 kHz queued
DEFAULT_MAX_BATCH = 100000      # [messages] taken per drain before yielding the executor


class RecordingStopped(OSError):
    """Writing the bag failed (e.g. a full disk): the recorder stopped, the file is kept."""


def _is_hidden(topic):
    return any(part.startswith('_') for part in topic.split('/') if part)


def _clock_ns(cdr):
    """Time [ns] in a serialized ``rosgraph_msgs/Clock`` (CDR: header, int32 sec, uint32 ns)."""
    order = 'little' if cdr[1] == 1 else 'big'
    sec = int.from_bytes(cdr[4:8], order, signed=True)
    nsec = int.from_bytes(cdr[8:12], order)
    return sec * 1_000_000_000 + nsec


class _Recorded:
    """One subscribed topic: subscription, channel id (None: clock-only), bookkeeping."""

    __slots__ = ('topic', 'msg_type', 'sub', 'channel', 'is_clock', 'count', 'last_seq',
                 'publishers', 'gaps')

    def __init__(self, topic, msg_type, channel, is_clock, publishers):
        self.topic, self.msg_type = topic, msg_type
        self.sub = None
        self.channel, self.is_clock = channel, is_clock
        self.count = 0
        self.last_seq = None
        self.publishers = publishers
        self.gaps = 0


class RecorderNode(Node):
    """
    Record topics to a rosbag2-compatible MCAP file from raw subscriptions.

    Parameters
    ----------
    node_name : str
        Node name.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``namespace``, ``cli_args``,
        ``parameter_overrides``, ...).

    """

    def __init__(self, node_name='recorder', **kwargs):
        super().__init__(node_name, **kwargs)
        try:
            self._start(node_name)
        except BaseException:   # a bad setting or output: no half-built node is left behind
            Node.destroy_node(self)
            raise

    def _start(self, node_name):
        # every parameter from the one table (core.settings), checked there
        values = declare_settings(self, RECORDER_SETTINGS,
                                  defaults={'topics': list(DEFAULT_TOPICS),
                                            'chunk_size': DEFAULT_CHUNK_SIZE,
                                            'qos_depth': DEFAULT_QOS_DEPTH})
        guard_parameters(self)   # no parameter can be unset
        topics = list(values['topics'] or [])
        compression = values['compression']
        self._depth = int(values['qos_depth'])
        self._max_batch = int(values['max_batch'])
        self._flush_period = float(values['flush_period'])
        discovery = float(values['discovery_period'])
        drain = float(values['drain_period'])
        self._record_all = topics == ['all']
        self._wanted = [] if self._record_all else \
            list(dict.fromkeys(self.resolve_topic_name(t) for t in topics))
        output = self.get_parameter('output').value or datetime.datetime.now().strftime(
            'sea_%Y_%m_%d-%H_%M_%S.mcap')
        self.failed = None   # the error that stopped the recording, if any
        self._writer = BagWriter(output, compression=compression,
                                 chunk_size=int(self.get_parameter('chunk_size').value))
        self.output = self._writer.path
        self._sim_time = bool(self.get_parameter('use_sim_time').value)
        self._sim_ns = None  # last /clock value seen in reception order [ns]
        self._entries = {}   # topic -> _Recorded
        self._warned = set()
        self._unmatched = {}  # topic -> consecutive polls with unmatched publishers
        self._closed = False
        # Holder of the raw subscriptions; never added to an executor (see module docstring).
        self._rx = Node(node_name + '_rx', context=self.context,
                        namespace=self.get_namespace(), use_global_arguments=False,
                        start_parameter_services=False, enable_rosout=False)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._drain_timer = self.create_timer(drain, self.drain, clock=steady)
        self._discovery_timer = self.create_timer(discovery, self.refresh, clock=steady)
        self._flush_timer = self.create_timer(min(self._flush_period, 0.5), self._on_flush,
                                              clock=steady)
        self.refresh()
        self.get_logger().info(
            f'recording {"all topics" if self._record_all else self._wanted} to {self.output}')

    # -- discovery ---------------------------------------------------------------------------
    def refresh(self):
        """Subscribe to wanted topics that have publishers now; return how many were added."""
        if self._closed:
            return 0
        if self._record_all:
            candidates = [name for name, _ in self.get_topic_names_and_types()
                          if not _is_hidden(name)]
        else:
            candidates = list(self._wanted)
        if self._sim_time and CLOCK_TOPIC not in candidates:
            candidates.append(CLOCK_TOPIC)  # clock-only: log_time source, not recorded
        added = 0
        for topic in candidates:
            if topic in self._entries:
                self._check_matched(self._entries[topic])
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            types = sorted({i.topic_type for i in infos})
            if len(types) != 1:
                self._warn_once(topic, f'{topic} has several types {types}: not recorded')
                continue
            record = self._record_all or topic in self._wanted
            if self._subscribe(topic, types[0], infos, record):
                added += 1
        return added

    def _subscribe(self, topic, msg_type, infos, record):
        try:
            cls = message_class(msg_type)
        except (ImportError, AttributeError, ValueError) as exc:
            self._warn_once(topic, f'cannot record {topic} [{msg_type}]: {exc}')
            return False
        offers = [profile_from_rclpy(i.qos_profile) for i in infos]
        hashes = sorted({str(i.topic_type_hash) for i in infos})
        reliabilities = {p['reliability'] for p in offers}
        if len(reliabilities) > 1:
            self.get_logger().warning(
                f'{topic}: publishers offer {sorted(reliabilities)}; subscribing best effort '
                'to match all (messages from reliable publishers may be dropped)')
        channel = None
        if record:
            channel = self._writer.add_topic(topic, msg_type, offers,
                                             hashes[0] if len(hashes) == 1 else '')
        entry = _Recorded(topic, msg_type, channel, topic == CLOCK_TOPIC and self._sim_time,
                          len(infos))
        qos = profile_to_rclpy(adapt_request_to_offers(offers, self._depth))
        # never called: the helper node is not spun; drain() takes the messages
        entry.sub = self._rx.create_subscription(cls, topic, lambda msg: None, qos, raw=True)
        self._entries[topic] = entry
        self.get_logger().debug(f'subscribed {topic} [{msg_type}] {qos}')
        return True

    def wait_until_subscribed(self, executor=None, topics=None, timeout_sec=2.0):
        """
        Spin (or wait) until the given topics are subscribed and matched to all publishers.

        Parameters
        ----------
        executor : rclpy executor or None
            Spun with ``spin_once(0.01)`` while waiting (the executor this node is in);
            None: only the graph is polled.
        topics : list of str or None
            Topics to wait for (resolved names or relative); default: the wanted list.
        timeout_sec : float
            Give up after this long [s] (steady clock).

        Returns
        -------
        bool
            True if all are subscribed and matched in time.

        """
        names = self._wanted if topics is None else [self.resolve_topic_name(t)
                                                     for t in topics]

        def ready():
            self.refresh()
            for name in names:
                entry = self._entries.get(name)
                if entry is None or entry.sub.get_publisher_count() < \
                        len(self.get_publishers_info_by_topic(name)):
                    return False
            return True

        return spin_until(executor, ready, timeout=timeout_sec, period=0.01)

    def _check_matched(self, entry):
        """Warn once if a publisher stays unmatched (incompatible QoS) for 3 polls."""
        graph = len(self.get_publishers_info_by_topic(entry.topic))
        entry.publishers = graph
        if entry.sub.get_publisher_count() < graph:
            self._unmatched[entry.topic] = self._unmatched.get(entry.topic, 0) + 1
            if self._unmatched[entry.topic] == 3:
                self._warn_once(('qos', entry.topic),
                                f'{entry.topic}: {graph - entry.sub.get_publisher_count()} '
                                'publisher(s) not matched (incompatible QoS?): not recorded')
        else:
            self._unmatched.pop(entry.topic, None)

    # -- recording ---------------------------------------------------------------------------
    def _write_batch(self, batch):
        writer = self._writer
        for received, _, entry, data, info in batch:
            if self._sim_time:
                if entry.is_clock:
                    self._sim_ns = _clock_ns(data)
                if self._sim_ns is None:
                    self._sim_ns = self.get_clock().now().nanoseconds
                log_time = self._sim_ns
            else:
                log_time = received or self.get_clock().now().nanoseconds
            seq = info.get('publication_sequence_number') or 0
            if entry.last_seq is not None and entry.publishers == 1 and seq > entry.last_seq + 1:
                entry.gaps += seq - entry.last_seq - 1
            entry.last_seq = seq
            if entry.channel is not None:
                writer.write(entry.channel, data, log_time,
                             info.get('source_timestamp') or log_time, seq)
                entry.count += 1

    def drain(self):
        """
        Take everything waiting in the subscriptions and write it; return how many.

        At most ``max_batch`` messages per call (the rest stays queued for the next call).
        """
        if self._closed:
            return 0
        batch = []
        budget = self._max_batch
        for entry in self._entries.values():
            handle, cls = entry.sub.handle, entry.sub.msg_type
            with handle:
                while len(batch) < budget:
                    taken = handle.take_message(cls, True)
                    if taken is None:
                        break
                    batch.append((taken[1].get('received_timestamp') or 0, len(batch), entry,
                                  taken[0], taken[1]))
        if batch:
            batch.sort(key=lambda item: (item[0], item[1]))
            try:
                self._write_batch(batch)
            except OSError as error:
                self._stop_on_write_error(error)
        return len(batch)

    def _on_flush(self):
        if not self._closed:
            try:
                self._writer.flush_if_older(self._flush_period)
            except OSError as error:
                self._stop_on_write_error(error)

    def _stop_on_write_error(self, error):
        """Stop recording at once (nothing more is written) and raise one clear error."""
        self._closed = True
        self._writer.abandon()
        self.failed = RecordingStopped(
            f'recording stopped: cannot write {self.output}: {error.strerror or error}; the '
            'file keeps every message up to its last complete chunk (sea_bag recover '
            f'{self.output} FIXED.mcap)')
        raise self.failed from None

    def _warn_once(self, key, text):
        if key not in self._warned:
            self._warned.add(key)
            self.get_logger().warning(text)

    # -- results / shutdown ------------------------------------------------------------------
    def stats(self):
        """
        Counters: messages written, per-topic counts, publication sequence-number gaps.

        ``sequence_gaps`` counts messages missing between consecutive publication sequence
        numbers on topics with a single publisher (a full queue or a best-effort loss).
        """
        return {
            'output': self.output,
            'messages': self._writer.message_count,
            'topics': {e.topic: e.count for e in self._entries.values() if e.channel},
            'sequence_gaps': sum(e.gaps for e in self._entries.values()),
        }

    def close(self):
        """Drain the subscriptions and finish the file (idempotent)."""
        if self._closed:
            return
        try:
            self.drain()
        except RecordingStopped:
            return   # said once already; the file stays as it was
        except Exception as exc:  # context already shut down: keep what was written
            print(f'[recorder] final drain skipped: {exc}', file=sys.stderr)
        self._closed = True
        try:
            self._writer.close()
        except OSError as error:
            self.failed = RecordingStopped(
                f'could not finish {self.output}: {error.strerror or error}; the file keeps '
                'every message up to its last complete chunk (sea_bag recover)')
            print(f'recorder_node: error: {self.failed}', file=sys.stderr, flush=True)
            return
        text = f'closed {self.output}: {self._writer.message_count} messages'
        if self.context.ok():
            self.get_logger().info(text)
        else:  # after a signal: rosout is gone, say it on stderr
            print(f'[recorder] {text}', file=sys.stderr)

    def destroy_node(self):
        """Close the bag, then destroy the helper node and this node."""
        self.close()
        self._rx.destroy_node()
        return super().destroy_node()


def make_recorder(context, output, topics=None, namespace=None, use_sim_time=False, **params):
    """
    Create a :class:`RecorderNode` for an existing context (bringup helper).

    Parameters
    ----------
    context : rclpy.context.Context
        Initialised context shared with the other nodes.
    output : str
        ``*.mcap`` file or bag folder.
    topics : list of str or None
        Topics to record (default :data:`DEFAULT_TOPICS`; ``['all']`` for every topic).
    namespace : str or None
        Namespace in which relative topic names resolve.
    use_sim_time : bool
        Stamp ``log_time`` with ``/clock`` time.
    **params
        Other recorder parameters (``compression``, ``chunk_size``, ``qos_depth``, ...).

    """
    overrides = [Parameter('output', value=str(output)),
                 Parameter('use_sim_time', value=bool(use_sim_time))]
    if topics is not None:
        overrides.append(Parameter('topics', value=list(topics)))
    overrides += [Parameter(k, value=v) for k, v in params.items()]
    return RecorderNode(context=context, namespace=namespace, parameter_overrides=overrides)


def build_parser():
    """Return the ``--help``/``--version`` parser of ``recorder_node`` (ROS args aside)."""
    parser = argparse.ArgumentParser(
        prog='recorder_node', description=help_line(__doc__),
        epilog=settings_epilog(RECORDER_SETTINGS),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    add_version_argument(parser)
    return parser


def main(args=None):
    """
    Run the recorder until SIGINT/SIGTERM, then close the bag (``destroy_node`` closes).

    ``--help`` and ``--version`` are answered before anything is created (no file).
    """
    argv = list(sys.argv if args is None else args)
    build_parser().parse_args(without_ros_arguments(argv[1:]))
    return run_main(RecorderNode, args, executor_kind='single_threaded')


if __name__ == '__main__':
    raise SystemExit(main())
