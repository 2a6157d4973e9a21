"""Recovery: make every file of a bag complete and indexed again, and ``metadata.yaml`` current.

A recorder killed mid-run leaves its last file without summary and footer, possibly ending in
half a record, and ``metadata.yaml`` with the counts of when that file was opened. Recovery
rewrites each file that is incomplete or has a damaged chunk from what can still be read (every
intact record, in file order, regrouped into chunks the way the writer does), replaces it
atomically, and writes ``metadata.yaml`` from the files. Episodes that were still open when the
recording stopped get a ``grasp_episode`` record from their start event, marked incomplete.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema

from grasp_bag.storage.common import (
    EPISODE_RECORD,
    MANIFEST_RECORD,
    METADATA_FILE,
    PHASES,
    ROSBAG2_RECORD,
    BagError,
    EpisodeInfo,
    Warn,
    is_record,
    manifest_from_record,
    warn_with,
)
from grasp_bag.storage.definitions import deserialize, qos_from_yaml
from grasp_bag.storage.metadata import (
    FileStats,
    TopicSpec,
    bag_metadata,
    dump_yaml,
    write_metadata_file,
)
from grasp_bag.storage.reader import bag_files, open_file
from grasp_bag.storage.writer import McapFile, default_group

EVENT_TYPE = "grasp_msgs/msg/EpisodeEvent"
_EVENT_START = 0
_EVENT_END = 1


@dataclass(frozen=True)
class RecoveredFile:
    """What recovery did to one file.

    Attributes:
        path: The file.
        rewritten: False when the file was already complete and intact.
        message_count: Messages in the file afterwards.
        size_before: Bytes before recovery.
        size_after: Bytes after.
        episodes_added: Episode records reconstructed from start events.
    """

    path: Path
    rewritten: bool
    message_count: int
    size_before: int
    size_after: int
    episodes_added: int = 0


def recover(path: str | Path, on_warning: Warn | None = None) -> list[RecoveredFile]:
    """Rewrite the incomplete or damaged files of a bag (or one file) into complete ones.

    Args:
        path: A bag directory or one of its ``.mcap`` files.
        on_warning: Called with a message for each part that had to be dropped (default: a
            :class:`BagWarning`).

    Returns:
        One entry per file looked at.

    Raises:
        BagError: The path is missing, or a file is not an MCAP ROS 2 bag at all (nothing to
            recover from).
    """
    warn = warn_with(on_warning)
    path = Path(path)
    files = bag_files(path, warn)
    results = []
    for file in files:
        with open_file(file, warn) as source:
            intact = source.verify()
            count = source.time_range()[2] if intact else 0
        size = file.stat().st_size
        if intact:
            results.append(RecoveredFile(file, False, count, size, size))
        else:
            results.append(_rewrite(file, warn))
    directory = path if path.is_dir() else path.parent
    if path.is_dir() or (directory / METADATA_FILE).exists():
        rebuild_metadata(directory, warn)
    return results


def rebuild_metadata(directory: Path, on_warning: Warn | None = None) -> None:
    """Write ``metadata.yaml`` of a bag directory from its (indexed) files."""
    warn = warn_with(on_warning)
    stats: list[FileStats] = []
    topics: dict[str, TopicSpec] = {}
    manifest = None
    for file in bag_files(directory, warn):
        with open_file(file, warn) as source:
            start, end, count = source.time_range()
            file_topics = source.topics()
            if manifest is None:
                for record in source.metadata():
                    if is_record(record.name, MANIFEST_RECORD):  # the file's last, as read
                        try:
                            manifest = manifest_from_record(record.metadata)
                        except ValueError as error:
                            warn(f"{file}: {error}")
        stats.append(
            FileStats(file.name, count, start, end, {t.name: t.message_count for t in file_topics})
        )
        for topic in file_topics:
            topics.setdefault(
                topic.name, TopicSpec(topic.name, topic.type_name, "", topic.qos, topic.type_hash)
            )
    write_metadata_file(directory, bag_metadata(stats, list(topics.values()), manifest))


def _topic_spec(channel: Channel, schema: Schema) -> TopicSpec:
    return TopicSpec(
        name=channel.topic,
        type_name=schema.name,
        definition=schema.data.decode("utf-8", errors="replace"),
        qos=tuple(qos_from_yaml(channel.metadata.get("offered_qos_profiles", ""))),
        type_hash=channel.metadata.get("topic_type_hash", ""),
        group=default_group(channel.topic, schema.name),
        schema_encoding=schema.encoding,
    )


class _EpisodeRebuilder:
    """Collects start and end events and episode records, to add the records a stop left out."""

    def __init__(self) -> None:
        self._starts: dict[tuple[str, int], tuple[int, object]] = {}
        self._ends: dict[tuple[str, int], tuple[int, object]] = {}
        self._recorded: set[tuple[str, int]] = set()
        self._last_time: dict[str, int] = {}
        self._observations: dict[str, list[int]] = {}
        self._decodable = True

    def message(self, topic: str, type_name: str, log_time: int, data: bytes) -> None:
        self._last_time[topic] = max(self._last_time.get(topic, 0), log_time)
        if topic.rsplit("/", 1)[-1] == "observation":
            self._observations.setdefault(topic, []).append(log_time)
        if type_name != EVENT_TYPE or not self._decodable:
            return
        try:
            event = deserialize(type_name, data)
        except BagError:
            self._decodable = False  # grasp_msgs not installed: keep the records as they are
            return
        key = (event.env_namespace.strip("/"), int(event.episode))
        if event.event == _EVENT_START:
            self._starts[key] = (log_time, event)
        elif event.event == _EVENT_END:
            self._ends[key] = (log_time, event)

    def record(self, data: dict[str, str]) -> None:
        try:
            episode = EpisodeInfo.from_record(data)
        except ValueError:
            return
        self._recorded.add((episode.env_namespace, episode.episode))

    def missing(self) -> list[EpisodeInfo]:
        starts = sorted(self._starts.items(), key=lambda item: item[1][0])
        episodes = []
        for key, (start, event) in starts:
            if key in self._recorded:
                continue
            namespace = key[0]
            prefix = f"/{namespace}/" if namespace else "/"
            later = [t for k, (t, _) in starts if k[0] == namespace and t > start]
            bound = min(later) - 1 if later else None
            ended = self._ends.get(key)
            if ended is not None:
                end, end_event = ended
            else:
                end_event = None
                times = [t for topic, t in self._last_time.items() if topic.startswith(prefix)]
                last = max(times, default=start)
                end = max(start, last if bound is None else min(last, bound))
            steps = sum(
                start <= t <= end
                for topic, times in self._observations.items()
                if topic.startswith(prefix)
                for t in times
            )
            episodes.append(
                EpisodeInfo(
                    env_namespace=namespace,
                    episode=key[1],
                    phase=PHASES.get(int(event.phase), str(event.phase)),
                    task=event.task,
                    seed=int(event.seed),
                    start_ns=start,
                    end_ns=end,
                    steps=int(end_event.steps) if end_event is not None else steps,
                    episode_return=float(end_event.episode_return) if end_event else 0.0,
                    is_success=bool(end_event.is_success) if end_event else False,
                    complete=end_event is not None,
                )
            )
        return episodes


def _rewrite(file: Path, warn: Warn) -> RecoveredFile:
    size_before = file.stat().st_size
    temporary = file.with_name(f".{file.name}.recovering")
    temporary.unlink(missing_ok=True)
    out = McapFile(temporary)
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    specs: dict[int, TopicSpec] = {}
    unknown_channels: set[int] = set()
    episodes = _EpisodeRebuilder()
    manifest = None
    try:
        with open_file(file, warn) as source:
            for record in source.records_in_file_order():
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    spec = specs.get(record.channel_id)
                    if spec is None:
                        channel = channels.get(record.channel_id)
                        schema = schemas.get(channel.schema_id) if channel is not None else None
                        if schema is None:
                            unknown_channels.add(record.channel_id)
                            continue
                        spec = specs[record.channel_id] = _topic_spec(channel, schema)
                    out.write(
                        spec, record.log_time, record.publish_time, record.sequence, record.data
                    )
                    episodes.message(spec.name, spec.type_name, record.log_time, record.data)
                elif isinstance(record, Metadata) and record.name != ROSBAG2_RECORD:
                    # Renumbered as they are copied: a bag of before the numbering comes out
                    # with a name of its own for every record too.
                    if is_record(record.name, EPISODE_RECORD):
                        out.add_episode(record.metadata)
                        episodes.record(record.metadata)
                    elif is_record(record.name, MANIFEST_RECORD):
                        out.add_manifest(record.metadata)
                        try:
                            manifest = manifest_from_record(record.metadata)
                        except ValueError:
                            pass
                    else:
                        out.add_metadata(record.name, record.metadata)
        if unknown_channels:
            warn(f"{file}: messages of channels {sorted(unknown_channels)} without schema dropped")
        added = episodes.missing()
        for episode in added:
            out.add_episode(episode.to_record())
        out.flush()
        metadata = bag_metadata([out.stats], list(specs.values()), manifest)
        out.close(dump_yaml(metadata))
    except BaseException:
        out.abandon()
        temporary.unlink(missing_ok=True)
        raise
    os.replace(temporary, file)
    return RecoveredFile(
        file, True, out.stats.message_count, size_before, file.stat().st_size, len(added)
    )
