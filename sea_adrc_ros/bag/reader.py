"""
Read rosbag2 MCAP bags (complete or truncated) and recover truncated ones. No rclpy.

``mcap`` 1.6.0's ``make_reader(...).iter_messages()`` needs the footer: on a file cut short by
a SIGKILL (no summary, no footer, maybe half a chunk at the end) its seeking reader raises
while looking for the footer, and ``rosbags`` refuses the file ("File end magic is invalid").
:class:`BagReader` then falls back to a linear scan that keeps every record up to the last
complete one; :func:`recover` rewrites such a file as a complete bag (summary, indexes,
rosbag2 metadata) that every reader opens.
"""
import collections
import os
import struct

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from sea_adrc_ros.bag.qos_yaml import load_profiles
from sea_adrc_ros.bag.writer import BagWriter
import yaml

__all__ = ['BagMessage', 'BagReader', 'TopicInfo', 'recover']

BagMessage = collections.namedtuple(
    'BagMessage', 'topic msg_type data log_time publish_time sequence')
BagMessage.__doc__ = 'One recorded message: CDR ``data`` and its times [ns].'

TopicInfo = collections.namedtuple(
    'TopicInfo', 'name msg_type count offered_qos_profiles type_hash definition')
TopicInfo.__doc__ = 'A recorded topic: type, message count, offered QoS (profile dicts).'

# Errors a cut-short file can raise in the middle of a record (short read, garbage length,
# half a compressed chunk).
_TRUNCATION_ERRORS = (McapError, EOFError, struct.error, ValueError, OSError, MemoryError)


def _find_mcap(path):
    path = os.fspath(path)
    if os.path.isdir(path):
        files = sorted(f for f in os.listdir(path) if f.endswith('.mcap'))
        if not files:
            raise FileNotFoundError(f'no .mcap file in bag folder {path}')
        return os.path.join(path, files[0])
    return path


class BagReader:
    """
    Topics, statistics and messages of one MCAP bag.

    Parameters
    ----------
    path : str or os.PathLike
        ``*.mcap`` file or a bag folder holding one.

    Attributes
    ----------
    complete : bool
        True if the file has its summary and footer; False if it was read by a linear scan
        (truncated file), in which case only the finished chunks are seen.
    topics : dict
        Topic name -> :class:`TopicInfo`.
    start_ns, end_ns : int
        First and last log time [ns] (0 when empty).
    metadata : dict or None
        The last ``rosbag2`` metadata record's parsed ``serialized_metadata``.

    """

    def __init__(self, path):
        self.path = _find_mcap(path)
        self.complete = True
        self.metadata = None
        self.header = None
        self._scanned = None  # (schemas, channels, messages) of a linear scan
        with open(self.path, 'rb') as stream:
            reader = make_reader(stream)
            self.header = reader.get_header()
            try:
                summary = reader.get_summary()
            except _TRUNCATION_ERRORS:
                summary = None
                self.complete = False
            if summary is not None and summary.statistics is not None:
                schemas, channels = summary.schemas, summary.channels
                counts = dict(summary.statistics.channel_message_counts)
                self.start_ns = summary.statistics.message_start_time
                self.end_ns = summary.statistics.message_end_time
                self.message_count = summary.statistics.message_count
                for meta in reader.iter_metadata():
                    self._take_metadata(meta)
            else:
                self.complete = False
                schemas, channels, messages, metas = self._scan()
                self._scanned = (schemas, channels, messages)
                counts = collections.Counter(m.channel_id for m in messages)
                self.message_count = len(messages)
                self.start_ns = min((m.log_time for m in messages), default=0)
                self.end_ns = max((m.log_time for m in messages), default=0)
                for meta in metas:
                    self._take_metadata(meta)
        self._schemas, self._channels = dict(schemas), dict(channels)
        self.topics = {}
        for cid, ch in sorted(self._channels.items()):
            schema = self._schemas.get(ch.schema_id)
            self.topics[ch.topic] = TopicInfo(
                ch.topic, schema.name if schema else '', int(counts.get(cid, 0)),
                load_profiles(ch.metadata.get('offered_qos_profiles', '')),
                ch.metadata.get('topic_type_hash', ''),
                schema.data.decode() if schema else '')

    def _take_metadata(self, meta):
        if meta.name == 'rosbag2' and 'serialized_metadata' in meta.metadata:
            self.metadata = yaml.safe_load(meta.metadata['serialized_metadata'])

    def _scan(self):
        """Linear scan keeping everything up to the last complete record."""
        schemas, channels, messages, metas = {}, {}, [], []
        with open(self.path, 'rb') as stream:
            records = StreamReader(stream, record_size_limit=os.path.getsize(self.path)).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except _TRUNCATION_ERRORS:
                    break
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata):
                    metas.append(record)
        return schemas, channels, messages, metas

    @property
    def duration_ns(self):
        """Log-time span [ns] between the first and the last message."""
        return self.end_ns - self.start_ns if self.message_count else 0

    def messages(self, topics=None, start_ns=None, end_ns=None, log_time_order=True):
        """
        Iterate over :class:`BagMessage` tuples.

        Parameters
        ----------
        topics : iterable of str or None
            Only these topics (all if None).
        start_ns, end_ns : int or None
            Half-open log-time window ``[start_ns, end_ns)`` [ns].
        log_time_order : bool
            Sort by log time (ties keep file order); else file order.

        """
        wanted = None if topics is None else set(topics)

        def keep(channel, msg):
            if wanted is not None and channel.topic not in wanted:
                return False
            if start_ns is not None and msg.log_time < start_ns:
                return False
            return end_ns is None or msg.log_time < end_ns

        def make(channel, msg):
            schema = self._schemas.get(channel.schema_id)
            return BagMessage(channel.topic, schema.name if schema else '', bytes(msg.data),
                              msg.log_time, msg.publish_time, msg.sequence)

        if self._scanned is not None:
            _, channels, messages = self._scanned
            seq = [(channels[m.channel_id], m) for m in messages if m.channel_id in channels]
            if log_time_order:
                seq.sort(key=lambda cm: cm[1].log_time)
            for channel, msg in seq:
                if keep(channel, msg):
                    yield make(channel, msg)
            return
        with open(self.path, 'rb') as stream:
            reader = make_reader(stream)
            for _schema, channel, msg in reader.iter_messages(
                    topics=None if wanted is None else sorted(wanted),
                    starting_at=start_ns, ending_before=end_ns, log_time_order=log_time_order):
                if keep(channel, msg):
                    yield make(channel, msg)


def recover(src, dst, compression='zstd', overwrite=False):
    """
    Rewrite a (possibly truncated) bag as a complete one.

    Parameters
    ----------
    src : str
        Input ``.mcap`` (or bag folder).
    dst : str
        Output ``.mcap`` file or bag folder (then with ``metadata.yaml``).
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression of the output.
    overwrite : bool
        Replace ``dst`` if it exists.

    Returns
    -------
    tuple
        ``(reader, writer)``: the input's :class:`BagReader` (``reader.complete`` tells if it
        was truncated) and the closed :class:`~sea_adrc_ros.bag.writer.BagWriter`.

    """
    reader = BagReader(src)
    with BagWriter(dst, compression=compression, overwrite=overwrite) as writer:
        ids = {}
        for info in reader.topics.values():
            ids[info.name] = writer.add_topic(info.name, info.msg_type,
                                              info.offered_qos_profiles, info.type_hash,
                                              definition=info.definition)
        for msg in reader.messages(log_time_order=False):
            writer.write(ids[msg.topic], msg.data, msg.log_time, msg.publish_time,
                         msg.sequence)
    return reader, writer
