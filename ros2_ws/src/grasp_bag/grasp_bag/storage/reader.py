"""Reading bags: messages in log-time order, topics, episodes and the run's manifest.

Any bag path works: a bag directory (``metadata.yaml`` and ``*.mcap``), one ``.mcap`` file, or a
list of either. Indexed files are read through their chunk indexes, in log-time order across
chunks and files, decompressing only the chunks that hold the requested topics. A file without
index (its recording is still running, or was cut off) is read through from the start instead,
with a warning, as far as it goes. A chunk that fails its checksum or does not decompress is
skipped with a warning; everything else is still returned. Problems that leave nothing to read
(no such path, not an MCAP file, not a ROS 2 bag) raise :class:`BagError`.
"""

from __future__ import annotations

import heapq
import itertools
import re
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import zstandard
from mcap.exceptions import McapError
from mcap.reader import SeekingReader
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader, breakup_chunk
from mcap.summary import Summary

from grasp_bag.storage.common import (
    EPISODE_RECORD,
    MANIFEST_RECORD,
    MESSAGE_ENCODING,
    PROFILE,
    SCHEMA_ENCODING,
    BagError,
    EpisodeInfo,
    Warn,
    is_record,
    manifest_from_record,
    warn_with,
)
from grasp_bag.storage.definitions import QosDict, check_definition, deserialize, qos_from_yaml
from grasp_bag.storage.metadata import read_metadata_file

MAGIC = b"\x89MCAP0\r\n"
# What reading damaged bytes can raise, from the mcap package, struct, zstd or text decoding.
READ_ERRORS = (
    McapError,
    CRCValidationError,
    struct.error,
    zstandard.ZstdError,
    EOFError,
    ValueError,
    KeyError,
    IndexError,
    OverflowError,
    UnicodeDecodeError,
)
# Damaged length fields must not make the reader allocate the whole machine.
_RECORD_LIMIT = 1 << 31
_INDEX_SUFFIX = re.compile(r"_(\d+)\.mcap$")


@dataclass(frozen=True, slots=True)
class BagMessage:
    """One recorded message, as it went over the topic.

    Attributes:
        topic: Fully qualified topic name.
        type_name: ``pkg/msg/Type``.
        log_time_ns: When the recorder received it, nanoseconds since the epoch.
        publish_time_ns: The publisher's source timestamp.
        data: The serialised CDR bytes.
        sequence: The publisher's sequence number (0 when unknown).
        file: Name of the bag file it came from.
        definition: The bag's ``ros2msg`` schema of the type (empty when it has another
            encoding), checked against the installed type before decoding.
    """

    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes
    sequence: int = 0
    file: str = ""
    definition: str = ""

    def deserialize(self) -> Any:
        """The rclpy message.

        Raises:
            BagError: Its type is not installed, was recorded with another definition, or the
                bytes do not decode.
        """
        try:
            check_definition(self.type_name, self.definition)
            return deserialize(self.type_name, self.data)
        except BagError as error:
            raise BagError(self.file or self.topic, f"topic '{self.topic}': {error}") from None


@dataclass(frozen=True)
class TopicInfo:
    """A topic of a bag.

    Attributes:
        name: Fully qualified topic name.
        type_name: ``pkg/msg/Type``.
        message_count: Messages over all files read.
        qos: Offered QoS profiles as rosbag2 stores them.
        type_hash: ``RIHS01_...`` type hash, "" when unknown.
    """

    name: str
    type_name: str
    message_count: int
    qos: tuple[QosDict, ...] = ()
    type_hash: str = ""


@dataclass(frozen=True)
class FileInfo:
    """One file of a bag.

    Attributes:
        path: The file.
        size_bytes: Its size.
        message_count: Messages it holds (as far as readable).
        start_ns: Log time of its first message (None: no messages).
        end_ns: Log time of its last message.
        indexed: Whether it has its summary (False: unfinished or cut off; see ``recover``).
    """

    path: Path
    size_bytes: int
    message_count: int
    start_ns: int | None
    end_ns: int | None
    indexed: bool


@dataclass(frozen=True)
class BagInfo:
    """What :func:`bag_info` reports."""

    path: Path
    files: list[FileInfo]
    topics: list[TopicInfo]
    episodes: list[EpisodeInfo]
    manifest: dict[str, Any] | None

    @property
    def message_count(self) -> int:
        return sum(f.message_count for f in self.files)

    @property
    def start_ns(self) -> int | None:
        starts = [f.start_ns for f in self.files if f.start_ns is not None]
        return min(starts) if starts else None

    @property
    def end_ns(self) -> int | None:
        ends = [f.end_ns for f in self.files if f.end_ns is not None]
        return max(ends) if ends else None

    @property
    def duration_ns(self) -> int:
        start, end = self.start_ns, self.end_ns
        return 0 if start is None or end is None else end - start


def _describe(error: BaseException) -> str:
    # A read past the end raises EndOfFile or struct.error with little to say.
    return str(error) or "cut off"


def _file_index(path: Path) -> tuple[int, str]:
    match = _INDEX_SUFFIX.search(path.name)
    return (int(match.group(1)) if match else -1, path.name)


def bag_files(path: str | Path, on_warning: Warn | None = None) -> list[Path]:
    """The MCAP files of a bag directory (in split order), or ``[path]`` for a file.

    Raises:
        BagError: The path does not exist, or is a directory without MCAP files.
    """
    warn = warn_with(on_warning)
    path = Path(path)
    if not path.exists():
        raise BagError(path, "no such file or directory")
    if not path.is_dir():
        return [path]
    files = sorted(path.glob("*.mcap"), key=_file_index)
    if not files:
        if any(path.glob("*.db3")):
            raise BagError(path, "a sqlite3 bag; only MCAP bags are supported")
        raise BagError(path, "no .mcap files: not a bag directory")
    try:
        metadata = read_metadata_file(path)
    except BagError as error:
        warn(f"{error}; reading the .mcap files found instead")
        metadata = None
    if metadata is not None:
        listed = {Path(str(name)).name for name in metadata.get("relative_file_paths") or []}
        missing = sorted(listed - {f.name for f in files})
        if missing:
            warn(f"{path}: metadata.yaml lists missing files {missing}")
    return files


def _expand(paths: str | Path | Iterable[str | Path], warn: Warn) -> list[Path]:
    if isinstance(paths, str | Path):
        paths = [paths]
    files: list[Path] = []
    for path in paths:
        files.extend(bag_files(path, warn))
    return files


@dataclass
class _Scan:
    """Schemas, channels, counts and time range of a file read through."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    counts: dict[int, int] = field(default_factory=dict)
    start: int | None = None
    end: int | None = None


class _McapSource:
    """One MCAP file opened for reading, with or without its summary."""

    def __init__(self, path: Path, warn: Warn) -> None:
        self.path = path
        self._warn = warn
        try:
            self._stream: BinaryIO = path.open("rb")
        except OSError as error:
            raise BagError(path, f"cannot open ({error.strerror})") from None
        try:
            self.size = path.stat().st_size
            self._check_start()
            self.summary = self._read_summary()
        except BaseException:
            self._stream.close()
            raise
        self.indexed = self.summary is not None
        self._scanned: _Scan | None = None
        # Each schema's ros2msg text, decoded once: every message carries it for its check.
        self._definitions: dict[int, str] = {}

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> _McapSource:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- opening --------------------------------------------------------------------------------

    def _check_start(self) -> None:
        magic = self._stream.read(len(MAGIC))
        if not magic:
            raise BagError(self.path, "empty file")
        if magic != MAGIC:
            raise BagError(self.path, "not an MCAP file (wrong magic bytes)")
        try:
            header = next(self._records(len(MAGIC)))
        except (StopIteration, *READ_ERRORS):
            raise BagError(self.path, "MCAP file cut off inside its header") from None
        if not isinstance(header, Header):
            raise BagError(self.path, "not an MCAP file (no header record)")
        if header.profile != PROFILE:
            raise BagError(
                self.path, f"MCAP profile '{header.profile}': not a ROS 2 bag (expected 'ros2')"
            )

    def _read_summary(self) -> Summary | None:
        if self.size < len(MAGIC) * 2 + 20:
            return None
        try:
            self._stream.seek(-len(MAGIC), 2)
            if self._stream.read(len(MAGIC)) != MAGIC:
                return None
            self._stream.seek(0)
            summary = SeekingReader(self._stream, record_size_limit=_RECORD_LIMIT).get_summary()
        except READ_ERRORS as error:
            self._warn(
                f"{self.path}: damaged summary ({_describe(error)}); reading the file through"
            )
            return None
        if summary is None or summary.statistics is None:
            return None
        return summary

    def _records(self, offset: int, emit_chunks: bool = True) -> Iterator[Any]:
        self._stream.seek(offset)
        return StreamReader(
            self._stream, skip_magic=True, emit_chunks=emit_chunks, record_size_limit=_RECORD_LIMIT
        ).records

    # -- contents -------------------------------------------------------------------------------

    def schemas_and_channels(self) -> tuple[dict[int, Schema], dict[int, Channel]]:
        if self.summary is not None:
            return self.summary.schemas, self.summary.channels
        scan = self._scan_all()
        return scan.schemas, scan.channels

    def topics(self) -> list[TopicInfo]:
        schemas, channels = self.schemas_and_channels()
        counts = self.channel_counts()
        topics = []
        for channel_id, channel in sorted(channels.items()):
            schema = schemas.get(channel.schema_id)
            topics.append(
                TopicInfo(
                    name=channel.topic,
                    type_name=schema.name if schema is not None else "",
                    message_count=counts.get(channel_id, 0),
                    qos=tuple(qos_from_yaml(channel.metadata.get("offered_qos_profiles", ""))),
                    type_hash=channel.metadata.get("topic_type_hash", ""),
                )
            )
        return topics

    def channel_counts(self) -> dict[int, int]:
        if self.summary is not None and self.summary.statistics is not None:
            return dict(self.summary.statistics.channel_message_counts)
        return dict(self._scan_all().counts)

    def time_range(self) -> tuple[int | None, int | None, int]:
        """(first log time, last log time, message count)."""
        if self.summary is not None and self.summary.statistics is not None:
            stats = self.summary.statistics
            if stats.message_count == 0:
                return None, None, 0
            return stats.message_start_time, stats.message_end_time, stats.message_count
        scan = self._scan_all()
        return scan.start, scan.end, sum(scan.counts.values())

    def _scan_all(self) -> _Scan:
        """What an unindexed file holds, from one pass through it."""
        if self._scanned is None:
            scan = _Scan()
            for message in self._scan(None, None, None, scan.schemas, scan.channels, quiet=True):
                scan.counts[message.channel_id] = scan.counts.get(message.channel_id, 0) + 1
                if scan.start is None or message.log_time < scan.start:
                    scan.start = message.log_time
                if scan.end is None or message.log_time > scan.end:
                    scan.end = message.log_time
            self._scanned = scan
        return self._scanned

    def metadata(self) -> Iterator[Metadata]:
        """The file's metadata records (damaged ones skipped with a warning)."""
        if self.summary is not None:
            for index in self.summary.metadata_indexes:
                try:
                    record = next(self._records(index.offset))
                except (StopIteration, *READ_ERRORS) as error:
                    self._warn(
                        f"{self.path}: metadata record at byte {index.offset} is damaged "
                        f"({_describe(error)}); skipped"
                    )
                    continue
                if isinstance(record, Metadata):
                    yield record
            return
        position = len(MAGIC)
        records = self._records(position)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except READ_ERRORS:
                return  # the cut-off end: _scan says so when messages are read
            if isinstance(record, Metadata):
                yield record
            elif isinstance(record, DataEnd | Footer):
                return

    def messages(
        self, topics: set[str] | None, start_ns: int | None, end_ns: int | None
    ) -> Iterator[BagMessage]:
        if self.summary is None:
            self._warn(
                f"{self.path}: no index (the recording is still running or was cut off): "
                "reading it through in file order; 'bag recover' completes it"
            )
        schemas, channels = self.schemas_and_channels()
        wanted = self._wanted_channels(channels, topics)
        if not wanted:
            return
        if self.summary is None or not self.summary.chunk_indexes:
            # Unindexed, or written without chunks (rosbag2's "fastwrite"): in file order.
            scan_schemas: dict[int, Schema] = {}
            scan_channels: dict[int, Channel] = {}
            for message in self._scan(wanted, start_ns, end_ns, scan_schemas, scan_channels):
                yield self._message(message, scan_schemas, scan_channels)
            return
        yield from self._indexed_messages(wanted, start_ns, end_ns, schemas, channels)

    def _wanted_channels(self, channels: dict[int, Channel], topics: set[str] | None) -> set[int]:
        wanted = set()
        for channel_id, channel in channels.items():
            if topics is not None and channel.topic not in topics:
                continue
            if channel.message_encoding != MESSAGE_ENCODING:
                self._warn(
                    f"{self.path}: topic '{channel.topic}' is '{channel.message_encoding}', "
                    "not CDR; skipped"
                )
                continue
            wanted.add(channel_id)
        return wanted

    def _message(
        self, message: Message, schemas: dict[int, Schema], channels: dict[int, Channel]
    ) -> BagMessage:
        channel = channels[message.channel_id]
        schema = schemas.get(channel.schema_id)
        return BagMessage(
            topic=channel.topic,
            type_name=schema.name if schema is not None else "",
            log_time_ns=message.log_time,
            publish_time_ns=message.publish_time,
            data=message.data,
            sequence=message.sequence,
            file=self.path.name,
            definition=self._definition(schema),
        )

    def _definition(self, schema: Schema | None) -> str:
        if schema is None or schema.encoding != SCHEMA_ENCODING:
            return ""
        text = self._definitions.get(schema.id)
        if text is None:
            text = self._definitions[schema.id] = schema.data.decode("utf-8", "replace")
        return text

    def _indexed_messages(
        self,
        wanted: set[int],
        start_ns: int | None,
        end_ns: int | None,
        schemas: dict[int, Schema],
        channels: dict[int, Channel],
    ) -> Iterator[BagMessage]:
        assert self.summary is not None
        # A priority queue of chunks (keyed by their first log time) and of the messages of the
        # chunks opened so far: a chunk is decompressed only when its turn comes, so chunks that
        # overlap in time (other chunk groups) still come out in log-time order.
        queue: list[tuple[int, int, int, Any]] = []
        for chunk in self.summary.chunk_indexes:
            if start_ns is not None and chunk.message_end_time < start_ns:
                continue
            if end_ns is not None and chunk.message_start_time >= end_ns:
                continue
            if chunk.message_index_offsets and not wanted & chunk.message_index_offsets.keys():
                continue
            queue.append((chunk.message_start_time, chunk.chunk_start_offset, -1, chunk))
        heapq.heapify(queue)
        while queue:
            log_time, offset, index, item = heapq.heappop(queue)
            if index >= 0:
                yield self._message(item, schemas, channels)
                continue
            try:
                record = next(self._records(offset))
                if not isinstance(record, Chunk):
                    raise McapError(f"expected a chunk, found {type(record).__name__}")
                records = breakup_chunk(record, validate_crc=True)
            except (StopIteration, *READ_ERRORS) as error:
                self._warn(
                    f"{self.path}: chunk at byte {offset} is damaged ({_describe(error)}); "
                    "its messages are skipped"
                )
                continue
            for position, message in enumerate(records):
                if not isinstance(message, Message) or message.channel_id not in wanted:
                    continue
                if start_ns is not None and message.log_time < start_ns:
                    continue
                if end_ns is not None and message.log_time >= end_ns:
                    continue
                heapq.heappush(queue, (message.log_time, offset, position, message))

    def _scan(
        self,
        wanted: set[int] | None,
        start_ns: int | None,
        end_ns: int | None,
        schemas: dict[int, Schema],
        channels: dict[int, Channel],
        quiet: bool = False,
    ) -> Iterator[Message]:
        """Messages in file order, reading records from the start as far as they go."""
        records = self._records(len(MAGIC))
        good = len(MAGIC)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except READ_ERRORS as error:
                if not quiet and good < self.size:
                    self._warn(
                        f"{self.path}: unreadable from byte {good} on ({_describe(error)}); "
                        "the rest of the file is skipped"
                    )
                return
            if isinstance(record, DataEnd | Footer):
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except READ_ERRORS as error:
                    if not quiet:
                        self._warn(
                            f"{self.path}: chunk at byte {good} is damaged "
                            f"({_describe(error)}); its messages are skipped"
                        )
                    good = self._stream.tell()
                    continue
            else:
                inner = [record]
            good = self._stream.tell()
            for item in inner:
                if isinstance(item, Schema):
                    schemas[item.id] = item
                elif isinstance(item, Channel):
                    channels[item.id] = item
                elif isinstance(item, Message):
                    if item.channel_id not in channels:
                        continue
                    if wanted is not None and item.channel_id not in wanted:
                        continue
                    if start_ns is not None and item.log_time < start_ns:
                        continue
                    if end_ns is not None and item.log_time >= end_ns:
                        continue
                    yield item

    def records_in_file_order(self) -> Iterator[Any]:
        """Schema, channel, message and metadata records from the start, as far as readable.

        Damaged chunks and a cut-off end are reported through the warning callback; used by
        recovery, which rewrites what this yields.
        """
        records = self._records(len(MAGIC))
        good = len(MAGIC)
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except READ_ERRORS as error:
                if good < self.size:
                    self._warn(
                        f"{self.path}: bytes {good}-{self.size} unreadable "
                        f"({_describe(error)}); dropped"
                    )
                return
            if isinstance(record, DataEnd | Footer):
                return
            if isinstance(record, Chunk):
                try:
                    inner = breakup_chunk(record, validate_crc=True)
                except READ_ERRORS as error:
                    self._warn(
                        f"{self.path}: chunk at byte {good} is damaged ({_describe(error)}); "
                        "dropped"
                    )
                    good = self._stream.tell()
                    continue
                yield from inner
            elif isinstance(record, Schema | Channel | Message | Metadata):
                yield record
            good = self._stream.tell()

    def verify(self) -> bool:
        """Whether the file is complete: summary present and every chunk intact."""
        if self.summary is None:
            return False
        for chunk in self.summary.chunk_indexes:
            try:
                record = next(self._records(chunk.chunk_start_offset))
                if not isinstance(record, Chunk):
                    return False
                breakup_chunk(record, validate_crc=True)
            except (StopIteration, *READ_ERRORS):
                return False
        return True


def open_file(path: str | Path, on_warning: Warn | None = None) -> _McapSource:
    """Open one MCAP file of a bag (for recovery and tools; most code wants the functions below).

    Raises:
        BagError: Missing, empty, not MCAP, or not a ROS 2 bag.
    """
    return _McapSource(Path(path), warn_with(on_warning))


def read_messages(
    paths: str | Path | Iterable[str | Path],
    topics: Iterable[str] | None = None,
    *,
    start_ns: int | None = None,
    end_ns: int | None = None,
    on_warning: Warn | None = None,
) -> Iterator[BagMessage]:
    """Iterate over the messages of bags or files in log-time order.

    Args:
        paths: A bag directory, an ``.mcap`` file, or several.
        topics: Only these fully qualified topics (None: all).
        start_ns: Only messages logged at or after this time.
        end_ns: Only messages logged before this time.
        on_warning: Called with a message for each part that could not be read (default:
            a :class:`BagWarning`).

    Yields:
        The messages, as recorded.

    Raises:
        BagError: A path is missing, or a file is not a ROS 2 MCAP bag (before anything is
            yielded).
    """
    warn = warn_with(on_warning)
    wanted = None if topics is None else set(topics)
    files = _expand(paths, warn)
    # Open every file once up front, so that a bad one fails before anything is yielded. Then
    # merge the files lazily, opening each when its first message is due: split files follow
    # each other in time, so only one or two are open at once.
    ranks = itertools.count()
    queue: list[tuple[int, int, int, Any]] = []
    for rank, path in enumerate(files):
        with _McapSource(path, warn) as source:
            first = source.time_range()[0] if source.indexed else 0
        if first is not None:
            queue.append((first, rank, next(ranks), path))
    heapq.heapify(queue)
    iterators: dict[int, Iterator[BagMessage]] = {}
    while queue:
        _, rank, _, item = heapq.heappop(queue)
        if isinstance(item, Path):
            iterators[rank] = _file_messages(item, wanted, start_ns, end_ns, warn)
        else:
            yield item
        following = next(iterators[rank], None)
        if following is not None:
            heapq.heappush(queue, (following.log_time_ns, rank, next(ranks), following))


def _file_messages(
    path: Path, topics: set[str] | None, start_ns: int | None, end_ns: int | None, warn: Warn
) -> Iterator[BagMessage]:
    with _McapSource(path, warn) as source:
        yield from source.messages(topics, start_ns, end_ns)


def read_episodes(
    paths: str | Path | Iterable[str | Path], on_warning: Warn | None = None
) -> list[EpisodeInfo]:
    """The episodes recorded in bags or files, by start time (no message is read).

    Raises:
        BagError: A path is missing or not a ROS 2 MCAP bag.
    """
    warn = warn_with(on_warning)
    episodes = []
    for path in _expand(paths, warn):
        with _McapSource(path, warn) as source:
            episodes.extend(_episodes_of(source, warn))
    return sorted(episodes, key=lambda e: (e.start_ns, e.env_namespace, e.episode))


def _episodes_of(source: _McapSource, warn: Warn) -> list[EpisodeInfo]:
    episodes = []
    for record in source.metadata():
        if not is_record(record.name, EPISODE_RECORD):
            continue
        try:
            episodes.append(EpisodeInfo.from_record(record.metadata, source.path.name))
        except ValueError as error:
            warn(f"{source.path}: bad episode record ({error}); skipped")
    return episodes


def read_manifest(
    paths: str | Path | Iterable[str | Path], on_warning: Warn | None = None
) -> dict[str, Any] | None:
    """The run manifest stored in the first file that has one (None: no file has one).

    Raises:
        BagError: A path is missing or not a ROS 2 MCAP bag.
    """
    warn = warn_with(on_warning)
    for path in _expand(paths, warn):
        with _McapSource(path, warn) as source:
            manifest = _manifest_of(source, warn)
        if manifest is not None:
            return manifest
    return None


def _manifest_of(source: _McapSource, warn: Warn) -> dict[str, Any] | None:
    """The file's manifest: the last stored, which a learner that published it again wrote."""
    manifest = None
    for record in source.metadata():
        if is_record(record.name, MANIFEST_RECORD):
            try:
                manifest = manifest_from_record(record.metadata)
            except ValueError as error:
                warn(f"{source.path}: {error}")
    return manifest


def bag_info(path: str | Path | Iterable[str | Path], on_warning: Warn | None = None) -> BagInfo:
    """Files, topics with counts and types, episodes and manifest of a bag.

    Indexed files are summarised from their index; a file without one is read through (with a
    warning).

    Raises:
        BagError: The path is missing or a file is not a ROS 2 MCAP bag.
    """
    warn = warn_with(on_warning)
    files: list[FileInfo] = []
    topics: dict[str, TopicInfo] = {}
    episodes: list[EpisodeInfo] = []
    manifest = None
    paths = _expand(path, warn)
    for file in paths:
        with _McapSource(file, warn) as source:
            if not source.indexed:
                warn(
                    f"{file}: no index (the recording is still running or was cut off); "
                    "'bag recover' completes it"
                )
            start, end, count = source.time_range()
            files.append(FileInfo(file, source.size, count, start, end, source.indexed))
            for topic in source.topics():
                known = topics.get(topic.name)
                if known is None:
                    topics[topic.name] = topic
                else:
                    total = known.message_count + topic.message_count
                    topics[topic.name] = TopicInfo(
                        known.name, known.type_name, total, known.qos, known.type_hash
                    )
            episodes.extend(_episodes_of(source, warn))
            if manifest is None:
                manifest = _manifest_of(source, warn)
    single = Path(path) if isinstance(path, str | Path) else paths[0] if paths else Path()
    return BagInfo(
        path=single,
        files=files,
        topics=sorted(topics.values(), key=lambda t: t.name),
        episodes=sorted(episodes, key=lambda e: (e.start_ns, e.env_namespace, e.episode)),
        manifest=manifest,
    )
