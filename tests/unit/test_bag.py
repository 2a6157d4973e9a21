"""Bags written by grasp_bag, read back by the mcap package, rosbags and our reader."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import time
import warnings
from pathlib import Path

import mcap.reader
import pytest
import yaml
from mcap.writer import Writer
from rclpy.serialization import serialize_message
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import Image, JointState
from std_msgs.msg import String

from grasp_bag import (
    BagError,
    BagMessage,
    BagWarning,
    BagWriter,
    EpisodeInfo,
    bag_info,
    message_definition,
    read_episodes,
    read_manifest,
    read_messages,
    recover,
    type_hash,
)
from grasp_bag import cli as bag_cli
from grasp_bag.transport.record import (
    DEFAULT_TOPICS,
    EpisodeTracker,
    environment_topics,
    episode_selector,
    record_parameters,
)
from grasp_interface import contract
from grasp_msgs.msg import ArmCommand, EpisodeEvent, EpisodeSummary, GoalObservation, TactileState
from grasp_runtime.params import load_defaults

ROOT = Path(__file__).resolve().parents[2]
MSG_DIR = ROOT / "ros2_ws" / "src" / "grasp_msgs" / "msg"
MANIFEST = {"task": "reach", "seed": 7, "preset": "reach", "run_dir": "/runs/x", "packages": {}}
T0 = 1_700_000_000_000_000_000
STEP_NS = 40_000_000


def _typestore():
    """Jazzy's standard types plus ours, registered from our own .msg files."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(MSG_DIR.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"grasp_msgs/msg/{path.stem}"))
    store.register(types)
    return store


TYPESTORE = _typestore()


def cdr(msg, type_name: str) -> bytes:
    """rclpy's CDR of ``msg``, cut to the message's length.

    rmw_fastrtps' rmw_serialize (behind rclpy.serialization.serialize_message) reports its size
    estimate as the length, so the bytes can end in up to a few words of uninitialised buffer;
    over DDS the same message has its exact length, which is what the recorder stores.
    """
    raw = serialize_message(msg)
    definition = TYPESTORE.get_msgdef(type_name)
    _, end = definition.deserialize_cdr_le(raw[4:], 0, definition.cls, TYPESTORE)
    return raw[: 4 + end]


def _observation(episode: int, step: int) -> bytes:
    msg = GoalObservation(episode=episode, step=step, command_seq=step, reward=-1.0)
    msg.header.stamp.sec = step
    msg.observation = [0.1 * step] * 6
    msg.achieved_goal = [0.2] * 3
    msg.desired_goal = [0.3] * 3
    return cdr(msg, "grasp_msgs/msg/GoalObservation")


def _joint_state(step: int) -> bytes:
    msg = JointState(name=[f"j{i}" for i in range(9)])
    msg.position = [float(step)] * 9
    msg.velocity = [0.0] * 9
    msg.effort = [0.0] * 9
    return cdr(msg, "sensor_msgs/msg/JointState")


def _tactile(step: int) -> bytes:
    msg = TactileState()
    msg.header.stamp.nanosec = step
    msg.fingers = [interface_finger(name) for name in ("left", "right")]
    return cdr(msg, "grasp_msgs/msg/TactileState")


def interface_finger(name: str):
    from grasp_msgs.msg import FingerContact

    return FingerContact(name=name, contact_count=1, normal_force=2.0)


def _image(step: int, size: int = 32) -> bytes:
    pixels = bytes((step + i) % 251 for i in range(size * size * 3))
    msg = Image(height=size, width=size, encoding="rgb8", step=size * 3, data=pixels)
    return cdr(msg, "sensor_msgs/msg/Image")


def _event(kind: int, episode: int, phase: int = 0) -> bytes:
    msg = EpisodeEvent(
        event=kind, phase=phase, episode=episode, env_namespace="env0", task="reach", seed=3
    )
    if kind == EpisodeEvent.EVENT_END:
        msg.steps, msg.episode_return, msg.is_success = 4, -2.5, True
    return cdr(msg, "grasp_msgs/msg/EpisodeEvent")


TOPICS = {
    "/env0/observation": ("grasp_msgs/msg/GoalObservation", contract.CONTROL_QOS),
    "/env0/joint_states": ("sensor_msgs/msg/JointState", contract.STATE_QOS),
    "/env0/tactile": ("grasp_msgs/msg/TactileState", contract.STATE_QOS),
    "/env0/camera/color/image_raw": ("sensor_msgs/msg/Image", contract.SENSOR_QOS),
    "/episode_events": ("grasp_msgs/msg/EpisodeEvent", contract.EVENT_QOS),
    "/run_manifest": ("std_msgs/msg/String", contract.LATCHED_QOS),
}


def write_bag(
    directory: Path, episodes: int = 3, steps: int = 4, close: bool = True, **options
) -> BagWriter:
    """A bag like the recorder writes: per episode events, observations, sensors, images."""
    writer = BagWriter(directory, manifest=MANIFEST, **options)
    for name, (type_name, qos) in TOPICS.items():
        writer.add_topic(name, type_name, qos=qos)
    manifest = cdr(String(data=json.dumps(MANIFEST)), "std_msgs/msg/String")
    writer.write("/run_manifest", manifest, T0 - 1)
    t = T0
    for episode in range(episodes):
        start = t
        writer.write("/episode_events", _event(EpisodeEvent.EVENT_START, episode), t)
        for step in range(steps + 1):
            t += STEP_NS
            writer.write("/env0/observation", _observation(episode, step), t, t - 1000, step)
            writer.write("/env0/joint_states", _joint_state(step), t + 1)
            writer.write("/env0/tactile", _tactile(step), t + 2)
            writer.write("/env0/camera/color/image_raw", _image(step), t + 3)
        writer.write("/episode_events", _event(EpisodeEvent.EVENT_END, episode), t + 4)
        writer.add_episode(
            EpisodeInfo("env0", episode, "train", "reach", 3, start, t + 4, steps, -2.5, True)
        )
        t += STEP_NS
    if close:
        writer.close()
    else:
        writer.flush()
    return writer


def messages_per_episode(steps: int = 4) -> int:
    return 2 + 4 * (steps + 1)


@pytest.fixture
def bag(tmp_path) -> Path:
    directory = tmp_path / "bag"
    write_bag(directory)
    return directory


def _rosbags_read(path: Path) -> list[tuple[str, int, object]]:
    """Every message of a bag through rosbags, deserialised."""
    out = []
    with Reader(path) as reader:
        for connection, timestamp, raw in reader.messages():
            out.append(
                (connection.topic, timestamp, TYPESTORE.deserialize_cdr(raw, connection.msgtype))
            )
    return out


# -- the file format ----------------------------------------------------------------------------


def test_files_are_what_rosbag2_writes(bag):
    assert sorted(p.name for p in bag.iterdir()) == ["bag_0.mcap", "metadata.yaml"]
    with (bag / "bag_0.mcap").open("rb") as stream:
        reader = mcap.reader.make_reader(stream)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {type_name for type_name, _ in TOPICS.values()}
        for name, schema in schemas.items():
            assert schema.encoding == "ros2msg"
            assert schema.data.decode() == message_definition(name)
        tactile = schemas["grasp_msgs/msg/TactileState"].data.decode()
        # The full text with dependencies, rosbag2's way: 80 '=', then "MSG: pkg/Type".
        assert tactile.startswith((MSG_DIR / "TactileState.msg").read_text())
        for dependency in ("grasp_msgs/FingerContact", "geometry_msgs/Vector3", "std_msgs/Header"):
            assert f"\n{'=' * 80}\nMSG: {dependency}\n" in tactile
        assert tactile.count("MSG: builtin_interfaces/Time") == 1
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            type_name, qos = TOPICS[channel.topic]
            offered = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert offered[0]["reliability"] == qos.reliability.name.lower()
            assert offered[0]["durability"] == qos.durability.name.lower()
            assert offered[0]["depth"] == qos.depth
            assert channel.metadata["topic_type_hash"] == type_hash(type_name)
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        names = [m.name for m in reader.iter_metadata()]
        records = {m.name: m.metadata for m in reader.iter_metadata()}
    stored = yaml.safe_load(records["rosbag2"]["serialized_metadata"])
    assert stored["version"] == 9 and stored["storage_identifier"] == "mcap"
    assert stored["ros_distro"] == "jazzy"
    assert json.loads(records["grasp_manifest"]["json"]) == MANIFEST
    assert records["grasp_manifest"]["task"] == "reach"
    # One record per episode, each under a name of its own.
    assert sorted(names) == sorted(
        ["rosbag2", "grasp_manifest", "grasp_episode/0", "grasp_episode/1", "grasp_episode/2"]
    )
    assert [records[f"grasp_episode/{i}"]["episode"] for i in range(3)] == ["0", "1", "2"]
    assert records["grasp_episode/0"]["env_namespace"] == "env0"


def _doctor(path: Path) -> dict:
    """pymcap-cli's check of one file against the MCAP specification: its summary line, with
    the codes of its warnings and errors."""
    command = Path(sys.executable).with_name("pymcap-cli")
    done = subprocess.run(
        [str(command), "doctor", str(path), "--format", "jsonl"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    lines = [json.loads(line) for line in done.stdout.splitlines() if line.startswith("{")]
    (summary,) = [line for line in lines if line["type"] == "summary"]
    summary["findings"] = [
        f"{line['severity']} {line['code']}: {line['message']}"
        for line in lines
        if line["type"] == "finding" and line["severity"] in ("warning", "error")
    ]
    return summary


def test_every_file_passes_the_mcap_doctor_without_a_warning(tmp_path):
    directory = tmp_path / "doctor"
    writer = write_bag(directory, episodes=5, close=False, max_episodes_per_file=3)
    writer.set_manifest({**MANIFEST, "seed": 8})  # a learner that publishes it again
    writer.close()
    crashed = _crashed_bag(tmp_path)
    recover(crashed)
    files = sorted(directory.glob("*.mcap")) + sorted(crashed.glob("*.mcap"))
    assert len(files) == 3
    for path in files:
        summary = _doctor(path)
        assert summary["complete"] and summary["messages"] > 0, summary
        assert (summary["errors"], summary["warnings"]) == (0, 0), summary["findings"]
    assert read_manifest(directory / "doctor_1.mcap")["seed"] == 8  # the last one stored
    assert len(read_episodes(directory)) == 5


def test_bags_with_the_repeated_record_names_of_before_still_read(tmp_path):
    path = tmp_path / "old.mcap"
    with path.open("wb") as stream:
        old = Writer(stream)
        old.start(profile="ros2", library="grasp_bag")
        old.add_metadata("grasp_manifest", {"json": json.dumps(MANIFEST)})
        for episode in range(2):
            info = EpisodeInfo("env0", episode, "train", "reach", 3, T0, T0 + 1, 4, -2.5, True)
            old.add_metadata("grasp_episode", info.to_record())
        old.finish()
    assert [e.episode for e in read_episodes(path)] == [0, 1]
    assert read_manifest(path) == MANIFEST


def test_metadata_yaml_is_rosbag2s(bag):
    info = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9 and info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["message_count"] == 1 + 3 * messages_per_episode()
    assert info["files"][0]["message_count"] == info["message_count"]
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == set(TOPICS)
    assert topics["/env0/observation"]["message_count"] == 15
    qos = topics["/env0/camera/color/image_raw"]["topic_metadata"]["offered_qos_profiles"]
    assert qos[0]["reliability"] == "best_effort" and qos[0]["history"] == "keep_last"
    assert json.loads(info["custom_data"]["grasp_manifest"]) == MANIFEST


def test_rosbags_reads_and_deserialises_every_message(bag):
    read = _rosbags_read(bag)
    assert len(read) == 1 + 3 * messages_per_episode()
    times = [t for _, t, _ in read]
    assert times == sorted(times)
    observations = [m for topic, _, m in read if topic == "/env0/observation"]
    assert [(o.episode, o.step) for o in observations] == [
        (e, s) for e in range(3) for s in range(5)
    ]
    assert observations[7].observation.tolist() == pytest.approx([0.2] * 6)
    tactile = next(m for topic, _, m in read if topic == "/env0/tactile")
    assert [f.name for f in tactile.fingers] == ["left", "right"]
    with Reader(bag) as reader:
        assert reader.ros_distro == "jazzy"
        by_topic = {c.topic: c for c in reader.connections}
        image = by_topic["/env0/camera/color/image_raw"]
        assert image.msgtype == "sensor_msgs/msg/Image" and image.msgcount == 15
        assert image.ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        # The schema text alone defines the type, dependencies included.
        tactile_def = by_topic["/env0/tactile"].msgdef.data
        parsed = get_types_from_msg(tactile_def, "grasp_msgs/msg/TactileState")
        assert "grasp_msgs/msg/FingerContact" in parsed and "geometry_msgs/msg/Vector3" in parsed


def test_our_reader_gives_topics_times_and_rclpy_messages(bag):
    messages = list(read_messages(bag))
    assert len(messages) == 1 + 3 * messages_per_episode()
    assert [m.log_time_ns for m in messages] == sorted(m.log_time_ns for m in messages)
    first = next(m for m in messages if m.topic == "/env0/observation")
    assert first.type_name == "grasp_msgs/msg/GoalObservation"
    assert first.publish_time_ns == first.log_time_ns - 1000
    assert first.file == "bag_0.mcap"
    observation = first.deserialize()
    assert isinstance(observation, GoalObservation) and observation.step == 0
    only = list(read_messages(bag, ["/env0/joint_states"], start_ns=T0 + 2 * STEP_NS))
    assert {m.topic for m in only} == {"/env0/joint_states"}
    assert all(m.log_time_ns >= T0 + 2 * STEP_NS for m in only)
    assert read_manifest(bag) == MANIFEST


def test_episodes_are_queryable_without_reading_messages(bag):
    episodes = read_episodes(bag)
    assert [(e.env_namespace, e.episode, e.phase, e.steps) for e in episodes] == [
        ("env0", i, "train", 4) for i in range(3)
    ]
    assert all(e.complete and e.is_success and e.file == "bag_0.mcap" for e in episodes)
    window = episodes[1]
    inside = list(
        read_messages(
            bag, ["/env0/observation"], start_ns=window.start_ns, end_ns=window.end_ns + 1
        )
    )
    assert {m.deserialize().episode for m in inside} == {1}


def test_images_have_chunks_of_their_own_and_readers_merge_them_in_time_order(bag):
    with (bag / "bag_0.mcap").open("rb") as stream:
        reader = mcap.reader.make_reader(stream)
        summary = reader.get_summary()
        image = next(i for i, c in summary.channels.items() if c.topic.endswith("image_raw"))
        for chunk in summary.chunk_indexes:
            channels = set(chunk.message_index_offsets)
            assert channels == {image} or image not in channels
        times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=True)]
    assert len(times) == 1 + 3 * messages_per_episode() and times == sorted(times)
    # Chunks of different groups overlap in time; all three readers agree on one order.
    ours = [(m.topic, m.log_time_ns) for m in read_messages(bag)]
    theirs = [(topic, t) for topic, t, _ in _rosbags_read(bag)]
    assert ours == theirs


def test_splits_by_episode_count_and_size(tmp_path):
    by_count = tmp_path / "count"
    write_bag(by_count, episodes=5, max_episodes_per_file=2)
    files = sorted(p.name for p in by_count.glob("*.mcap"))
    assert files == ["count_0.mcap", "count_1.mcap", "count_2.mcap"]
    assert [e.file for e in read_episodes(by_count)] == [files[0]] * 2 + [files[1]] * 2 + [files[2]]
    for name in files:  # every file carries the manifest
        assert read_manifest(by_count / name) == MANIFEST
    info = yaml.safe_load((by_count / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["relative_file_paths"] == files
    assert len(_rosbags_read(by_count)) == 1 + 5 * messages_per_episode()

    by_size = tmp_path / "size"
    write_bag(by_size, episodes=6, steps=20, max_file_bytes=20_000, chunk_bytes=8_000)
    sizes = [p.stat().st_size for p in sorted(by_size.glob("*.mcap"), key=lambda p: len(p.name))]
    assert len(sizes) > 2
    # Split once the data reach the limit; the summary (schemas, indexes) comes on top.
    assert all(20_000 <= size < 20_000 + 40_000 for size in sizes[:-1])
    assert len(list(read_messages(by_size))) == 1 + 6 * messages_per_episode(20)
    assert len(_rosbags_read(by_size)) == 1 + 6 * messages_per_episode(20)


def test_buffered_messages_reach_the_file_within_the_flush_period(tmp_path):
    directory = tmp_path / "live"
    writer = BagWriter(directory, flush_period_s=0.3)
    writer.add_topic("/a", "sensor_msgs/msg/JointState")
    writer.flush()
    for step in range(10):
        writer.write("/a", _joint_state(step), T0 + step)
    snapshot = tmp_path / "snapshot.mcap"  # what a crash would leave
    shutil.copy(directory / "live_0.mcap", snapshot)
    with pytest.warns(BagWarning, match="no index"):
        assert list(read_messages(snapshot)) == []  # still buffered
    time.sleep(0.35)
    writer.write("/a", _joint_state(10), T0 + 10)  # a flush is due: everything goes out
    shutil.copy(directory / "live_0.mcap", snapshot)
    with pytest.warns(BagWarning, match="no index"):
        assert len(list(read_messages(snapshot))) == 11
    writer.close()


# -- damage and recovery ------------------------------------------------------------------------


def _crashed_bag(tmp_path: Path) -> Path:
    """A bag as a killed recorder leaves it: flushed, never closed, the last episode open."""
    directory = tmp_path / "crashed"
    writer = write_bag(directory, episodes=2, close=False)
    t = T0 + 100 * STEP_NS
    writer.write("/episode_events", _event(EpisodeEvent.EVENT_START, 2), t)
    for step in range(3):
        writer.write("/env0/observation", _observation(2, step), t + (step + 1) * STEP_NS)
    writer.flush()
    return directory


def test_a_killed_recording_reads_with_a_warning_and_recovers(tmp_path):
    directory = _crashed_bag(tmp_path)
    expected = 1 + 2 * messages_per_episode() + 4
    with pytest.raises(ReaderError, match="magic"):  # rosbags needs the complete file
        _rosbags_read(directory)
    with pytest.warns(BagWarning, match="no index"):
        assert len(list(read_messages(directory))) == expected
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        results = recover(directory)
    assert [(r.path.name, r.rewritten, r.message_count) for r in results] == [
        ("crashed_0.mcap", True, expected)
    ]
    assert results[0].episodes_added == 1
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # complete now: no warning from any reader
        assert len(list(read_messages(directory))) == expected
        episodes = read_episodes(directory)
    assert [(e.episode, e.complete) for e in episodes] == [(0, True), (1, True), (2, False)]
    assert episodes[2].steps == 3
    assert len(_rosbags_read(directory)) == expected
    with (directory / "crashed_0.mcap").open("rb") as stream:
        reader = mcap.reader.make_reader(stream)
        assert reader.get_summary().statistics.message_count == expected
        assert len(list(reader.iter_messages())) == expected
    assert recover(directory)[0].rewritten is False  # idempotent


@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9, 0.999])
def test_a_truncated_file_yields_what_it_can_and_recovers(tmp_path, bag, keep):
    data = (bag / "bag_0.mcap").read_bytes()
    cut = tmp_path / "cut"
    cut.mkdir()
    (cut / "cut_0.mcap").write_bytes(data[: int(len(data) * keep)])
    with pytest.warns(BagWarning):
        partial = list(read_messages(cut))
    assert len(partial) <= 1 + 3 * messages_per_episode()
    with warnings.catch_warnings(record=True):  # what was cut off is reported
        recover(cut)
    recovered = list(read_messages(cut))
    assert len(recovered) == len(partial)
    assert len(_rosbags_read(cut)) == len(partial)


def test_a_damaged_chunk_is_skipped_with_a_warning_and_dropped_by_recover(tmp_path, bag):
    path = bag / "bag_0.mcap"
    with path.open("rb") as stream:
        summary = mcap.reader.make_reader(stream).get_summary()
    chunk = max(summary.chunk_indexes, key=lambda c: c.compressed_size)
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle : middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    total = 1 + 3 * messages_per_episode()
    with pytest.warns(BagWarning, match=f"chunk at byte {chunk.chunk_start_offset}"):
        survivors = list(read_messages(bag))
    assert 0 < len(survivors) < total
    with pytest.warns(BagWarning, match="damaged"):
        assert recover(bag)[0].rewritten
    assert len(_rosbags_read(bag)) == len(survivors)


def _write_mcap(
    path: Path, profile: str, schema: str, encoding: str = "cdr", chunked: bool = True
) -> None:
    with path.open("wb") as stream:
        writer = Writer(stream, use_chunking=chunked)
        writer.start(profile=profile, library="test")
        schema_id = writer.register_schema(schema, "ros2msg", b"int32 x\n")
        channel = writer.register_channel("/foo", encoding, schema_id)
        writer.add_message(channel, T0, b"\x00\x01\x00\x00\x07\x00\x00\x00", T0)
        writer.finish()


def test_bad_input_gives_a_clear_error_naming_the_file(tmp_path):
    missing = tmp_path / "nothing"
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    json_mcap = tmp_path / "json.mcap"
    _write_mcap(json_mcap, "", "foo", encoding="json")
    sqlite_dir = tmp_path / "sqlite"
    sqlite_dir.mkdir()
    (sqlite_dir / "sqlite_0.db3").write_bytes(b"SQLite format 3\x00")
    cases = [
        (missing, "no such file"),
        (text, "not an MCAP file"),
        (empty, "empty file"),
        (json_mcap, "profile ''"),
        (sqlite_dir, "sqlite3"),
        (tmp_path, "no .mcap files"),
    ]
    for path, problem in cases[:-1]:
        for call in (bag_info, read_episodes, lambda p: list(read_messages(p)), recover):
            with pytest.raises(BagError, match=problem) as error:
                call(path)
            assert str(path) in str(error.value)


@pytest.mark.parametrize("chunked", [True, False], ids=["chunked", "unchunked"])
def test_a_foreign_bag_reads_but_its_unknown_types_do_not_deserialise(tmp_path, chunked):
    foreign = tmp_path / "foreign.mcap"
    _write_mcap(foreign, "ros2", "foo_msgs/msg/Bar", chunked=chunked)
    info = bag_info(foreign)
    assert [(t.name, t.type_name, t.message_count) for t in info.topics] == [
        ("/foo", "foo_msgs/msg/Bar", 1)
    ]
    assert info.manifest is None and info.episodes == []
    (message,) = read_messages(foreign)
    with pytest.raises(
        BagError, match="foreign.mcap: topic '/foo'.*foo_msgs/msg/Bar.*not installed"
    ):
        message.deserialize()


def test_bag_command_reports_problems_in_one_line(tmp_path, bag, capsys):
    assert bag_cli.main(["info", str(bag)]) == 0
    out = capsys.readouterr().out
    assert "Episodes:   3" in out and "/env0/observation" in out and "task reach" in out
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag")
    for command in ("info", "recover"):
        assert bag_cli.main([command, str(text)]) == 2
        captured = capsys.readouterr()
        assert captured.err.strip() == f"bag: {text}: not an MCAP file (wrong magic bytes)"
        assert "Traceback" not in captured.err
    crashed = _crashed_bag(tmp_path)
    assert bag_cli.main(["recover", str(crashed)]) == 0
    assert "recovered" in capsys.readouterr().out


# -- which messages the recorder keeps ----------------------------------------------------------


class _Tracking:
    """Drives an EpisodeTracker like the recorder does; payloads are names."""

    def __init__(self, mode: str = "all", every_n: int = 2, **options) -> None:
        self.finished: list[EpisodeInfo] = []
        self.kept: list[str] = []
        self.tracker = EpisodeTracker(
            episode_selector(mode, every_n), self.finished.append, **options
        )
        self.t = T0

    def tick(self) -> int:
        self.t += STEP_NS
        return self.t

    def event(self, kind: int, episode: int, phase: int = 0) -> None:
        msg = EpisodeEvent(
            event=kind, phase=phase, episode=episode, env_namespace="env0", task="reach"
        )
        if kind == EpisodeEvent.EVENT_END:
            msg.steps, msg.episode_return = 2, -1.0
        name = f"{'start' if kind == EpisodeEvent.EVENT_START else 'end'}{episode}"
        self.kept += self.tracker.event(msg, self.tick(), name)

    def message(self, name: str, kind: str = "other", step: int = 0) -> None:
        summary = EpisodeSummary(steps=2) if kind == "summary" else None
        self.kept += self.tracker.message("env0", self.tick(), name, kind, summary, step)

    def episode(self, episode: int, phase: int = 0, summary_first: bool = False) -> None:
        """What the learner and the sim send: reset, START, steps, then END and the summary."""
        self.message(f"obs{episode}.0", "observation", 0)
        self.message(f"joints{episode}.0")
        self.event(EpisodeEvent.EVENT_START, episode, phase)
        for step in (1, 2):
            self.message(f"cmd{episode}.{step}", "command")
            self.message(f"obs{episode}.{step}", "observation", step)
            self.message(f"joints{episode}.{step}")
        if summary_first:
            self.message(f"summary{episode}", "summary")
            self.event(EpisodeEvent.EVENT_END, episode, phase)
        else:
            self.event(EpisodeEvent.EVENT_END, episode, phase)
            self.message(f"summary{episode}", "summary")


def _names(episode: int) -> list[str]:
    steps = [f"{kind}{episode}.{s}" for s in (1, 2) for kind in ("cmd", "obs", "joints")]
    return [f"obs{episode}.0", f"joints{episode}.0", f"start{episode}", *steps]


def test_tracker_keeps_each_episode_from_its_reset_to_its_summary():
    run = _Tracking()
    run.message("joints-at-start-up")  # before any reset: no episode's
    run.episode(0)
    run.episode(1, summary_first=True)
    assert run.kept == [*_names(0), "end0", "summary0", *_names(1), "summary1", "end1"]
    assert [(e.episode, e.steps, e.complete) for e in run.finished] == [(0, 2, True), (1, 2, True)]
    first = run.finished[0]
    assert first.start_ns < first.end_ns  # from the reset's observation to the summary


def test_tracker_selects_eval_or_every_nth_episode():
    evaluation = _Tracking("eval")
    for episode in range(4):
        evaluation.episode(episode, phase=episode % 2)
    assert [e.episode for e in evaluation.finished] == [1, 3]
    assert all(e.phase == "eval" for e in evaluation.finished)
    assert {re.match(r"[a-z]+(\d+)", name).group(1) for name in evaluation.kept} == {"1", "3"}
    every = _Tracking("every_n", every_n=3)
    for episode in range(7):
        every.episode(episode)
    assert [e.episode for e in every.finished] == [0, 3, 6]
    with pytest.raises(ValueError, match="episodes must be one of"):
        episode_selector("sometimes", 1)


def test_tracker_joins_late_summaries_and_drops_unannounced_episodes():
    run = _Tracking()
    # Started mid-episode: the tail of an episode nobody announced is not kept.
    run.message("cmd-old", "command")
    run.message("obs-old", "observation", 17)
    run.message("summary-old", "summary")
    # A reset before the step limit: END, the next START, then the sim's summary of the old one.
    run.message("obs0.0", "observation", 0)
    run.event(EpisodeEvent.EVENT_START, 0)
    run.message("obs0.1", "observation", 1)
    run.event(EpisodeEvent.EVENT_END, 0)
    run.event(EpisodeEvent.EVENT_START, 1)
    run.message("summary0", "summary")
    run.message("obs1.1", "observation", 1)
    assert run.kept == ["obs0.0", "start0", "obs0.1", "end0", "start1", "summary0", "obs1.1"]
    assert [e.episode for e in run.finished] == [0]
    run.tracker.close()
    assert [(e.episode, e.complete) for e in run.finished] == [(0, True), (1, False)]


def test_tracker_closes_an_ended_episode_whose_summary_never_comes():
    run = _Tracking(summary_timeout_ns=10 * STEP_NS)
    run.episode(0)
    run.message("obs1.0", "observation", 0)
    run.event(EpisodeEvent.EVENT_START, 1)
    run.event(EpisodeEvent.EVENT_END, 1)
    run.tracker.poll(run.t + 5 * STEP_NS)
    assert [e.episode for e in run.finished] == [0]
    run.tracker.poll(run.t + 11 * STEP_NS)
    assert [e.episode for e in run.finished] == [0, 1]


# -- what the recorder subscribes to and how it is configured ----------------------------------


def test_the_recorded_topics_come_from_the_contract():
    # The parameter file names no topic: the contract's table is the one list.
    assert load_defaults("grasp_bag", "record.yaml")["topics"] == []
    recorded = [e.name for e in contract.ENDPOINTS if e.recorded]
    assert record_parameters()["topics"].default == recorded
    assert list(DEFAULT_TOPICS) == recorded
    command, image = environment_topics(["command", "camera/color/image_raw"])
    assert (command.type, command.qos) == (ArmCommand, contract.CONTROL_QOS)
    assert (image.type, image.qos) == (Image, contract.SENSOR_QOS)
    # The learner's own topics are followed once, in its namespace, not per environment.
    with pytest.raises(ValueError, match=r"unknown topics \['odometry', 'episode_events'\]"):
        environment_topics(["odometry", "episode_events", "command"])


def test_every_record_parameter_is_described_and_every_number_ranged():
    parameters = record_parameters()
    assert set(parameters) == set(load_defaults("grasp_bag", "record.yaml"))
    for info in parameters.values():
        descriptor = info.descriptor(read_only=True)
        assert descriptor.description == info.description and len(info.description) > 20
        assert descriptor.read_only
        if isinstance(info.default, int | float) and not isinstance(info.default, bool):
            assert descriptor.integer_range or descriptor.floating_point_range, info.name
    every_n = parameters["every_n"].descriptor().integer_range[0]
    assert (every_n.from_value, every_n.to_value) == (1, 2**63 - 1)
    flush = parameters["flush_period"].descriptor().floating_point_range[0]
    assert 0.0 < flush.from_value <= parameters["flush_period"].default
    assert parameters["max_episodes_per_file"].description.startswith("Start a new file")


def test_a_message_recorded_with_another_layout_is_refused_not_misread():
    from grasp_bag.storage.definitions import check_definition

    current = message_definition("grasp_msgs/msg/GoalObservation")
    # Comments and spacing may differ (another checkout, another tool): the layout is the same.
    check_definition("grasp_msgs/msg/GoalObservation", current.replace("#", "#  changed: "))
    check_definition("grasp_msgs/msg/GoalObservation", "")  # no ros2msg schema: nothing to check
    older = current.replace("bool damaged\n", "", 1)  # before soft objects
    with pytest.raises(BagError, match="another definition"):
        check_definition("grasp_msgs/msg/GoalObservation", older)
    message = BagMessage(
        "/observation", "grasp_msgs/msg/GoalObservation", 0, 0, b"\x00" * 8, definition=older
    )
    with pytest.raises(BagError, match="another definition"):
        message.deserialize()
