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
import operator
import os
import secrets
import time

from mcap.writer import CompressionType, Writer
from sea_adrc_ros import __version__
from sea_adrc_ros.bag.msgdefs import full_message_definition
from sea_adrc_ros.bag.qos_yaml import dump_profiles, load_profiles
from sea_adrc_ros.core.errors import InputError
import yaml

__all__ = ['BagWriter', 'COMPRESSIONS', 'METADATA_VERSION', 'MIN_CHUNK_SIZE', 'ROS_DISTRO',
           'bag_metadata', 'check_output', 'resolve_output']

METADATA_VERSION = 9  # rosbag2 metadata version of ROS 2 Jazzy
ROS_DISTRO = 'jazzy'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
DEFAULT_CHUNK_SIZE = 1024 * 1024  # [bytes] uncompressed chunk size (rosbag2 default: 768 KiB)
MIN_CHUNK_SIZE = 1024  # [bytes] smallest chunk: below it the chunk and index overhead dominates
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


def _existing_ancestor(path):
    """Return the nearest existing ancestor of ``path`` (a folder, or a file in the way)."""
    parent = os.path.dirname(os.path.abspath(path))
    while not os.path.lexists(parent):
        parent = os.path.dirname(parent)
    return parent


def check_output(path, overwrite=False):
    """
    Check, before any work, that a bag can be written at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        ``*.mcap`` file or bag folder (as :class:`BagWriter` takes it).
    overwrite : bool
        An existing file may be replaced.

    Returns
    -------
    str
        The ``.mcap`` file that would be written.

    Raises
    ------
    InputError
        If the file exists (and ``overwrite`` is false) or is a folder, the bag folder is a
        file, a parent is a file, or the nearest existing folder is not writable.

    """
    mcap_file, bag_dir = resolve_output(path)
    if bag_dir is not None and os.path.lexists(bag_dir) and not os.path.isdir(bag_dir):
        raise InputError(f'{bag_dir}: exists and is not a folder (a bag folder was asked for; '
                         'name the file *.mcap for a single file)')
    if os.path.isdir(mcap_file):
        raise InputError(f'{mcap_file}: is a folder, not a bag file')
    if os.path.lexists(mcap_file) and not overwrite:
        raise InputError(f'{mcap_file}: exists (choose another name, or overwrite it)')
    ancestor = _existing_ancestor(mcap_file)
    if not os.path.isdir(ancestor):
        raise InputError(f'{mcap_file}: cannot be created, {ancestor} is a file, not a folder')
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f'{mcap_file}: cannot be created, folder {ancestor} is not writable')
    return mcap_file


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

    def __init__(self, file):
        self._file = file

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
    chunk_size : int >= MIN_CHUNK_SIZE
        Uncompressed chunk size [bytes] at which a chunk is finished and written.
    metadata_yaml : bool or None
        Write ``metadata.yaml`` next to the file on close; default: only for a bag folder.
    overwrite : bool
        Replace an existing file instead of raising ``FileExistsError``.
    atomic : bool
        Write to a temporary file beside ``path`` and rename it onto ``path`` only when
        :meth:`close` succeeds (an existing file stays untouched until then; a failed or
        :meth:`abandon`-ed write leaves nothing). The recorder writes in place instead, so
        a killed recording leaves a recoverable file.
    file : binary file object, optional
        Write into this open file instead of opening ``path`` (``path`` still names the bag;
        tests pass a size-limited file to simulate a full disk).

    Raises
    ------
    InputError
        For a bad compression or chunk size, or an output that cannot be created.
    FileExistsError
        If the file exists and ``overwrite`` is false.

    """

    def __init__(self, path, compression='zstd', chunk_size=DEFAULT_CHUNK_SIZE,
                 metadata_yaml=None, overwrite=False, atomic=False, file=None):
        if compression not in COMPRESSIONS:
            raise InputError(f'compression must be one of {sorted(COMPRESSIONS)}, '
                             f'got {compression!r}')
        try:
            size = operator.index(chunk_size)
        except TypeError:
            size = None
        if size is None or size < MIN_CHUNK_SIZE:
            raise InputError(f'chunk_size must be an integer >= {MIN_CHUNK_SIZE} bytes, '
                             f'got {chunk_size!r}')
        self.path, self.bag_dir = resolve_output(path)
        self._metadata_yaml = (self.bag_dir is not None) if metadata_yaml is None \
            else bool(metadata_yaml)
        self._temp_path = None
        if file is None:
            file = self._open(path, overwrite, atomic)
        self.compression = compression
        self.chunk_size = size
        self._sink = _UnbufferedSink(file)
        self._writer = Writer(self._sink, chunk_size=self.chunk_size,
                              compression=COMPRESSIONS[compression])
        self._add_message = self._writer.add_message
        self._schemas = {}   # (type name, schema encoding, definition) -> schema id
        self._topics = []    # channel id - 1 -> topic dict
        self._by_name = {}   # topic name -> channel id
        self._counts = []    # channel id - 1 -> message count
        self._start_ns = _NO_TIME   # first log time [ns]
        self._end_ns = -1           # last log time [ns]
        self._pending_bytes = 0       # bytes added since the last finished chunk (estimate)
        self._pending_since = None    # monotonic time [s] of the first unflushed message
        self.closed = False
        try:
            self._writer.start(profile='ros2', library='sea_adrc_ros ' + __version__)
            self._write_metadata_record()
        except OSError:
            self.abandon()
            raise

    def _open(self, path, overwrite, atomic):
        """Check the output, create its folder, open the file (or a temporary one)."""
        if os.path.lexists(self.path) and not overwrite and not os.path.isdir(self.path):
            raise FileExistsError(f'{self.path}: bag file exists (choose another name, or '
                                  'overwrite it)')
        check_output(path, overwrite=True)
        try:
            os.makedirs(self.bag_dir or os.path.dirname(self.path) or '.', exist_ok=True)
            if not atomic:
                return open(self.path, 'wb', buffering=0)
            # beside the target (same file system: the rename is atomic), mode 0666 & ~umask
            # like any new file (mkstemp's 0600 would hide a recovered bag from its group)
            self._temp_path = os.path.join(
                os.path.dirname(os.path.abspath(self.path)),
                f'.{os.path.basename(self.path)}.{secrets.token_hex(6)}.partial')
            fd = os.open(self._temp_path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
            return os.fdopen(fd, 'wb', buffering=0)
        except OSError as error:
            raise InputError(f'{self.path}: cannot create the bag file: '
                             f'{error.strerror or error}') from None

    # -- context manager ---------------------------------------------------------------------
    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        if exc_type is not None and self._temp_path is not None:
            self.abandon()   # an atomic write that failed leaves nothing behind
        else:
            self.close()
        return False

    # -- topics ------------------------------------------------------------------------------
    def add_topic(self, name, msg_type, offered_qos_profiles=(), type_hash='',
                  definition=None, message_encoding='cdr', schema_encoding='ros2msg',
                  channel_metadata=None, new_channel=False):
        """
        Register a topic (schema + channel) and return its channel id.

        Parameters
        ----------
        name : str
            Fully qualified topic name (``/motor/joint_state``).
        msg_type : str
            ``pkg/msg/Type`` (the schema name; '' with ``schema_encoding=''``: no schema).
        offered_qos_profiles : list of dict
            The publishers' offered QoS (rosbag2 profile dicts).
        type_hash : str
            ``RIHS01_...`` type description hash, '' if unknown.
        definition : str or None
            Schema text; default: the ``ros2msg`` text from the installed ``.msg`` files.
        message_encoding, schema_encoding : str
            The channel's and the schema's encodings (``cdr``/``ros2msg`` for ROS 2; a
            recovered foreign channel keeps its own, e.g. ``json``/``jsonschema``).
        channel_metadata : dict or None
            The channel's metadata as stored (a recovered channel keeps its own); default:
            ``offered_qos_profiles`` and ``topic_type_hash``.
        new_channel : bool
            Always register a new channel, even for a topic already registered (recovery
            copies every channel of a file, also two on one topic).

        Raises
        ------
        ValueError
            If the topic is already registered with another type (and not ``new_channel``).

        """
        if name in self._by_name and not new_channel:
            cid = self._by_name[name]
            if self._topics[cid - 1]['type'] != msg_type:
                raise ValueError(f'topic {name} already recorded as '
                                 f'{self._topics[cid - 1]["type"]}, not {msg_type}')
            return cid
        if schema_encoding or msg_type:
            text = full_message_definition(msg_type) if definition is None else definition
            key = (msg_type, schema_encoding, text)
            schema_id = self._schemas.get(key)
            if schema_id is None:
                schema_id = self._writer.register_schema(msg_type, schema_encoding,
                                                         text.encode())
                self._schemas[key] = schema_id
        else:
            schema_id = 0   # a schemaless channel (allowed by MCAP, e.g. raw JSON)
        profiles = load_profiles(list(offered_qos_profiles))
        metadata = {'offered_qos_profiles': dump_profiles(profiles),
                    'topic_type_hash': type_hash} if channel_metadata is None \
            else dict(channel_metadata)
        cid = self._writer.register_channel(name, message_encoding, schema_id, metadata)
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
        """
        Finish the last chunk, write the rosbag2 metadata, the summary and the footer.

        An atomic writer then renames its temporary file onto the path. If writing fails
        (e.g. ``ENOSPC``) the error propagates and the writer is closed: an in-place file
        keeps everything up to its last complete chunk (``sea_bag recover``), an atomic one
        is removed.
        """
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.flush()
            self._write_metadata_record()
            self._writer.finish()
        except BaseException:
            self._sink.close()
            self._remove_temp()
            raise
        self._sink.close()
        if self._temp_path is not None:
            os.replace(self._temp_path, self.path)
            self._temp_path = None
        if self._metadata_yaml:
            meta_path = os.path.join(os.path.dirname(self.path), 'metadata.yaml')
            tmp = meta_path + '.tmp'
            with open(tmp, 'w', encoding='utf-8') as stream:
                stream.write(_dump({'rosbag2_bagfile_information': self.metadata()}))
            os.replace(tmp, meta_path)

    def abandon(self):
        """
        Stop writing at once: close the file without a summary (nothing more is written).

        After a write error (a full disk) this is what keeps the file as it is: recoverable
        up to its last complete chunk. An atomic writer's temporary file is removed.
        """
        if self.closed:
            return
        self.closed = True
        try:
            self._sink.close()
        finally:
            self._remove_temp()

    def _remove_temp(self):
        if self._temp_path is not None:
            try:
                os.unlink(self._temp_path)
            except FileNotFoundError:
                pass
            self._temp_path = None
