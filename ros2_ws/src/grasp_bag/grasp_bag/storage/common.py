"""What the writer, the reader and recovery share: errors, warnings, names, episode records."""

from __future__ import annotations

import json
import sys
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# MCAP profile, schema and message encodings of rosbag2's MCAP storage plugin.
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
STORAGE_IDENTIFIER = "mcap"
ROS_DISTRO = "jazzy"
# rosbag2 metadata version of Jazzy (QoS profiles as YAML lists with policy names).
METADATA_VERSION = 9
METADATA_FILE = "metadata.yaml"
# Names of the MCAP metadata records: rosbag2's own, and ours. Every record of a file has a name
# of its own (the MCAP specification's linters warn about repeated names): episode records are
# numbered, ``grasp_episode/0`` on, and a manifest stored again in the same file is
# ``grasp_manifest/1`` on. Bags written before this numbering repeat the plain names; readers
# take both.
ROSBAG2_RECORD = "rosbag2"
MANIFEST_RECORD = "grasp_manifest"
EPISODE_RECORD = "grasp_episode"


def numbered_record(name: str, index: int) -> str:
    """The name of the ``index``-th record of kind ``name`` in a file (the manifest's first is
    its plain name, as rosbag2's custom_data key is).
    """
    if name == MANIFEST_RECORD and index == 0:
        return name
    return f"{name}/{index}"


def is_record(record_name: str, name: str) -> bool:
    """Whether a metadata record called ``record_name`` is one of kind ``name``."""
    return record_name == name or record_name.startswith(name + "/")


# The key of rosbag2's custom_data that holds the run manifest too.
MANIFEST_CUSTOM_DATA = "grasp_manifest"

PHASES = {0: "train", 1: "eval"}

Warn = Callable[[str], None]


class BagError(Exception):
    """A bag cannot be read or written; the message names the file and the problem."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem


class BagWarning(UserWarning):
    """Part of a bag could not be read; what could be read is still returned."""


def print_warning(message: str) -> None:
    """How the command-line tools report a warning: one line on stderr."""
    print(f"bag: warning: {message}", file=sys.stderr)


def warn_with(on_warning: Warn | None) -> Warn:
    """The warning callback to use: the caller's, or a :class:`BagWarning`."""
    if on_warning is not None:
        return on_warning
    return lambda message: warnings.warn(message, BagWarning, stacklevel=3)


@dataclass(frozen=True)
class EpisodeInfo:
    """One recorded episode of one environment, as stored in a ``grasp_episode`` record.

    Attributes:
        env_namespace: Namespace of the environment, without leading slash ("" = the learner's).
        episode: The learner's episode counter of that environment.
        phase: "train" or "eval".
        task: Task name.
        seed: Seed of the episode's reset, -1 when unseeded.
        start_ns: Log time of the episode's start event.
        end_ns: Log time of the last message of the episode.
        steps: Control steps run.
        episode_return: Sum of the rewards.
        is_success: Success at the last step.
        complete: Whether the episode's end was recorded (False: cut off by a stop or a crash).
        file: Name of the bag file that holds the record ("" before it is written).
    """

    env_namespace: str
    episode: int
    phase: str
    task: str
    seed: int
    start_ns: int
    end_ns: int
    steps: int = 0
    episode_return: float = 0.0
    is_success: bool = False
    complete: bool = True
    file: str = ""

    def to_record(self) -> dict[str, str]:
        """The record's key-value strings (MCAP metadata holds strings only)."""
        return {
            "env_namespace": self.env_namespace,
            "episode": str(self.episode),
            "phase": self.phase,
            "task": self.task,
            "seed": str(self.seed),
            "start_time_ns": str(self.start_ns),
            "end_time_ns": str(self.end_ns),
            "steps": str(self.steps),
            "episode_return": repr(float(self.episode_return)),
            "is_success": "true" if self.is_success else "false",
            "complete": "true" if self.complete else "false",
        }

    @classmethod
    def from_record(cls, record: Mapping[str, str], file: str = "") -> EpisodeInfo:
        """Parse a record written by :meth:`to_record`.

        Raises:
            ValueError: A key is missing or a value malformed.
        """
        try:
            return cls(
                env_namespace=record["env_namespace"],
                episode=int(record["episode"]),
                phase=record["phase"],
                task=record["task"],
                seed=int(record["seed"]),
                start_ns=int(record["start_time_ns"]),
                end_ns=int(record["end_time_ns"]),
                steps=int(record["steps"]),
                episode_return=float(record["episode_return"]),
                is_success=record["is_success"] == "true",
                complete=record["complete"] == "true",
                file=file,
            )
        except KeyError as error:
            raise ValueError(f"episode record without {error}") from None

    def contains(self, log_time_ns: int) -> bool:
        """Whether a message logged at ``log_time_ns`` lies within the episode."""
        return self.start_ns <= log_time_ns <= self.end_ns


def manifest_record(manifest: Mapping[str, Any]) -> dict[str, str]:
    """A ``grasp_manifest`` record: the whole manifest as JSON plus its top-level scalars."""
    record = {"json": json.dumps(manifest, sort_keys=True)}
    for key, value in manifest.items():
        if isinstance(value, str | int | float | bool) or value is None:
            record[key] = "" if value is None else str(value)
    return record


def manifest_from_record(record: Mapping[str, str]) -> dict[str, Any]:
    """The manifest stored by :func:`manifest_record`.

    Raises:
        ValueError: The record holds no valid JSON.
    """
    try:
        manifest = json.loads(record["json"])
    except (KeyError, json.JSONDecodeError) as error:
        raise ValueError(f"manifest record without valid JSON ({error})") from None
    if not isinstance(manifest, dict):
        raise ValueError("manifest record is not a JSON object")
    return manifest
