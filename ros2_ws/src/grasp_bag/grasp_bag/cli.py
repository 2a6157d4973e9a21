"""``bag``: look into and repair recorded episode bags.

    bag info PATH       files, duration, topics (counts, types), episodes, manifest
    bag recover PATH    complete the files of a bag whose recording was killed
    bag play PATH       republish a bag on its topics (--rate, --loop, --episode, --clock)
    bag inspect PATH    list episodes; render an episode's camera frames to a PNG strip

PATH is a bag directory or one of its ``.mcap`` files. Problems are reported in one line naming
the file (exit status 2, as for the other grasp commands' bad input), never as a traceback;
parts that could not be read are warnings.

Each command is a function ``(arguments, warn) -> exit status`` registered in :data:`COMMANDS`
with a function that adds its arguments; a new command is one more entry.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

from grasp_bag import BagError, BagInfo, bag_info, recover
from grasp_bag import inspect as bag_inspect
from grasp_bag.storage.common import Warn, print_warning
from grasp_bag.transport import play as bag_play


def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n:.1f} GiB"


def _stamp(ns: int | None) -> str:
    if ns is None:
        return "-"
    seconds, rest = divmod(ns, 1_000_000_000)
    return f"{time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(seconds))}.{rest // 1_000_000:03d}"


def format_info(info: BagInfo) -> str:
    """The text ``bag info`` prints."""
    lines = []
    label = "Files:"
    for file in info.files:
        note = "" if file.indexed else "  (no index: run 'bag recover')"
        lines.append(
            f"{label:<12}{file.path.name}  {_size(file.size_bytes)}, "
            f"{file.message_count} messages{note}"
        )
        label = ""
    lines.append(f"{'Bag size:':<12}{_size(sum(f.size_bytes for f in info.files))}")
    lines.append(f"{'Duration:':<12}{info.duration_ns / 1e9:.3f} s")
    lines.append(f"{'Start:':<12}{_stamp(info.start_ns)}")
    lines.append(f"{'End:':<12}{_stamp(info.end_ns)}")
    lines.append(f"{'Messages:':<12}{info.message_count}")
    lines.append(f"{'Topics:':<12}{len(info.topics)}")
    width = max((len(t.name) for t in info.topics), default=0)
    type_width = max((len(t.type_name) for t in info.topics), default=0)
    for topic in info.topics:
        lines.append(
            f"  {topic.name:<{width}}  {topic.type_name:<{type_width}}  {topic.message_count:>8}"
        )
    lines.append(f"{'Episodes:':<12}{len(info.episodes)}")
    origin = info.start_ns or 0
    for e in info.episodes:
        success = "yes" if e.is_success else "no"
        status = "" if e.complete else "  (cut off)"
        lines.append(
            f"  {e.env_namespace or '/':<8} #{e.episode:<5} {e.phase:<5} {e.task:<14} "
            f"seed {e.seed:<6} {e.steps:>4} steps  return {e.episode_return:8.2f}  "
            f"success {success:<3}  {(e.start_ns - origin) / 1e9:8.3f}-"
            f"{(e.end_ns - origin) / 1e9:.3f} s  {e.file}{status}"
        )
    if info.manifest is None:
        lines.append(f"{'Manifest:':<12}none (not recorded by grasp_bag's record node?)")
    else:
        shown = ("task", "seed", "preset", "run_dir", "git_revision", "started")
        parts = [f"{key} {info.manifest[key]}" for key in shown if key in info.manifest]
        lines.append(f"{'Manifest:':<12}{', '.join(parts) or '(empty)'}")
    return "\n".join(lines)


def _info(arguments: argparse.Namespace, warn: Warn) -> int:
    print(format_info(bag_info(arguments.path, on_warning=warn)))
    return 0


def _recover(arguments: argparse.Namespace, warn: Warn) -> int:
    results = recover(arguments.path, on_warning=warn)
    for result in results:
        if not result.rewritten:
            print(f"{result.path}: complete, {result.message_count} messages; left as it was")
            continue
        added = f", {result.episodes_added} open episode(s) closed" if result.episodes_added else ""
        print(
            f"{result.path}: recovered {result.message_count} messages "
            f"({_size(result.size_before)} -> {_size(result.size_after)}){added}"
        )
    return 0


@dataclass(frozen=True)
class Command:
    """One subcommand: its help line, its arguments and what it does."""

    help: str
    arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace, Warn], int]


def _path_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("path", metavar="PATH", help="a bag directory or one of its .mcap files")


COMMANDS: dict[str, Command] = {
    "info": Command(
        "files, duration, topics with counts and types, episodes and manifest",
        _path_argument,
        _info,
    ),
    "recover": Command(
        "rewrite the incomplete or damaged files of a bag into complete, indexed ones",
        _path_argument,
        _recover,
    ),
    "inspect": Command(bag_inspect.HELP, bag_inspect.add_arguments, bag_inspect.run),
    "play": Command(bag_play.HELP, bag_play.add_arguments, bag_play.run),
}


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="bag", description="Look into and repair recorded episode bags (MCAP, rosbag2)."
    )
    subcommands = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in COMMANDS.items():
        sub = subcommands.add_parser(name, help=command.help, description=command.help)
        command.arguments(sub)
        sub.set_defaults(run=command.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    arguments = build_parser().parse_args(sys.argv[1:] if argv is None else argv)

    try:
        return arguments.run(arguments, print_warning)
    except BagError as error:
        print(f"bag: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:  # `bag info ... | head`
        return 0


if __name__ == "__main__":
    sys.exit(main())
