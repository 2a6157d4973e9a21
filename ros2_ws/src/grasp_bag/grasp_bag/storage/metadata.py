"""rosbag2's bag metadata: ``metadata.yaml`` and the ``serialized_metadata`` of each file."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from grasp_bag.storage.common import (
    MANIFEST_CUSTOM_DATA,
    MESSAGE_ENCODING,
    METADATA_FILE,
    METADATA_VERSION,
    ROS_DISTRO,
    SCHEMA_ENCODING,
    STORAGE_IDENTIFIER,
    BagError,
)
from grasp_bag.storage.definitions import QosDict, qos_yaml


@dataclass(frozen=True)
class TopicSpec:
    """A recorded topic: what its channel in every file says.

    Attributes:
        name: Fully qualified topic name.
        type_name: ``pkg/msg/Type``.
        definition: The schema: full definition text, dependencies included.
        qos: Offered QoS profiles, rosbag2 dicts (empty: unknown).
        type_hash: ``RIHS01_...`` type hash, "" when unknown.
        group: Chunk group: topics of one group share chunks, other groups never do.
        schema_encoding: Encoding of ``definition`` (``ros2msg``; ``ros2idl`` in foreign bags).
    """

    name: str
    type_name: str
    definition: str
    qos: tuple[QosDict, ...] = ()
    type_hash: str = ""
    group: str = "state"
    schema_encoding: str = SCHEMA_ENCODING

    def channel_metadata(self) -> dict[str, str]:
        """The MCAP channel metadata rosbag2 writes."""
        return {
            "offered_qos_profiles": qos_yaml(self.qos),
            "topic_type_hash": self.type_hash,
        }


@dataclass
class FileStats:
    """Counts of one bag file, for the metadata."""

    path: str
    message_count: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topic_counts: dict[str, int] = field(default_factory=dict)

    def count(self, topic: str, log_time_ns: int) -> None:
        self.message_count += 1
        self.topic_counts[topic] = self.topic_counts.get(topic, 0) + 1
        if self.start_ns is None or log_time_ns < self.start_ns:
            self.start_ns = log_time_ns
        if self.end_ns is None or log_time_ns > self.end_ns:
            self.end_ns = log_time_ns


def bag_metadata(
    files: Sequence[FileStats],
    topics: Sequence[TopicSpec],
    manifest: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping of rosbag2 (metadata version 9)."""
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    counts: dict[str, int] = {}
    for stats in files:
        for topic, n in stats.topic_counts.items():
            counts[topic] = counts.get(topic, 0) + n
    custom = {MANIFEST_CUSTOM_DATA: json.dumps(manifest, sort_keys=True)} if manifest else {}
    return {
        "version": METADATA_VERSION,
        "storage_identifier": STORAGE_IDENTIFIER,
        "duration": {"nanoseconds": (max(ends) - start) if ends else 0},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": topic.name,
                    "type": topic.type_name,
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": [dict(q) for q in topic.qos],
                    "type_description_hash": topic.type_hash,
                },
                "message_count": counts.get(topic.name, 0),
            }
            for topic in topics
        ],
        # Chunks are compressed inside the MCAP files, as with rosbag2's zstd storage presets.
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                "duration": {"nanoseconds": (f.end_ns or 0) - (f.start_ns or 0)},
                "message_count": f.message_count,
            }
            for f in files
        ],
        "custom_data": custom,
        "ros_distro": ROS_DISTRO,
    }


def dump_yaml(data: Any) -> str:
    return yaml.safe_dump(data, sort_keys=False, default_flow_style=False)


def write_metadata_file(directory: Path, metadata: Mapping[str, Any]) -> None:
    """Write ``metadata.yaml`` atomically: a reader never sees half a file."""
    path = directory / METADATA_FILE
    temporary = path.with_name(f".{METADATA_FILE}.tmp")
    temporary.write_text(dump_yaml({"rosbag2_bagfile_information": dict(metadata)}))
    os.replace(temporary, path)


def read_metadata_file(directory: Path) -> dict[str, Any] | None:
    """The ``rosbag2_bagfile_information`` of a bag directory, or None if it has none.

    Raises:
        BagError: The file exists but is not rosbag2 metadata.
    """
    path = directory / METADATA_FILE
    if not path.exists():
        return None
    try:
        # libyaml's loader when PyYAML has it: the pure-Python one takes a noticeable fraction
        # of a second for a bag with many topics and episodes.
        document = yaml.load(path.read_text(), Loader=getattr(yaml, "CSafeLoader", yaml.SafeLoader))
        info = document["rosbag2_bagfile_information"]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, TypeError, KeyError) as error:
        raise BagError(path, f"not rosbag2 metadata ({type(error).__name__}: {error})") from None
    if not isinstance(info, dict):
        raise BagError(path, "not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    return info
