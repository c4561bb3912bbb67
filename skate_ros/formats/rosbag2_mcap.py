"""rosbag2-compatible MCAP bags: a thread-safe writer of serialized CDR, a damage-tolerant reader.

Layout as rosbag2_storage_mcap writes it (docs/FORMATS.md): header profile ``ros2``; one schema
per type (``pkg/msg/Type``, encoding ``ros2msg``, text from :mod:`.msgdefs`); one channel per
topic (message encoding ``cdr``, metadata ``offered_qos_profiles`` and ``topic_type_hash``);
chunked, compressed, indexed; a ``rosbag2`` metadata record holding ``serialized_metadata``.

A path ending in ``.mcap`` is a single MCAP file. Any other path is a rosbag2 bag directory
``X/`` holding ``X_0.mcap`` and ``metadata.yaml`` (version 9), written when the bag opens and
whenever a topic is added, and rewritten with the final counts at :meth:`BagWriter.close`.
"""
from __future__ import annotations

import contextlib
import heapq
import logging
import threading
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Iterator, NamedTuple

import yaml
from mcap.reader import SeekingReader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from skate_ros.core.errors import FormatError
from . import cdr, msgdefs
from .settings import McapParams, mcap_params

LOG = logging.getLogger(__name__)

MAGIC = b'\x89MCAP0\r\n'
PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
BAG_VERSION = 9
_UINT64_MAX = 2**64 - 1
_COMPRESSION = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
# rmw's "infinite" duration as rosbag2 spells it in QoS YAML
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}


class TopicInfo(NamedTuple):
    """A topic of a bag: name, ``pkg/msg/Type``, message count, QoS YAML and RIHS01 hash."""

    name: str
    msg_type: str
    message_count: int
    qos_profile_yaml: str
    type_hash: str


class BagMessage(NamedTuple):
    """One stored message: serialized CDR bytes with its two timestamps (ns)."""

    topic: str
    msg_type: str
    data: bytes
    log_time_ns: int
    publish_time_ns: int


def qos_profile_yaml(reliability: str = 'reliable', durability: str = 'volatile',
                     depth: int = 10, history: str = 'keep_last') -> str:
    """An ``offered_qos_profiles`` YAML string (one profile) in rosbag2's v9 spelling."""
    profile = {'history': history, 'depth': int(depth), 'reliability': reliability,
               'durability': durability, 'deadline': dict(_INFINITE),
               'lifespan': dict(_INFINITE), 'liveliness': 'automatic',
               'liveliness_lease_duration': dict(_INFINITE),
               'avoid_ros_namespace_conventions': False}
    return yaml.safe_dump([profile], sort_keys=False)


DEFAULT_QOS = qos_profile_yaml()


class _FlushingStream:
    """File wrapper handing every write straight to the OS: a chunk, once written, survives a
    crash of this process (the mcap writer only writes whole records)."""

    def __init__(self, path: Path):
        self._file = open(path, 'wb')

    def write(self, data: bytes) -> int:
        n = self._file.write(data)
        self._file.flush()
        return n

    def tell(self) -> int:
        return self._file.tell()

    def flush(self) -> None:
        self._file.flush()

    def close(self) -> None:
        self._file.close()


class BagWriter:
    """Writes serialized messages to a rosbag2-compatible MCAP bag. ``write`` is thread-safe.

    Args:
        path: bag directory (created; must not exist or be empty) or a ``.mcap`` file path.
        params: chunking/compression, default ``config/formats.yaml`` ``mcap``.
        custom_data: string pairs stored in metadata.yaml ``custom_data``.

    Raises:
        FormatError: the directory exists and is not empty, or the file cannot be created.
    """

    def __init__(self, path: str | Path, params: McapParams | None = None,
                 custom_data: dict[str, str] | None = None):
        self.params = params or mcap_params()
        self.path = Path(path)
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        if self.path.suffix == '.mcap':
            self.bag_dir: Path | None = None
            self.mcap_path = self.path
        else:
            if self.path.exists() and (not self.path.is_dir() or any(self.path.iterdir())):
                raise FormatError(f'bag directory {self.path} already exists and is not empty')
            self.bag_dir = self.path
            self.mcap_path = self.path / f'{self.path.name}_0.mcap'
        try:
            self.mcap_path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = _FlushingStream(self.mcap_path)
        except OSError as exc:
            raise FormatError(f'cannot create {self.mcap_path}: {exc}') from None
        self._lock = threading.Lock()
        self._writer = Writer(self._stream, chunk_size=self.params.chunk_size_bytes,
                              compression=_COMPRESSION[self.params.compression],
                              enable_data_crcs=True)
        try:
            self._writer.start(profile=PROFILE, library='skate_ros')
        except OSError as exc:
            self._stream.close()
            raise FormatError(f'cannot write {self.mcap_path}: {exc}') from None
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, tuple[int, str, str, str]] = {}  # name -> id, type, qos, hash
        self._counts: dict[str, int] = {}
        self._disk_counts: dict[str, int] = {}  # the counts of the chunks handed to the OS
        self._t_min: int | None = None
        self._t_max: int | None = None
        self._chunk_t: tuple[int, int] | None = None  # log-time span of the chunk being filled
        self._span_ns = int(self.params.chunk_max_span_s * 1e9)
        self.closed = False
        self.failed: str | None = None  # what a write error stopped, once one has
        self.error_errno: int | None = None
        self._write_metadata_yaml()

    def add_topic(self, name: str, msg_type: str, qos_profile_yaml: str | None = None,
                  schema: Schema | None = None, type_hash: str | None = None) -> None:
        """Declare topic ``name`` of ``msg_type`` (``pkg/msg/Type``); again with the same type is
        a no-op.

        Args:
            schema, type_hash: the schema record and hash to store (e.g. copied from another
                bag); default the installed interface's text and hash.

        Raises:
            FormatError: the topic exists with another type, or the type's interface files are
            not installed.
        """
        msg_type = msgdefs.full_name(msg_type)
        with self._lock:
            self._check_open()
            if name in self._topics:
                if self._topics[name][1] != msg_type:
                    raise FormatError(f'topic {name!r} already added as {self._topics[name][1]}, '
                                      f'not {msg_type}')
                return
            qos = DEFAULT_QOS if qos_profile_yaml is None else qos_profile_yaml
            rihs = cdr.typestore().hash_rihs01(msg_type) if type_hash is None else type_hash
            if msg_type not in self._schemas:
                if schema is None:
                    schema = Schema(id=0, name=msg_type, encoding=SCHEMA_ENCODING,
                                    data=msgdefs.schema_text(msg_type).encode('utf-8'))
                with self._io('registering a schema'):
                    self._schemas[msg_type] = self._writer.register_schema(
                        msg_type, schema.encoding, bytes(schema.data))
            with self._io('registering a channel'):
                cid = self._writer.register_channel(
                    name, MESSAGE_ENCODING, self._schemas[msg_type],
                    {'offered_qos_profiles': qos, 'topic_type_hash': rihs})
            self._topics[name] = (cid, msg_type, qos, rihs)
            self._counts[name] = 0
            self._write_metadata_yaml()

    def write(self, topic: str, cdr_bytes: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one serialized message (stored as given). ``publish_time_ns`` None = log time.

        Raises:
            FormatError: unknown topic, closed writer, or a time outside uint64.
        """
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        for label, value in (('log_time_ns', log_time_ns), ('publish_time_ns', publish)):
            if isinstance(value, bool) or not isinstance(value, int) or \
                    not 0 <= value <= _UINT64_MAX:
                raise FormatError(f'{topic}: {label} must be an integer in uint64, got {value!r}')
        data = bytes(cdr_bytes)
        with self._lock:
            self._check_open()
            if topic not in self._topics:
                raise FormatError(f'topic {topic!r} was not added (known: {sorted(self._topics)})')
            lo, hi = self._chunk_t or (log_time_ns, log_time_ns)
            lo, hi = min(lo, log_time_ns), max(hi, log_time_ns)
            if hi - lo > self._span_ns:
                # this message would stretch the open chunk past the span bound: close it first
                self._flush_locked()
                lo = hi = log_time_ns
            before = self._stream.tell()
            with self._io('writing a message'):
                self._writer.add_message(self._topics[topic][0], log_time_ns, data, publish)
            self._counts[topic] += 1
            self._t_min = log_time_ns if self._t_min is None else min(self._t_min, log_time_ns)
            self._t_max = log_time_ns if self._t_max is None else max(self._t_max, log_time_ns)
            # the size bound may have closed the chunk (this message included)
            if self._stream.tell() != before:
                self._chunk_t = None
                self._disk_counts = dict(self._counts)
            else:
                self._chunk_t = (lo, hi)

    def flush(self) -> None:
        """Close the chunk being filled and hand it to the OS (a recorder may call this on a
        timer so that an idle bag loses nothing)."""
        with self._lock:
            if not self.closed:
                self._flush_locked()

    def update_metadata(self) -> None:
        """Close the open chunk and rewrite metadata.yaml with the counts on disk, so that a
        bag cut short by a crash still says what it holds (a recorder calls this on a timer)."""
        with self._lock:
            if not self.closed:
                self._flush_locked()
                self._write_metadata_yaml()

    def close(self) -> None:
        """Finish the file (metadata record, summary, footer) and rewrite metadata.yaml.

        After a write error (:attr:`failed`) it only closes the file: what is on disk up to the
        error stays readable (``skate-ros bag-repair`` makes it a complete bag).

        Raises:
            FormatError: the file cannot be finished (e.g. the disk is full); the file is
            closed either way.
        """
        with self._lock:
            if self.closed:
                return
            try:
                if self.failed is None:
                    self._flush_locked()
                    info = self._bag_info()
                    with self._io('finishing the file'):
                        self._writer.add_metadata('rosbag2', {
                            'serialized_metadata': yaml.safe_dump(info, sort_keys=False).strip()})
                        self._writer.finish()
            finally:
                self.closed = True
                try:
                    self._stream.close()
                except OSError:  # the data that did not fit is lost either way
                    pass
                self._write_metadata_yaml()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Topic name -> message type of the topics added so far."""
        return {name: v[1] for name, v in self._topics.items()}

    def _check_open(self) -> None:
        if self.failed is not None:
            raise FormatError(f'bag {self.path} stopped after a write error: {self.failed}')
        if self.closed:
            raise FormatError(f'bag {self.path} is closed')

    @contextlib.contextmanager
    def _io(self, what: str) -> Iterator[None]:
        """An OSError (disk full, I/O error) while ``what`` fails the writer for good: the mcap
        writer's state no longer matches the file."""
        try:
            yield
        except OSError as exc:
            self.failed = f'{what} to {self.mcap_path}: {exc}'
            self.error_errno = exc.errno
            raise FormatError(f'bag {self.path}: {self.failed}') from exc

    def _flush_locked(self) -> None:
        if self.failed is None:
            with self._io('writing a chunk'):
                self._writer.flush()
            self._disk_counts = dict(self._counts)
        self._chunk_t = None

    def _bag_info(self) -> dict[str, Any]:
        start = self._t_min or 0
        duration = (self._t_max - self._t_min) if self._t_min is not None else 0
        # after a write error only what reached the file counts
        counts = self._counts if self.failed is None else \
            {name: self._disk_counts.get(name, 0) for name in self._counts}
        count = sum(counts.values())
        qos_list = {name: yaml.safe_load(v[2]) or [] for name, v in self._topics.items()}
        return {
            'version': BAG_VERSION,
            'storage_identifier': 'mcap',
            'relative_file_paths': [self.mcap_path.name],
            'duration': {'nanoseconds': duration},
            'starting_time': {'nanoseconds_since_epoch': start},
            'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': name, 'type': v[1], 'serialization_format': 'cdr',
                                    'offered_qos_profiles': qos_list[name],
                                    'type_description_hash': v[3]},
                 'message_count': counts[name]}
                for name, v in self._topics.items()],
            'compression_format': '',
            'compression_mode': '',
            'files': [{'path': self.mcap_path.name,
                       'starting_time': {'nanoseconds_since_epoch': start},
                       'duration': {'nanoseconds': duration}, 'message_count': count}],
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.params.ros_distro,
        }

    def _write_metadata_yaml(self) -> None:
        if self.bag_dir is None:
            return
        text = yaml.safe_dump({'rosbag2_bagfile_information': self._bag_info()}, sort_keys=False)
        tmp = self.bag_dir / 'metadata.yaml.tmp'
        try:
            tmp.write_text(text, encoding='utf-8')
            tmp.replace(self.bag_dir / 'metadata.yaml')  # atomic: never a half-written file
        except OSError as exc:  # e.g. a full disk: the last complete metadata.yaml stays
            LOG.warning('bag %s: cannot rewrite metadata.yaml: %s', self.path, exc)
            tmp.unlink(missing_ok=True)


def _custom_data_of(info: Any, where: str) -> dict[str, str]:
    if not isinstance(info, dict):
        raise FormatError(f'{where}: not a mapping')
    custom = info.get('custom_data')
    if custom is None:
        return {}
    if not isinstance(custom, dict) or not all(isinstance(k, str) and isinstance(v, str)
                                               for k, v in custom.items()):
        raise FormatError(f'{where}: custom_data must map strings to strings, got {custom!r:.80}')
    return dict(custom)


def read_metadata_yaml(meta: Path) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` of a bag's metadata.yaml, with the fields a reader uses
    checked: ``relative_file_paths`` a list of file names, ``custom_data`` strings.

    Raises:
        FormatError: unreadable, not UTF-8, not YAML, or a field of the wrong type (named).
    """
    try:
        text = meta.read_text(encoding='utf-8')
        doc = yaml.safe_load(text)
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise FormatError(f'{meta}: not a readable rosbag2 metadata file ({exc})') from None
    info = doc.get('rosbag2_bagfile_information') if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise FormatError(f'{meta}: no rosbag2_bagfile_information mapping')
    names = info.get('relative_file_paths')
    if not isinstance(names, list) or not all(isinstance(n, str) and n and
                                              Path(n).name == n for n in names):
        raise FormatError(f'{meta}: relative_file_paths must be a list of file names, got '
                          f'{names!r:.80}')
    info = dict(info)
    info['custom_data'] = _custom_data_of(info, str(meta))
    return info


class _FileScan(NamedTuple):
    path: Path
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    counts: dict[int, int]
    metadata: dict[str, dict[str, str]]
    damage: str | None


def _scan(path: Path) -> _FileScan:
    """One strict pass over an MCAP file (CRCs checked), stopping at the first damage."""
    size = path.stat().st_size
    with open(path, 'rb') as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise FormatError(f'{path}: not an MCAP file (bad or missing magic)')
        f.seek(0)
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        counts: dict[int, int] = {}
        metadata: dict[str, dict[str, str]] = {}
        damage = None
        ended = False
        try:
            for rec in _records(f, size):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
                elif isinstance(rec, Metadata):
                    metadata[rec.name] = dict(rec.metadata)
            ended = True
        except Exception as exc:  # any decoding failure is damage: keep what came before it
            damage = (f'{path.name}: damaged or truncated at byte {f.tell()} of {size} '
                      f'({type(exc).__name__}: {exc})')
        if ended and f.read(1):
            damage = f'{path.name}: {size - f.tell() + 1} bytes after the end magic'
    return _FileScan(path, schemas, channels, counts, metadata, damage)


def _records(f: BinaryIO, size: int) -> Iterator[Any]:
    # The record size limit keeps a corrupt length field from allocating gigabytes.
    return StreamReader(f, validate_crcs=True, record_size_limit=max(size, 1)).records


class BagReader:
    """Reads a bag directory (metadata.yaml + MCAP files) or a single ``.mcap`` file.

    Attributes:
        topics: name -> :class:`TopicInfo` (cdr channels only; others are ignored).
        damage: None for an intact bag, else what is damaged and where (also logged).
        custom_data: metadata.yaml ``custom_data`` (or the MCAP's serialized_metadata's).
        message_count: messages readable (up to any damage).

    Raises:
        FormatError: the path is missing, or a file is not MCAP at all.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if not self.path.exists():
            raise FormatError(f'bag {self.path} does not exist')
        self.metadata: dict[str, Any] | None = None
        self.files = self._resolve_files()
        self._scans = [_scan(p) for p in self.files]
        problems = [s.damage for s in self._scans if s.damage]
        self.damage: str | None = '; '.join(problems) if problems else None
        if self.damage:
            LOG.warning('bag %s: %s (reading up to the damage)', self.path, self.damage)
        self.custom_data = self._custom_data()
        self.topics: dict[str, TopicInfo] = {}
        for scan in self._scans:
            for cid, ch in scan.channels.items():
                schema = scan.schemas.get(ch.schema_id)
                if ch.message_encoding != MESSAGE_ENCODING or schema is None:
                    continue
                old = self.topics.get(ch.topic)
                n = scan.counts.get(cid, 0) + (old.message_count if old else 0)
                self.topics[ch.topic] = TopicInfo(
                    ch.topic, schema.name, n, ch.metadata.get('offered_qos_profiles', ''),
                    ch.metadata.get('topic_type_hash', ''))
        self.message_count = sum(t.message_count for t in self.topics.values())

    def _resolve_files(self) -> list[Path]:
        if self.path.is_file():
            return [self.path]
        meta = self.path / 'metadata.yaml'
        if meta.is_file():
            info = read_metadata_yaml(meta)
            self.metadata = info
            files = [self.path / n for n in info['relative_file_paths']]
            missing = [str(p) for p in files if not p.is_file()]
            if missing:
                raise FormatError(f'{meta}: lists missing files {missing}')
            if files:
                return files
        files = sorted(self.path.glob('*.mcap'))
        if not files:
            raise FormatError(f'{self.path}: no metadata.yaml and no .mcap file')
        return files

    def _custom_data(self) -> dict[str, str]:
        if self.metadata is not None:
            return dict(self.metadata.get('custom_data') or {})
        for scan in self._scans:
            text = scan.metadata.get('rosbag2', {}).get('serialized_metadata')
            if text:
                try:
                    return _custom_data_of(yaml.safe_load(text), 'serialized_metadata')
                except (yaml.YAMLError, FormatError) as exc:
                    LOG.warning('%s: unreadable rosbag2 serialized_metadata (%s)', scan.path, exc)
        return {}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order (ties keep file order), optionally of some topics only."""
        wanted = set(topics) if topics is not None else None
        iters = [self._file_messages(scan, wanted) for scan in self._scans]
        yield from heapq.merge(*iters, key=lambda m: m.log_time_ns)

    __iter__ = messages

    def _file_messages(self, scan: _FileScan, wanted: set[str] | None) -> Iterator[BagMessage]:
        types = {cid: self.topics[ch.topic].msg_type for cid, ch in scan.channels.items()
                 if ch.topic in self.topics and (wanted is None or ch.topic in wanted)}
        if scan.damage is None:
            with open(scan.path, 'rb') as f:
                reader = SeekingReader(f, validate_crcs=True)
                for _, ch, msg in reader.iter_messages(log_time_order=True):
                    if ch.id in types:
                        yield BagMessage(ch.topic, types[ch.id], bytes(msg.data), msg.log_time,
                                         msg.publish_time)
            return
        # Damaged: no usable index. Read linearly up to the damage, then order by log time.
        out = []
        size = scan.path.stat().st_size
        with open(scan.path, 'rb') as f:
            try:
                for rec in _records(f, size):
                    if isinstance(rec, Message) and rec.channel_id in types:
                        out.append(BagMessage(scan.channels[rec.channel_id].topic,
                                              types[rec.channel_id], bytes(rec.data),
                                              rec.log_time, rec.publish_time))
            except Exception:  # the damage found by _scan; already reported
                pass
        out.sort(key=lambda m: m.log_time_ns)
        yield from out
