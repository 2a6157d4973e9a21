"""Writing bags: a directory with rosbag2's ``metadata.yaml`` and ``<name>_<i>.mcap`` files.

Every file is what rosbag2's MCAP storage plugin writes: profile ``ros2``, ``ros2msg`` schemas
with the full definition text, ``cdr`` messages, channel metadata ``offered_qos_profiles`` and
``topic_type_hash``, and a ``rosbag2`` metadata record with ``serialized_metadata``. On top of
that, each file carries the run's manifest (``grasp_manifest``) and one ``grasp_episode`` record
per episode that ended in it.

Chunks are zstd-compressed, and each chunk holds the topics of one *group* only: images each in
a group of their own, everything else together. Reading a low-rate topic then never decompresses
image data. Chunks of different groups overlap in time, which MCAP allows; indexed readers merge
them in log-time order.

Crash safety: buffered messages are written out as chunks at least every ``flush_period_s`` (and
whenever a group has ``chunk_bytes`` pending), so a killed process loses at most that much. The
file then lacks its summary and footer; :func:`grasp_bag.storage.recover` completes it.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import CompressionType, IndexType, Writer
from rclpy.qos import QoSProfile

from grasp_bag.storage.common import (
    EPISODE_RECORD,
    MANIFEST_RECORD,
    MESSAGE_ENCODING,
    PROFILE,
    ROSBAG2_RECORD,
    BagError,
    EpisodeInfo,
    manifest_record,
    numbered_record,
)
from grasp_bag.storage.definitions import message_definition, qos_list, type_hash
from grasp_bag.storage.metadata import (
    FileStats,
    TopicSpec,
    bag_metadata,
    dump_yaml,
    write_metadata_file,
)

LIBRARY = "grasp_bag"
# Types whose messages are large: each topic of these gets chunks of its own.
LARGE_TYPES = frozenset(
    {"sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage", "sensor_msgs/msg/PointCloud2"}
)
DEFAULT_GROUP = "state"


def default_group(topic: str, type_name: str) -> str:
    """Chunk group of a topic: its own for large types, the shared one for everything else."""
    return f"topic:{topic}" if type_name in LARGE_TYPES else DEFAULT_GROUP


class McapFile:
    """One MCAP file in rosbag2's layout, written chunk group by chunk group.

    Messages are buffered per group; :meth:`flush` (or a group reaching ``chunk_bytes``) hands one
    group's messages to the mcap writer at a time and finishes the chunk, so no chunk mixes
    groups. Schema and channel records are registered with the first message that uses them.

    Args:
        path: File to create (must not exist).
        chunk_bytes: Buffered bytes of one group that trigger writing its chunk.
    """

    def __init__(self, path: Path, chunk_bytes: int = 1 << 20) -> None:
        self.path = path
        self.stats = FileStats(path.name)
        self.episodes = 0
        self.manifests = 0
        try:
            # Closed by close() or abandon(): the file outlives any one call.
            self._stream: BinaryIO = open(path, "xb")
        except OSError as error:
            raise BagError(path, f"cannot create ({error.strerror})") from None
        self._chunk_bytes = chunk_bytes
        self._mcap = Writer(
            self._stream,
            chunk_size=chunk_bytes,
            compression=CompressionType.ZSTD,
            # Every index but the attachments': the files have none, and an empty group's summary
            # offset is an error to the MCAP specification's checkers.
            index_types=IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._mcap.start(profile=PROFILE, library=LIBRARY)
        self._schemas: dict[tuple[str, str, str], int] = {}
        self._channels: dict[str, int] = {}
        self._pending: dict[str, list[tuple[TopicSpec, int, int, int, bytes]]] = {}
        self._pending_bytes: dict[str, int] = {}
        self._closed = False

    @property
    def size(self) -> int:
        """Bytes written to the file so far (buffered messages not included)."""
        return self._stream.tell()

    @property
    def pending(self) -> bool:
        return any(self._pending.values())

    def write(
        self, topic: TopicSpec, log_time_ns: int, publish_time_ns: int, sequence: int, data: bytes
    ) -> bool:
        """Buffer one message; return whether a chunk was written."""
        group = topic.group
        queue = self._pending.get(group)
        if queue is None:
            queue = self._pending[group] = []
            self._pending_bytes[group] = 0
        queue.append((topic, log_time_ns, publish_time_ns, sequence & 0xFFFFFFFF, data))
        self._pending_bytes[group] += len(data) + 32
        if self._pending_bytes[group] >= self._chunk_bytes:
            self._write_group(group)
            self._stream.flush()
            return True
        return False

    def flush(self) -> None:
        """Write every buffered group as chunks and hand the bytes to the operating system."""
        groups = [g for g, queue in self._pending.items() if queue]
        # Oldest first, so that the file is nearly in log-time order even when read linearly.
        for group in sorted(groups, key=lambda g: self._pending[g][0][1]):
            self._write_group(group)
        self._stream.flush()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._mcap.add_metadata(name, dict(data))
        self._stream.flush()

    def add_episode(self, record: Mapping[str, str]) -> None:
        """Store an episode record, under a name no other record of the file has."""
        self.add_metadata(numbered_record(EPISODE_RECORD, self.episodes), record)
        self.episodes += 1

    def add_manifest(self, record: Mapping[str, str]) -> None:
        """Store the run manifest (again: under a name of its own; readers take the last)."""
        self.add_metadata(numbered_record(MANIFEST_RECORD, self.manifests), record)
        self.manifests += 1

    def close(self, serialized_metadata: str) -> None:
        """Write what is buffered, the ``rosbag2`` record, the summary and the footer."""
        if self._closed:
            return
        self.flush()
        self._mcap.add_metadata(ROSBAG2_RECORD, {"serialized_metadata": serialized_metadata})
        self._mcap.finish()
        self._stream.close()
        self._closed = True

    def abandon(self) -> None:
        """Close the file as it is, without summary (what a crash leaves)."""
        if not self._closed:
            self._stream.close()
            self._closed = True

    def _channel(self, topic: TopicSpec) -> int:
        channel = self._channels.get(topic.name)
        if channel is None:
            key = (topic.type_name, topic.schema_encoding, topic.definition)
            schema = self._schemas.get(key)
            if schema is None:
                schema = self._mcap.register_schema(
                    name=topic.type_name,
                    encoding=topic.schema_encoding,
                    data=topic.definition.encode(),
                )
                self._schemas[key] = schema
            channel = self._mcap.register_channel(
                topic=topic.name,
                message_encoding=MESSAGE_ENCODING,
                schema_id=schema,
                metadata=topic.channel_metadata(),
            )
            self._channels[topic.name] = channel
        return channel

    def _write_group(self, group: str) -> None:
        queue = self._pending[group]
        if not queue:
            return
        add = self._mcap.add_message
        count = self.stats.count
        for topic, log_time, publish_time, sequence, data in queue:
            add(
                channel_id=self._channel(topic),
                log_time=log_time,
                data=data,
                publish_time=publish_time,
                sequence=sequence,
            )
            count(topic.name, log_time)
        # The mcap writer's chunk now holds this group's messages only: finish it here.
        # Writer.flush() (public API of the pinned mcap 1.6.0) finishes the chunk in progress
        # and flushes the stream; the chunk-layout and crash tests check that it still does.
        self._mcap.flush()
        self._pending[group] = []
        self._pending_bytes[group] = 0


class BagWriter:
    """Writes a bag directory that ``ros2 bag`` (Jazzy), Foxglove and rosbags read.

    Topics are declared with :meth:`add_topic`, then messages written as serialised CDR bytes
    with their receive (log) and publish times. Files are split when one reaches
    ``max_file_bytes`` or holds ``max_episodes_per_file`` episode records (0: no limit).

    Args:
        directory: The bag directory to create; it must not exist or be empty.
        manifest: The run's manifest, stored in every file (can also come later, see
            :meth:`set_manifest`).
        max_file_bytes: Start a new file when the current one reaches this size.
        max_episodes_per_file: Start a new file after this many episodes.
        chunk_bytes: Buffered bytes of one chunk group that trigger writing its chunk.
        flush_period_s: Write buffered messages at least this often (what a crash may lose).

    Raises:
        BagError: The directory cannot be created or is not empty.
    """

    def __init__(
        self,
        directory: str | Path,
        *,
        manifest: Mapping[str, Any] | None = None,
        max_file_bytes: int = 0,
        max_episodes_per_file: int = 0,
        chunk_bytes: int = 1 << 20,
        flush_period_s: float = 0.5,
    ) -> None:
        self.directory = Path(directory)
        if self.directory.exists() and not self.directory.is_dir():
            raise BagError(self.directory, "exists and is not a directory")
        if self.directory.exists() and any(self.directory.iterdir()):
            raise BagError(self.directory, "already exists and is not empty")
        try:
            self.directory.mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise BagError(self.directory, f"cannot create ({error.strerror})") from None
        self.max_file_bytes = int(max_file_bytes)
        self.max_episodes_per_file = int(max_episodes_per_file)
        self._chunk_bytes = int(chunk_bytes)
        self._flush_period = float(flush_period_s)
        self._manifest: dict[str, Any] | None = dict(manifest) if manifest else None
        self._topics: dict[str, TopicSpec] = {}
        self._closed_files: list[FileStats] = []
        self._episodes: list[EpisodeInfo] = []
        self._file: McapFile | None = None
        self._split_due = False
        self._last_flush = time.monotonic()
        self._open_next_file()

    # -- declaring ------------------------------------------------------------------------------

    def add_topic(
        self,
        name: str,
        type_name: str,
        *,
        qos: QoSProfile | Sequence[Mapping[str, Any]] | None = None,
        group: str | None = None,
    ) -> TopicSpec:
        """Declare a topic (once); its definition comes from the installed ``.msg`` files.

        Args:
            name: Fully qualified topic name, e.g. ``/env0/observation``.
            type_name: ``pkg/msg/Type``.
            qos: The publishers' offered QoS (a profile or rosbag2 QoS dicts; None: unknown).
            group: Chunk group; default: own group for images, else the shared one.

        Raises:
            BagError: The topic is already declared with another type, or the type's
                definition cannot be found.
        """
        existing = self._topics.get(name)
        if existing is not None:
            if existing.type_name != type_name:
                raise BagError(
                    self.directory, f"topic '{name}' already has type '{existing.type_name}'"
                )
            return existing
        spec = TopicSpec(
            name=name,
            type_name=type_name,
            definition=message_definition(type_name),
            qos=tuple(qos_list(qos)),
            type_hash=type_hash(type_name),
            group=group or default_group(name, type_name),
        )
        self._topics[name] = spec
        return spec

    @property
    def topics(self) -> dict[str, TopicSpec]:
        return dict(self._topics)

    # -- writing --------------------------------------------------------------------------------

    def write(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        sequence: int = 0,
    ) -> None:
        """Write one serialised message of a declared topic.

        Args:
            topic: Name given to :meth:`add_topic`.
            data: CDR bytes, as received (``raw=True`` subscription) or from
                ``rclpy.serialization.serialize_message``.
            log_time_ns: Receive time, nanoseconds since the epoch.
            publish_time_ns: The publisher's source timestamp (default: the log time).
            sequence: The publisher's sequence number, if known.

        Raises:
            BagError: The topic was not declared, or the bag is closed.
        """
        spec = self._topics.get(topic)
        if spec is None:
            raise BagError(self.directory, f"topic '{topic}' was not declared (add_topic)")
        file = self._current()
        publish_time = log_time_ns if publish_time_ns is None else publish_time_ns
        wrote_chunk = file.write(spec, log_time_ns, publish_time, sequence, data)
        if wrote_chunk and self.max_file_bytes and file.size >= self.max_file_bytes:
            self._split_due = True
        self.flush_if_due()

    def add_episode(self, episode: EpisodeInfo) -> EpisodeInfo:
        """Store an episode's record in the current file; return it with its file set."""
        file = self._current()
        stored = dataclasses.replace(episode, file=file.path.name)
        file.add_episode(stored.to_record())
        self._episodes.append(stored)
        if self.max_episodes_per_file and file.episodes >= self.max_episodes_per_file:
            self._split_due = True
        return stored

    def set_manifest(self, manifest: Mapping[str, Any]) -> None:
        """Store the run's manifest in the current file and every later one."""
        self._manifest = dict(manifest)
        self._current().add_manifest(manifest_record(self._manifest))

    @property
    def manifest(self) -> dict[str, Any] | None:
        return None if self._manifest is None else dict(self._manifest)

    @property
    def episodes(self) -> list[EpisodeInfo]:
        return list(self._episodes)

    def flush(self) -> None:
        """Write everything buffered; after this a crash loses nothing written so far."""
        if self._file is not None:
            self._file.flush()
            if self.max_file_bytes and self._file.size >= self.max_file_bytes:
                self._split_due = True
        self._last_flush = time.monotonic()

    def flush_if_due(self) -> None:
        """Flush when ``flush_period_s`` has passed since the last flush (call it when idle)."""
        if time.monotonic() - self._last_flush >= self._flush_period:
            self.flush()

    def close(self) -> None:
        """Finish the current file and write ``metadata.yaml``. Safe to call twice."""
        if self._file is not None:
            self._close_file()
        write_metadata_file(self.directory, self._metadata())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- what was written -----------------------------------------------------------------------

    @property
    def files(self) -> list[Path]:
        names = [f.path for f in self._closed_files]
        if self._file is not None:
            names.append(self._file.path.name)
        return [self.directory / name for name in names]

    @property
    def message_count(self) -> int:
        current = self._file.stats.message_count if self._file is not None else 0
        return current + sum(f.message_count for f in self._closed_files)

    # -- files ----------------------------------------------------------------------------------

    def _current(self) -> McapFile:
        if self._file is None:
            raise BagError(self.directory, "the bag is closed")
        if self._split_due:
            self._split_due = False
            if self._file.stats.message_count or self._file.episodes:
                self._close_file()
                self._open_next_file()
        return self._file

    def _open_next_file(self) -> None:
        index = len(self._closed_files)
        path = self.directory / f"{self.directory.name}_{index}.mcap"
        self._file = McapFile(path, self._chunk_bytes)
        if self._manifest is not None:
            self._file.add_manifest(manifest_record(self._manifest))
        write_metadata_file(self.directory, self._metadata())

    def _close_file(self) -> None:
        file = self._file
        assert file is not None
        file.flush()
        stats = [*self._closed_files, file.stats]
        file.close(dump_yaml(bag_metadata(stats, list(self._topics.values()), self._manifest)))
        self._closed_files.append(file.stats)
        self._file = None
        write_metadata_file(self.directory, self._metadata())

    def _metadata(self) -> dict[str, Any]:
        stats = list(self._closed_files)
        if self._file is not None:
            stats.append(self._file.stats)
        return bag_metadata(stats, list(self._topics.values()), self._manifest)
