"""Repair a bag that a crash, a kill or a full disk cut short, or that is damaged in places.

What ``ros2 bag reindex`` and ``mcap recover`` do: every record the mcap library can still read
is copied, in file order, into a new, complete bag (summary, chunk and message indexes, CRCs,
the ``rosbag2`` metadata record) with a metadata.yaml that counts what it holds. A chunk whose
CRC or compression is broken is skipped and reading goes on after it (its length field still
frames it); reading stops where the record framing itself is broken or the file ends (the
chunk being written when the process died). The source is never modified.
"""
from __future__ import annotations

import logging
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from mcap.records import Channel, Chunk, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from skate_ros.core.errors import FormatError
from .rosbag2_mcap import MAGIC, MESSAGE_ENCODING, BagWriter, read_metadata_yaml

LOG = logging.getLogger(__name__)


class RepairReport(NamedTuple):
    """What :func:`repair_bag` kept and lost.

    Attributes:
        source, out: the damaged bag and the new one.
        messages: topic -> messages copied.
        chunks: chunks copied; ``lost_chunks``: one line per chunk skipped (where and why).
        stopped: per file, where reading stopped before the end and why (None: read to the end).
        orphans: messages whose channel or schema record was lost (not copied).
    """

    source: str
    out: str
    messages: dict[str, int]
    chunks: int
    lost_chunks: list[str]
    stopped: list[str]
    orphans: int

    def to_json(self) -> dict[str, Any]:
        return {'source': self.source, 'out': self.out, 'messages': dict(self.messages),
                'message_count': sum(self.messages.values()), 'chunks': self.chunks,
                'lost_chunks': list(self.lost_chunks), 'stopped': list(self.stopped),
                'orphan_messages': self.orphans}


def default_output(src: Path) -> Path:
    """``X.mcap`` -> ``X.repaired.mcap``; bag directory ``X`` -> ``X_repaired``."""
    if src.suffix == '.mcap' and not src.is_dir():
        return src.with_name(src.stem + '.repaired.mcap')
    return src.with_name(src.name + '_repaired')


def _source_files(src: Path) -> tuple[list[Path], dict[str, str]]:
    """The MCAP files of ``src`` and its custom_data, from metadata.yaml when it is readable."""
    if src.is_file():
        return [src], {}
    meta = src / 'metadata.yaml'
    if meta.is_file():
        try:
            info = read_metadata_yaml(meta)
            files = [src / n for n in info['relative_file_paths'] if (src / n).is_file()]
            if files:
                return files, dict(info['custom_data'])
        except FormatError as exc:  # the MCAP files are the truth: fall back to them
            LOG.warning('%s (using the .mcap files of %s)', exc, src)
    files = sorted(src.glob('*.mcap'))
    if not files:
        raise FormatError(f'{src}: no .mcap file to repair')
    return files, {}


class _Copier:
    def __init__(self, writer: BagWriter):
        self.writer = writer
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.messages: dict[str, int] = {}
        self.orphans = 0
        self.refused: set[str] = set()
        self.custom_data: dict[str, str] = {}

    def take(self, rec: Any) -> None:
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        elif isinstance(rec, Metadata) and rec.name == 'rosbag2':
            try:
                doc = yaml.safe_load(rec.metadata.get('serialized_metadata', '')) or {}
                custom = doc.get('custom_data') or {}
                self.custom_data.update({str(k): str(v) for k, v in custom.items()})
            except (yaml.YAMLError, AttributeError, TypeError, ValueError):
                pass
        elif isinstance(rec, Message):
            self._message(rec)

    def _message(self, msg: Message) -> None:
        ch = self.channels.get(msg.channel_id)
        schema = self.schemas.get(ch.schema_id) if ch is not None else None
        if ch is None or schema is None or ch.message_encoding != MESSAGE_ENCODING:
            self.orphans += 1
            return
        if ch.topic in self.refused:
            self.orphans += 1
            return
        if ch.topic not in self.writer.topics:
            try:
                self.writer.add_topic(ch.topic, schema.name,
                                      ch.metadata.get('offered_qos_profiles') or None,
                                      schema=schema,
                                      type_hash=ch.metadata.get('topic_type_hash') or None)
            except FormatError as exc:  # e.g. a schema name that is not pkg/msg/Type
                LOG.warning('not copying %s: %s', ch.topic, exc)
                self.refused.add(ch.topic)
                self.orphans += 1
                return
        self.writer.write(ch.topic, msg.data, msg.log_time, msg.publish_time)
        self.messages[ch.topic] = self.messages.get(ch.topic, 0) + 1


def _salvage(path: Path, copier: _Copier, lost: list[str], stopped: list[str]) -> int:
    """Copy what is readable of one MCAP file; returns the chunks copied."""
    size = path.stat().st_size
    chunks = 0
    with open(path, 'rb') as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise FormatError(f'{path}: not an MCAP file (bad or missing magic)')
        f.seek(0)
        records = StreamReader(f, emit_chunks=True, validate_crcs=False,
                               record_size_limit=max(size, 1)).records
        while True:
            at = f.tell()
            try:
                rec = next(records)
            except StopIteration:
                break
            except Exception as exc:  # framing broken or the file ends: nothing after is found
                stopped.append(f'{path.name}: stopped at byte {at} of {size} '
                               f'({type(exc).__name__}: {exc})')
                break
            if isinstance(rec, Chunk):
                try:
                    inner = breakup_chunk(rec, validate_crc=True)
                except Exception as exc:  # a bad CRC or compression: skip this chunk only
                    lost.append(f'{path.name}: chunk at byte {at} ({type(exc).__name__}: {exc})')
                    continue
                chunks += 1
                for r in inner:
                    copier.take(r)
            else:
                copier.take(rec)
    return chunks


def repair_bag(src: str | Path, out: str | Path | None = None) -> RepairReport:
    """Write a complete, indexed copy of what is readable in bag ``src`` to ``out``.

    Args:
        src: bag directory or ``.mcap`` file.
        out: new bag directory or ``.mcap`` file (default :func:`default_output`); must not
            exist (a directory may exist empty).

    Raises:
        FormatError: ``src`` missing or not MCAP, ``out`` exists, or nothing can be written.
    """
    src = Path(src)
    if not src.exists():
        raise FormatError(f'bag {src} does not exist')
    out = Path(out) if out is not None else default_output(src)
    if out.resolve() == src.resolve():
        raise FormatError(f'{out}: the repaired bag must not replace its source')
    if out.suffix == '.mcap' and out.exists():
        raise FormatError(f'{out} already exists')
    files, custom = _source_files(src)
    for path in files:
        with open(path, 'rb') as f:
            if f.read(len(MAGIC)) != MAGIC:
                raise FormatError(f'{path}: not an MCAP file (bad or missing magic)')
    writer = BagWriter(out, custom_data=custom)
    copier = _Copier(writer)
    lost: list[str] = []
    stopped: list[str] = []
    chunks = 0
    try:
        for path in files:
            chunks += _salvage(path, copier, lost, stopped)
        if not custom and copier.custom_data:
            writer.custom_data = dict(copier.custom_data)
    finally:
        writer.close()
    return RepairReport(str(src), str(out), copier.messages, chunks, lost, stopped,
                        copier.orphans)
