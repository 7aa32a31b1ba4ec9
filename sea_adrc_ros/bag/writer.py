"""
rosbag2-compatible MCAP writer (ROS 2 Jazzy, ``mcap`` storage plugin layout). No rclpy.

What the file holds, as ``ros2 bag record -s mcap`` writes it:

- header profile ``ros2``;
- one schema per message type: encoding ``ros2msg``, name ``pkg/msg/Type``, data the full
  definition text (:func:`sea_adrc_ros.bag.msgdefs.full_message_definition`);
- one channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (rosbag2
  QoS YAML, :mod:`sea_adrc_ros.bag.qos_yaml`) and ``topic_type_hash`` (``RIHS01_...``);
- messages in chunks (zstd, lz4 or none), with message indexes, and a summary section
  (schemas, channels, statistics, chunk and metadata indexes, summary offsets);
- a metadata record named ``rosbag2`` whose ``serialized_metadata`` is the bag metadata YAML
  (version 9, the ``rosbag2_bagfile_information`` content) plus ``ROS_DISTRO``/``ros_distro``;
  written at open and again at close (rosbag2 readers take the last one).

Crash safety: the file is opened unbuffered and the ``mcap`` writer only writes whole records,
so after a SIGKILL the file ends at the last finished chunk (plus possibly a partial record);
:func:`sea_adrc_ros.bag.reader.recover` rewrites it as a complete bag. :meth:`BagWriter.flush`
(called periodically by the recorder node) bounds how much an unfinished chunk can lose.

Usage::

    with BagWriter('run.mcap') as bag:
        ch = bag.add_topic('/setpoint', 'std_msgs/msg/Float64', offered_qos_profiles=[...])
        bag.write(ch, cdr_bytes, log_time=t_ns, publish_time=t_ns)
"""
import os
import time

from mcap.writer import CompressionType, Writer
from sea_adrc_ros import __version__
from sea_adrc_ros.bag.msgdefs import full_message_definition
from sea_adrc_ros.bag.qos_yaml import dump_profiles, load_profiles
import yaml

__all__ = ['BagWriter', 'COMPRESSIONS', 'METADATA_VERSION', 'ROS_DISTRO', 'bag_metadata',
           'resolve_output']

METADATA_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy
ROS_DISTRO = 'jazzy'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1024 * 1024  # [bytes] uncompressed chunk size (rosbag2 default: 768 KiB)
_RECORD_OVERHEAD = 31  # [bytes] opcode, length and fixed fields of a Message record
_NO_TIME = 2 ** 64     # start time before the first message


def resolve_output(path):
    """
    Split an output path into ``(mcap_file, bag_dir_or_None)``.

    ``*.mcap`` is a single file; any other path is a rosbag2 bag folder
    ``<dir>/<basename>_0.mcap`` with ``metadata.yaml`` beside it.
    """
    path = os.fspath(path)
    if path.endswith('.mcap'):
        return path, None
    base = os.path.basename(os.path.normpath(path))
    return os.path.join(path, base + '_0.mcap'), path


def bag_metadata(relative_path, topics, counts, start_ns, end_ns, compression,
                 ros_distro=ROS_DISTRO):
    """
    Return rosbag2 ``BagMetadata`` (v9) as a dict (the ``rosbag2_bagfile_information`` body).

    Parameters
    ----------
    relative_path : str
        File name of the ``.mcap`` relative to the bag folder.
    topics : list of dict
        ``{'name', 'type', 'offered_qos_profiles' (list of profile dicts), 'type_hash'}``.
    counts : list of int
        Message count of each topic.
    start_ns, end_ns : int
        First and last log time [ns]; ignored when there are no messages.
    compression : str
        ``zstd``, ``lz4`` or ``none`` (chunk compression inside the MCAP: rosbag2's
        ``compression_format``/``compression_mode`` stay empty for it).
    ros_distro : str
        Value of the metadata's ``ros_distro`` field (default: ``ROS_DISTRO``).

    """
    total = int(sum(counts))
    start = int(start_ns) if total else 0
    duration = int(end_ns - start_ns) if total else 0
    return {
        'version': METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': total,
        'topics_with_message_count': [
            {'topic_metadata': {'name': t['name'], 'type': t['type'],
                                'serialization_format': 'cdr',
                                'offered_qos_profiles': load_profiles(
                                    t['offered_qos_profiles']),
                                'type_description_hash': t.get('type_hash', '')},
             'message_count': int(n)}
            for t, n in zip(topics, counts)],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [relative_path],
        'files': [{'path': relative_path, 'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration}, 'message_count': total}],
        'custom_data': {'chunk_compression': compression, 'writer': 'sea_adrc_ros ' +
                        __version__},
        'ros_distro': ros_distro,
    }


def _dump(data):
    return yaml.safe_dump(data, default_flow_style=False, sort_keys=False)


class _UnbufferedSink:
    """Write-through file for ``mcap.writer.Writer``: every record reaches the OS at once."""

    def __init__(self, path):
        self._file = open(path, 'wb', buffering=0)

    def write(self, data):
        view = memoryview(data)
        while view:
            view = view[self._file.write(view):]
        return len(data)

    def tell(self):
        return self._file.tell()

    def flush(self):
        pass

    def fsync(self):
        os.fsync(self._file.fileno())

    def close(self):
        self._file.close()


class BagWriter:
    """
    Write a rosbag2 (Jazzy) compatible MCAP file from serialized CDR messages.

    Parameters
    ----------
    path : str or os.PathLike
        ``*.mcap`` file, or a bag folder (created) for ``<folder>/<basename>_0.mcap`` plus
        ``metadata.yaml``.
    compression : {'zstd', 'lz4', 'none'}
        Chunk compression.
    chunk_size : int > 0
        Uncompressed chunk size [bytes] at which a chunk is finished and written.
    metadata_yaml : bool or None
        Write ``metadata.yaml`` next to the file on close; default: only for a bag folder.
    overwrite : bool
        Replace an existing file instead of raising ``FileExistsError``.

    """

    def __init__(self, path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 metadata_yaml=None, overwrite=False):
        if compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'got {compression!r}')
        if int(chunk_size) <= 0:
            raise ValueError(f'chunk_size must be > 0 bytes, got {chunk_size}')
        self.path, self.bag_dir = resolve_output(path)
        self._metadata_yaml = (self.bag_dir is not None) if metadata_yaml is None \
            else bool(metadata_yaml)
        if self.bag_dir is not None:
            os.makedirs(self.bag_dir, exist_ok=True)
        elif os.path.dirname(self.path):
            os.makedirs(os.path.dirname(self.path), exist_ok=True)
        if os.path.exists(self.path) and not overwrite:
            raise FileExistsError(f'bag file exists: {self.path}')
        self.compression = compression
        self.chunk_size = int(chunk_size)
        self._sink = _UnbufferedSink(self.path)
        self._writer = Writer(self._sink, chunk_size=self.chunk_size,
                              compression=COMPRESSIONS[compression])
        self._writer.start(profile='ros2', library='sea_adrc_ros ' + __version__)
        self._add_message = self._writer.add_message
        self._schemas = {}   # type name -> schema id
        self._topics = []    # channel id - 1 -> topic dict
        self._by_name = {}   # topic name -> channel id
        self._counts = []    # channel id - 1 -> message count
        self._start_ns = _NO_TIME   # first log time [ns]
        self._end_ns = -1           # last log time [ns]
        self._pending_bytes = 0       # bytes added since the last finished chunk (estimate)
        self._pending_since = None    # monotonic time [s] of the first unflushed message
        self.closed = False
        self._write_metadata_record()

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    # -- topics ------------------------------------------------------------------------------
    def add_topic(self, name, msg_type, offered_qos_profiles=(), type_hash='',
                  definition=None):
        """
        Register a topic (schema + channel) and return its channel id.

        Parameters
        ----------
        name : str
            Fully qualified topic name (``/motor/joint_state``).
        msg_type : str
            ``pkg/msg/Type``.
        offered_qos_profiles : list of dict
            The publishers' offered QoS (rosbag2 profile dicts).
        type_hash : str
            ``RIHS01_...`` type description hash, '' if unknown.
        definition : str or None
            ``ros2msg`` text; default: built from the installed ``.msg`` files.

        Raises
        ------
        ValueError
            If the topic is already registered with another type.

        """
        if name in self._by_name:
            cid = self._by_name[name]
            if self._topics[cid - 1]['type'] != msg_type:
                raise ValueError(f'topic {name} already recorded as '
                                 f'{self._topics[cid - 1]["type"]}, not {msg_type}')
            return cid
        schema_id = self._schemas.get(msg_type)
        if schema_id is None:
            text = full_message_definition(msg_type) if definition is None else definition
            schema_id = self._writer.register_schema(msg_type, 'ros2msg', text.encode())
            self._schemas[msg_type] = schema_id
        profiles = load_profiles(list(offered_qos_profiles))
        cid = self._writer.register_channel(
            name, 'cdr', schema_id,
            {'offered_qos_profiles': dump_profiles(profiles), 'topic_type_hash': type_hash})
        self._topics.append({'name': name, 'type': msg_type, 'offered_qos_profiles': profiles,
                             'type_hash': type_hash})
        self._counts.append(0)
        self._by_name[name] = cid
        if cid != len(self._topics):
            raise RuntimeError('mcap channel ids out of step with the topic table')
        return cid

    def channel_id(self, name):
        """Channel id of a registered topic, or None."""
        return self._by_name.get(name)

    @property
    def topics(self):
        """Return the registered topics with their message counts (list of dict)."""
        return [dict(t, message_count=n) for t, n in zip(self._topics, self._counts)]

    @property
    def message_count(self):
        """Messages written so far."""
        return sum(self._counts)

    # -- messages ----------------------------------------------------------------------------
    def write(self, channel_id, data, log_time, publish_time=None, sequence=0):
        """
        Append one serialized message.

        Parameters
        ----------
        channel_id : int
            From :meth:`add_topic`.
        data : bytes
            CDR bytes exactly as received.
        log_time : int
            Receive time [ns] on the recorder's clock (sim time if it uses sim time).
        publish_time : int or None
            Source (publication) time [ns]; default ``log_time``.
        sequence : int
            Publisher sequence number (stored modulo 2**32).

        """
        self._add_message(channel_id, log_time, data,
                          log_time if publish_time is None else publish_time,
                          sequence & 0xFFFFFFFF)
        self._counts[channel_id - 1] += 1
        if log_time < self._start_ns:
            self._start_ns = log_time
        if log_time > self._end_ns:
            self._end_ns = log_time
        self._pending_bytes += len(data) + _RECORD_OVERHEAD
        if self._pending_since is None:
            self._pending_since = time.monotonic()
        elif self._pending_bytes > self.chunk_size:  # mcap finished a chunk by itself
            self._pending_bytes = 0
            self._pending_since = None

    def flush(self):
        """Finish the open chunk (if any) and hand it to the OS: it survives a SIGKILL."""
        if self.closed:
            return
        self._writer.flush()
        self._pending_bytes = 0
        self._pending_since = None

    def flush_if_older(self, max_age):
        """
        Call :meth:`flush` if the oldest unflushed message is older than ``max_age`` [s].

        Returns
        -------
        bool
            True if a chunk was finished.

        """
        if self._pending_since is not None and time.monotonic() - self._pending_since >= \
                max_age:
            self.flush()
            return True
        return False

    # -- metadata / close --------------------------------------------------------------------
    def metadata(self):
        """Return the current rosbag2 metadata as a dict (v9)."""
        empty = self._end_ns < 0
        return bag_metadata(os.path.basename(self.path), self._topics, self._counts,
                            0 if empty else self._start_ns, 0 if empty else self._end_ns,
                            self.compression)

    def _write_metadata_record(self):
        self._writer.add_metadata('rosbag2', {
            'serialized_metadata': _dump(self.metadata()),
            'ROS_DISTRO': ROS_DISTRO,
            'ros_distro': ROS_DISTRO,
        })

    def close(self):
        """Finish the last chunk, write the rosbag2 metadata, the summary and the footer."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.flush()
            self._write_metadata_record()
            self._writer.finish()
        finally:
            self._sink.close()
        if self._metadata_yaml:
            meta_path = os.path.join(os.path.dirname(self.path), 'metadata.yaml')
            tmp = meta_path + '.tmp'
            with open(tmp, 'w', encoding='utf-8') as stream:
                stream.write(_dump({'rosbag2_bagfile_information': self.metadata()}))
            os.replace(tmp, meta_path)
