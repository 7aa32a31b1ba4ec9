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
import stat
import struct

from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from sea_adrc_ros.bag.qos_yaml import load_profiles
from sea_adrc_ros.bag.writer import BagWriter, resolve_output
from sea_adrc_ros.core.errors import InputError
import yaml
from zstandard import ZstdError

__all__ = ['BagMessage', 'BagReader', 'DamagedBagError', 'MCAP_MAGIC', 'SIM_TIME_LIMIT_NS',
           'TopicInfo', 'clock_kind', 'find_mcap', 'recover']

BagMessage = collections.namedtuple(
    'BagMessage', 'topic msg_type data log_time publish_time sequence')
BagMessage.__doc__ = 'One recorded message: CDR ``data`` and its times [ns].'

TopicInfo = collections.namedtuple(
    'TopicInfo', 'name msg_type count offered_qos_profiles type_hash definition '
    'message_encoding schema_encoding channel_metadata',
    defaults=('cdr', 'ros2msg', None))
TopicInfo.__doc__ = ('A recorded topic: type, message count, offered QoS (profile dicts), and '
                     'the channel as stored (encodings, raw channel metadata).')

MCAP_MAGIC = b'\x89MCAP0\r\n'
"""The 8 bytes an MCAP file starts (and, when complete, ends) with."""

SIM_TIME_LIMIT_NS = 10 ** 18
"""Log times before this [ns] (1e9 s after the epoch, 2001-09-09) are sim time (docs/errors.md)."""

# Errors the ``mcap`` library, the decompressors and the YAML parser raise on a damaged or
# cut-short file (short read, garbage length, a flipped bit in a chunk or an index). A
# flipped channel id in a message makes the summary's dict raise KeyError, a flipped string
# length IndexError/UnicodeDecodeError, a flipped lz4 frame RuntimeError.
_DAMAGE_ERRORS = (McapError, EOFError, struct.error, ValueError, KeyError, IndexError,
                  UnicodeDecodeError, yaml.YAMLError, ZstdError, RuntimeError, MemoryError,
                  OverflowError)


class DamagedBagError(InputError):
    """A chunk or index of a bag that opened turned out damaged while reading messages."""


def clock_kind(start_ns):
    """
    Say which clock stamped a bag from its first log time: ``'sim'`` or ``'wall'``.

    The rule (docs/errors.md): a bag whose first log time is less than
    :data:`SIM_TIME_LIMIT_NS` (1e9 s, about 31.7 years, after the epoch) was stamped by a
    simulation clock (``/clock`` from t = 0); no wall clock recording today reads that early,
    and no simulation runs that long.

    Parameters
    ----------
    start_ns : int
        First log time [ns] (0 for an empty bag: ``'sim'``).

    """
    return 'sim' if int(start_ns) < SIM_TIME_LIMIT_NS else 'wall'


def find_mcap(path):
    """
    Return the ``.mcap`` file of ``path`` (a file, or a bag folder holding one).

    Raises
    ------
    InputError
        If ``path`` does not exist, is a folder without a ``.mcap`` file, is not a regular
        file, or cannot be read.

    """
    path = os.fspath(path)
    if os.path.isdir(path):
        try:
            files = sorted(f for f in os.listdir(path) if f.endswith('.mcap'))
        except OSError as error:
            raise InputError(f'{path}: cannot list the bag folder: {error.strerror}') from None
        if not files:
            raise InputError(f'{path}: no .mcap file in this folder (not a bag)')
        path = os.path.join(path, files[0])
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        raise InputError(f'{path}: no such bag file') from None
    except OSError as error:
        raise InputError(f'{path}: cannot read: {error.strerror}') from None
    if not stat.S_ISREG(mode):
        raise InputError(f'{path}: not a regular file (an MCAP bag is a file)')
    return path


def _check_magic(path, stream):
    """Raise InputError unless ``stream`` starts with the MCAP magic and a whole record head."""
    head = stream.read(len(MCAP_MAGIC) + 9)   # magic, then a record's opcode and length
    magic = head[:len(MCAP_MAGIC)]
    if not head:
        raise InputError(f'{path}: empty file (0 bytes), not an MCAP bag')
    if magic != MCAP_MAGIC[:len(magic)]:
        raise InputError(f'{path}: not an MCAP file (it does not start with the MCAP magic '
                         'bytes)')
    if len(head) < len(MCAP_MAGIC) + 9:
        raise InputError(f'{path}: truncated MCAP header (the file ends after {len(head)} '
                         'bytes, before its first record)')
    stream.seek(0)


class BagReader:
    """
    Topics, statistics and messages of one MCAP bag.

    Parameters
    ----------
    path : str or os.PathLike
        ``*.mcap`` file or a bag folder holding one.
    scan : bool
        Read by a linear scan even if the file has its summary (what :func:`recover` does
        when an indexed read finds a damaged chunk).

    Raises
    ------
    InputError
        If the file is missing, empty, not MCAP, has a truncated or damaged header, or is
        damaged beyond a linear scan (the message names the file and the damage).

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

    def __init__(self, path, scan=False):
        self.path = find_mcap(path)
        self.complete = True
        self.metadata = None
        self.header = None
        self._scanned = None  # (schemas, channels, messages) of a linear scan
        try:
            self._open(scan)
        except InputError:
            raise
        except OSError as error:
            raise InputError(f'{self.path}: cannot read: {error.strerror or error}') from None
        except _DAMAGE_ERRORS as error:
            raise InputError(f'{self.path}: damaged MCAP file ({_describe(error)})') from None

    def _open(self, scan):
        size = os.path.getsize(self.path)
        with open(self.path, 'rb') as stream:
            _check_magic(self.path, stream)
            reader = SeekingReader(stream, record_size_limit=size)
            try:
                self.header = reader.get_header()
            except _DAMAGE_ERRORS as error:
                raise InputError(f'{self.path}: truncated or damaged MCAP header '
                                 f'({_describe(error)})') from None
            summary = None
            if not scan:
                try:
                    summary = reader.get_summary()
                except _DAMAGE_ERRORS:
                    summary = None   # cut short (no footer) or a damaged summary: scan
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
                schemas, channels, messages, metas = self._scan(size)
                self._scanned = (schemas, channels, messages)
                counts = collections.Counter(m.channel_id for m in messages)
                self.message_count = len(messages)
                self.start_ns = min((m.log_time for m in messages), default=0)
                self.end_ns = max((m.log_time for m in messages), default=0)
                for meta in metas:
                    self._take_metadata(meta)
        self._schemas, self._channels = dict(schemas), dict(channels)
        self._infos = {cid: self._channel_info(ch, counts.get(cid, 0))
                       for cid, ch in sorted(self._channels.items())}
        self.topics = {}
        for info in self._infos.values():   # a topic on several channels: the last one
            self.topics[info.name] = info

    def _channel_info(self, channel, count):
        schema = self._schemas.get(channel.schema_id)
        try:
            profiles = load_profiles(channel.metadata.get('offered_qos_profiles', ''))
        except ValueError:
            profiles = []   # a foreign or damaged QoS text: replay uses the default QoS
        return TopicInfo(channel.topic, schema.name if schema else '', int(count), profiles,
                         channel.metadata.get('topic_type_hash', ''),
                         schema.data.decode(errors='replace') if schema else '',
                         channel.message_encoding, schema.encoding if schema else '',
                         dict(channel.metadata))

    def _take_metadata(self, meta):
        if meta.name == 'rosbag2' and 'serialized_metadata' in meta.metadata:
            try:
                data = yaml.safe_load(meta.metadata['serialized_metadata'])
            except yaml.YAMLError:
                return   # a damaged metadata text says nothing; the records still do
            if isinstance(data, dict):
                self.metadata = data

    def _scan(self, size):
        """Linear scan keeping everything up to the last complete record."""
        schemas, channels, messages, metas = {}, {}, [], []
        with open(self.path, 'rb') as stream:
            records = StreamReader(stream, record_size_limit=size).records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except _DAMAGE_ERRORS:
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

    @property
    def clock(self):
        """``'sim'`` or ``'wall'``: the clock of the log times (:func:`clock_kind`)."""
        return clock_kind(self.start_ns)

    @property
    def channels(self):
        """Channel id -> :class:`TopicInfo` of that channel, as stored in the file."""
        return dict(self._infos)

    def _schema_name(self, channel):
        schema = self._schemas.get(channel.schema_id)
        return schema.name if schema else ''

    def require_type(self, topic, msg_type):
        """
        Raise :class:`InputError` unless ``topic`` (if recorded) holds ``msg_type``.

        Parameters
        ----------
        topic : str
            Recorded topic name (``/motor/joint_state``).
        msg_type : str
            Expected ``pkg/msg/Type``.

        """
        info = self.topics.get(topic)
        if info is not None and info.msg_type != msg_type:
            raise InputError(f'{self.path}: topic {topic} holds {info.msg_type or "untyped"} '
                             f'messages, expected {msg_type}')

    def messages(self, topics=None, start_ns=None, end_ns=None, log_time_order=True,
                 channel_ids=False):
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
        channel_ids : bool
            Yield ``(channel_id, BagMessage)`` pairs instead.

        Raises
        ------
        DamagedBagError
            If a chunk of a complete file turns out damaged while reading it.

        """
        try:
            yield from self._messages(topics, start_ns, end_ns, log_time_order, channel_ids)
        except OSError as error:
            raise InputError(f'{self.path}: cannot read: {error.strerror or error}') from None
        except _DAMAGE_ERRORS as error:
            raise DamagedBagError(f'{self.path}: damaged MCAP chunk or index '
                                  f'({_describe(error)}); sea_bag recover keeps the readable '
                                  'part') from None

    def _messages(self, topics, start_ns, end_ns, log_time_order, channel_ids):
        wanted = None if topics is None else set(topics)

        def keep(channel, msg):
            if wanted is not None and channel.topic not in wanted:
                return False
            if start_ns is not None and msg.log_time < start_ns:
                return False
            return end_ns is None or msg.log_time < end_ns

        def make(channel, msg):
            item = BagMessage(channel.topic, self._schema_name(channel), bytes(msg.data),
                              msg.log_time, msg.publish_time, msg.sequence)
            return (channel.id, item) if channel_ids else item

        if self._scanned is not None:
            _, channels, messages = self._scanned
            seq = [(channels[m.channel_id], m) for m in messages if m.channel_id in channels]
            if log_time_order:
                seq.sort(key=lambda cm: cm[1].log_time)
            for channel, msg in seq:
                if keep(channel, msg):
                    yield make(channel, msg)
            return
        if start_ns is not None and end_ns is not None and end_ns < start_ns:
            return
        with open(self.path, 'rb') as stream:
            reader = SeekingReader(stream, record_size_limit=os.path.getsize(self.path))
            for _schema, channel, msg in reader.iter_messages(
                    topics=None if wanted is None else sorted(wanted),
                    starting_at=start_ns, ending_before=end_ns, log_time_order=log_time_order):
                if keep(channel, msg):
                    yield make(channel, msg)


def _describe(error):
    """One phrase for a parser error: its message, or its type when it has none."""
    text = ' '.join(str(error).split())
    name = type(error).__name__
    return f'{name}: {text}' if text else name


def recover(src, dst, compression='zstd', overwrite=False):
    """
    Rewrite a (possibly truncated or damaged) bag as a complete one.

    Nothing is lost: the output is never the input (checked with ``os.path.samefile``, which
    sees through symlinks and hard links), it is written to a temporary file renamed onto
    ``dst`` only when complete (an existing ``dst`` stays as it was if anything fails), and
    every channel keeps its message encoding, schema (name, encoding, text) and metadata, so
    a foreign (e.g. JSON) channel stays what it was. A complete file whose chunk turns out
    damaged is read again by a linear scan, which keeps everything before the damage.

    Parameters
    ----------
    src : str
        Input ``.mcap`` (or bag folder).
    dst : str
        Output ``.mcap`` file or bag folder (then with ``metadata.yaml``).
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression of the output.
    overwrite : bool
        Replace ``dst`` if it exists (never when it is ``src``).

    Returns
    -------
    tuple
        ``(reader, writer)``: the input's :class:`BagReader` (``reader.complete`` tells if it
        was truncated) and the closed :class:`~sea_adrc_ros.bag.writer.BagWriter`.

    Raises
    ------
    InputError
        For an unreadable input, an output that is the input, or one that cannot be written.
    FileExistsError
        If ``dst`` exists and ``overwrite`` is false.

    """
    source = find_mcap(src)
    target, _ = resolve_output(dst)
    if os.path.exists(target) and os.path.samefile(source, target):
        raise InputError(f'{dst}: is the input bag {source}; recover writes a new file '
                         '(choose another output)')
    reader = BagReader(source)
    try:
        writer = _copy_bag(reader, dst, compression, overwrite)
    except DamagedBagError:
        if not reader.complete:
            raise
        reader = BagReader(source, scan=True)   # a damaged chunk: keep what precedes it
        writer = _copy_bag(reader, dst, compression, overwrite)
    return reader, writer


def _copy_bag(reader, dst, compression, overwrite):
    """Copy every channel and message of ``reader`` into a new bag written atomically."""
    with BagWriter(dst, compression=compression, overwrite=overwrite, atomic=True) as writer:
        ids = {}
        for cid, info in reader.channels.items():
            ids[cid] = writer.add_topic(
                info.name, info.msg_type, info.offered_qos_profiles, info.type_hash,
                definition=info.definition, message_encoding=info.message_encoding,
                schema_encoding=info.schema_encoding, channel_metadata=info.channel_metadata,
                new_channel=True)
        for cid, msg in reader.messages(log_time_order=False, channel_ids=True):
            writer.write(ids[cid], msg.data, msg.log_time, msg.publish_time, msg.sequence)
    return writer
