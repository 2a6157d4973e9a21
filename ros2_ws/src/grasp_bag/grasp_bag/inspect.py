"""Inspect: a bag's episodes as a table, and one episode's camera frames as a PNG strip.

    bag inspect PATH [--env NS] [--episode N] [--png strip.png] [--every 4] [--topic TOPIC]

The table comes from the episode records alone (no message is read): environment, episode
counter, phase, task, seed, length in steps, return, success and duration. ``--png`` renders the
``rgb8`` (or ``bgr8``) frames on the episode's ``<ns>/camera/color/image_raw`` within its time
window, every ``--every``-th side by side, as the evaluate node's ``frames_png`` does.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_bag.episodes import topic_of
from grasp_bag.images import hstack_frames, write_png
from grasp_bag.storage.common import BagError, EpisodeInfo, Warn, print_warning, warn_with
from grasp_bag.storage.reader import bag_files, open_file, read_episodes, read_messages
from grasp_interface import contract
from grasp_interface.messages import rgb_from_image

HELP = "list a bag's episodes; render one episode's camera frames to a PNG strip"
IMAGE_TYPE = contract.RGB_IMAGE.type_name
DEFAULT_EVERY = 4
EXIT_BAG_ERROR = 2


@dataclass(frozen=True)
class EpisodeRow:
    """One line of the episode table.

    Attributes:
        env_namespace: The environment ("" = the learner's own namespace).
        episode: The episode counter of that environment.
        phase: "train" or "eval".
        task: Task name.
        seed: Seed of the episode's reset (-1: unseeded).
        steps: Length in control steps.
        episode_return: Sum of the rewards.
        is_success: Success at the last step.
        duration_s: Log time from the episode's start to its last message, seconds.
        complete: False when the recording cut the episode off.
        file: The bag file that holds its record.
    """

    env_namespace: str
    episode: int
    phase: str
    task: str
    seed: int
    steps: int
    episode_return: float
    is_success: bool
    duration_s: float
    complete: bool
    file: str

    @classmethod
    def of(cls, episode: EpisodeInfo) -> EpisodeRow:
        return cls(
            env_namespace=episode.env_namespace,
            episode=episode.episode,
            phase=episode.phase,
            task=episode.task,
            seed=episode.seed,
            steps=episode.steps,
            episode_return=episode.episode_return,
            is_success=episode.is_success,
            duration_s=(episode.end_ns - episode.start_ns) / 1e9,
            complete=episode.complete,
            file=episode.file,
        )


def _warn_unindexed(path: str | Path | Iterable[str | Path], warn: Warn) -> None:
    paths = [path] if isinstance(path, str | Path) else list(path)
    for item in paths:
        for file in bag_files(item, warn):
            with open_file(file, warn) as source:
                indexed = source.indexed
            if not indexed:
                warn(
                    f"{file}: no index (the recording is still running or was cut off): "
                    "episodes are listed as far as the file goes; 'bag recover' completes it"
                )


def select_episodes(
    episodes: Iterable[EpisodeInfo], env_namespace: str | None = None, episode: int | None = None
) -> list[EpisodeInfo]:
    """The episodes of one environment and/or with one counter (None: any)."""
    namespace = None if env_namespace is None else env_namespace.strip("/")
    return [
        e
        for e in episodes
        if (namespace is None or e.env_namespace == namespace)
        and (episode is None or e.episode == episode)
    ]


def list_episodes(
    path: str | Path | Iterable[str | Path],
    *,
    env_namespace: str | None = None,
    episode: int | None = None,
    on_warning: Warn | None = None,
) -> list[EpisodeInfo]:
    """The recorded episodes of a bag, by start time, from its episode records.

    Args:
        path: A bag directory, an ``.mcap`` file, or several.
        env_namespace: Only this environment's episodes.
        episode: Only episodes with this counter.
        on_warning: Called for each part that cannot be read, and for each file without index
            (episodes whose record lies past a cut are missing).

    Raises:
        BagError: The bag is missing, or a file is not a ROS 2 MCAP bag.
    """
    warn = warn_with(on_warning)
    if not isinstance(path, str | Path):
        path = list(path)
    _warn_unindexed(path, warn)
    return select_episodes(read_episodes(path, on_warning=warn), env_namespace, episode)


def episode_table(
    path: str | Path | Iterable[str | Path],
    *,
    env_namespace: str | None = None,
    episode: int | None = None,
    on_warning: Warn | None = None,
) -> list[EpisodeRow]:
    """The rows of the episode table (see :func:`list_episodes` for the arguments).

    Raises:
        BagError: The bag is missing, or a file is not a ROS 2 MCAP bag.
    """
    episodes = list_episodes(
        path, env_namespace=env_namespace, episode=episode, on_warning=on_warning
    )
    return [EpisodeRow.of(e) for e in episodes]


def format_table(rows: Sequence[EpisodeRow]) -> str:
    """The episode table as ``bag inspect`` prints it, with a summary line."""
    if not rows:
        return "no episodes recorded"
    header = ("env", "episode", "phase", "task", "seed", "steps", "return", "success", "duration")
    right = {1, 4, 5, 6, 8}
    lines = [
        (
            r.env_namespace or "/",
            str(r.episode),
            r.phase,
            r.task,
            str(r.seed),
            str(r.steps),
            f"{r.episode_return:.2f}",
            "yes" if r.is_success else "no",
            f"{r.duration_s:.3f} s",
            r.file + ("" if r.complete else "  (cut off)"),
        )
        for r in rows
    ]
    widths = [max(len(header[i]), *(len(line[i]) for line in lines)) for i in range(len(header))]

    def render(cells: Sequence[str]) -> str:
        parts = [
            cell.rjust(widths[i]) if i in right else cell.ljust(widths[i])
            for i, cell in enumerate(cells[: len(header)])
        ]
        return "  ".join([*parts, *cells[len(header) :]]).rstrip()

    out = [render((*header, "file")), render((*("-" * w for w in widths), "----"))]
    out.extend(render(line) for line in lines)
    successes = sum(r.is_success for r in rows)
    cut = sum(not r.complete for r in rows)
    summary = (
        f"{len(rows)} episode{'s' if len(rows) != 1 else ''}, {successes} successful "
        f"({100.0 * successes / len(rows):.0f} %), mean return "
        f"{sum(r.episode_return for r in rows) / len(rows):.2f}"
    )
    out.append(summary + (f", {cut} cut off" if cut else ""))
    return "\n".join(out)


# -- camera frames ------------------------------------------------------------------------------


def camera_topic(env_namespace: str) -> str:
    """The RGB image topic of an environment, as a bag stores it."""
    return topic_of(env_namespace, contract.RGB_IMAGE.name)


def episode_frames(
    path: str | Path | Iterable[str | Path],
    episode: EpisodeInfo,
    *,
    topic: str | None = None,
    on_warning: Warn | None = None,
) -> list[np.ndarray]:
    """Every camera frame of an episode, in log-time order, as (H, W, 3) uint8 RGB arrays.

    Args:
        path: The bag.
        episode: The episode (its environment and time window).
        topic: The image topic (default: the episode environment's ``camera/color/image_raw``).
        on_warning: Told about each frame that cannot be decoded (it is skipped).

    Raises:
        BagError: The bag cannot be read.
    """
    warn = warn_with(on_warning)
    topic = topic or camera_topic(episode.env_namespace)
    frames = []
    for message in read_messages(
        path, [topic], start_ns=episode.start_ns, end_ns=episode.end_ns + 1, on_warning=warn
    ):
        if message.type_name != IMAGE_TYPE:
            raise BagError(
                message.file or topic, f"topic '{topic}' holds {message.type_name}, not images"
            )
        try:
            frames.append(rgb_from_image(message.deserialize()))
        except (BagError, ValueError) as error:
            warn(f"{message.file}: frame at {message.log_time_ns} ns on '{topic}': {error}")
    return frames


@dataclass(frozen=True)
class Strip:
    """What :func:`render_strip` wrote.

    Attributes:
        path: The PNG file.
        frames: Frames in the strip.
        total: Frames of the episode.
        height: Strip height in pixels.
        width: Strip width in pixels.
    """

    path: Path
    frames: int
    total: int
    height: int
    width: int


def render_strip(
    path: str | Path | Iterable[str | Path],
    episode: EpisodeInfo,
    png: str | Path,
    *,
    every: int = DEFAULT_EVERY,
    topic: str | None = None,
    on_warning: Warn | None = None,
) -> Strip:
    """Write every ``every``-th camera frame of an episode, side by side, as one PNG.

    Raises:
        BagError: The bag cannot be read, the episode has no frames, or the PNG cannot be
            written.
        ValueError: ``every`` < 1.
    """
    if every < 1:
        raise ValueError(f"every must be >= 1, got {every}")
    if not isinstance(path, str | Path):
        path = list(path)
    topic = topic or camera_topic(episode.env_namespace)
    frames = episode_frames(path, episode, topic=topic, on_warning=on_warning)
    name = path if isinstance(path, str | Path) else path[0] if path else ""
    if not frames:
        raise BagError(
            name,
            f"no camera frames on '{topic}' in episode {episode.episode} "
            f"({episode.env_namespace or '/'}); was it recorded with camera_rate > 0?",
        )
    chosen = frames[::every]
    strip = hstack_frames(chosen)
    png = Path(png)
    try:
        write_png(png, strip)
    except OSError as error:
        raise BagError(png, f"cannot write ({error.strerror})") from None
    return Strip(png, len(chosen), len(frames), strip.shape[0], strip.shape[1])


# -- command line -------------------------------------------------------------------------------


def _every(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``bag inspect``'s arguments to a parser."""
    parser.add_argument("path", metavar="PATH", help="a bag directory or one of its .mcap files")
    parser.add_argument("--env", metavar="NS", help="only this environment's episodes")
    parser.add_argument("--episode", type=int, metavar="N", help="only episode N (its counter)")
    parser.add_argument(
        "--png",
        metavar="FILE",
        help="write the episode's camera frames side by side to this PNG "
        "(the first episode listed, unless --episode)",
    )
    parser.add_argument(
        "--every",
        type=_every,
        default=DEFAULT_EVERY,
        metavar="K",
        help=f"with --png: every K-th frame (default {DEFAULT_EVERY})",
    )
    parser.add_argument(
        "--topic",
        metavar="TOPIC",
        help="with --png: the image topic (default: <env>/camera/color/image_raw)",
    )


def run(arguments: argparse.Namespace, warn: Warn | None = None) -> int:
    """``bag inspect``: print the table; with ``--png``, render the strip.

    Returns:
        0 on success; 2 when the bag cannot be read or has nothing to render (said in one line).
    """
    warn = warn or print_warning
    try:
        episodes = list_episodes(
            arguments.path,
            env_namespace=arguments.env,
            episode=arguments.episode,
            on_warning=warn,
        )
        print(format_table([EpisodeRow.of(e) for e in episodes]))
        if arguments.png is None:
            return 0
        if not episodes:
            wanted = "" if arguments.episode is None else f" {arguments.episode}"
            where = "" if arguments.env is None else f" of environment '{arguments.env}'"
            raise BagError(arguments.path, f"no episode{wanted}{where} to render")
        if len({e.env_namespace for e in episodes}) > 1 and arguments.episode is not None:
            spaces = ", ".join(sorted({e.env_namespace or "/" for e in episodes}))
            raise BagError(
                arguments.path,
                f"episode {arguments.episode} was recorded for environments {spaces}: "
                "choose one with --env",
            )
        episode = episodes[0]
        strip = render_strip(
            arguments.path,
            episode,
            arguments.png,
            every=arguments.every,
            topic=arguments.topic,
            on_warning=warn,
        )
        print(
            f"saved {strip.frames} of {strip.total} frames of episode {episode.episode} "
            f"({episode.env_namespace or '/'}) to {strip.path} ({strip.width}x{strip.height})"
        )
        return 0
    except BagError as error:
        print(f"bag: {error}", file=sys.stderr)
        return EXIT_BAG_ERROR


def main(argv: list[str] | None = None) -> int:
    """``python -m grasp_bag.inspect PATH ...``: the same as ``bag inspect``."""
    parser = argparse.ArgumentParser(prog="bag inspect", description=HELP)
    add_arguments(parser)
    try:
        return run(parser.parse_args(sys.argv[1:] if argv is None else argv))
    except BrokenPipeError:  # `... | head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
