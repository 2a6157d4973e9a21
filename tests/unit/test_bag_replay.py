"""Replaying bags without DDS: the play scheduler and selection, inspect's table and PNG strip."""

from __future__ import annotations

import argparse
import io
import re
import warnings
from pathlib import Path

import mcap.reader
import numpy as np
import pytest
from mcap.writer import Writer
from PIL import Image as PILImage
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.serialization import serialize_message
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from sensor_msgs.msg import Image

from grasp_bag import (
    BagError,
    BagMessage,
    BagWarning,
    BagWriter,
    EpisodeInfo,
    qos_dict,
    read_messages,
)
from grasp_bag import inspect as bag_inspect
from grasp_bag.episodes import topic_of
from grasp_bag.images import PNG_SIGNATURE
from grasp_bag.transport import play as bag_play
from grasp_interface import contract
from grasp_interface.messages import depth_from_image, rgb_from_image
from grasp_msgs.msg import EpisodeEvent, GoalObservation

ROOT = Path(__file__).resolve().parents[2]
T0 = 1_700_000_000_000_000_000
STEP_NS = 40_000_000
FRAME = (6, 8)  # height, width


def _typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((ROOT / "ros2_ws" / "src" / "grasp_msgs" / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"grasp_msgs/msg/{path.stem}"))
    store.register(types)
    return store


TYPESTORE = _typestore()


def cdr(msg, type_name: str) -> bytes:
    """The CDR of ``msg`` as a subscription receives it over DDS, and the recorder stores it.

    ``serialize_message`` reports rmw's size estimate as the length, so its bytes can end in a few
    words of uninitialised buffer: cut them, then pad with zeros to whole 4-byte words, as the
    RTPS payload is.
    """
    raw = serialize_message(msg)
    definition = TYPESTORE.get_msgdef(type_name)
    _, end = definition.deserialize_cdr_le(raw[4:], 0, definition.cls, TYPESTORE)
    exact = raw[: 4 + end]
    return exact + bytes(-len(exact) % 4)


def observation(env: str, episode: int, step: int) -> GoalObservation:
    msg = GoalObservation(episode=episode, step=step, command_seq=step, reward=-1.0)
    msg.header.stamp.sec = step
    msg.header.frame_id = env
    msg.observation = [0.1 * step + episode] * 6
    msg.achieved_goal = [0.2] * 3
    msg.desired_goal = [0.3] * 3
    return msg


def frame_pixels(episode: int, step: int) -> np.ndarray:
    height, width = FRAME
    values = (np.arange(height * width * 3) + 17 * step + 101 * episode) % 251
    return values.astype(np.uint8).reshape(height, width, 3)


def image(episode: int, step: int, encoding: str = "rgb8") -> Image:
    height, width = FRAME
    pixels = frame_pixels(episode, step)
    if encoding == "bgr8":
        pixels = pixels[..., ::-1]
    # Rows padded beyond 3 * width, as some drivers send them.
    rows = np.zeros((height, 3 * width + 4), dtype=np.uint8)
    rows[:, : 3 * width] = pixels.reshape(height, 3 * width)
    return Image(
        height=height, width=width, encoding=encoding, step=3 * width + 4, data=rows.tobytes()
    )


def event(kind: int, env: str, episode: int) -> EpisodeEvent:
    msg = EpisodeEvent(
        event=kind, phase=0, episode=episode, env_namespace=env, task="reach", seed=3
    )
    if kind == EpisodeEvent.EVENT_END:
        msg.steps, msg.episode_return, msg.is_success = 4, -1.5 - episode, episode % 2 == 0
    return msg


TOPIC_TYPES = {
    "observation": ("grasp_msgs/msg/GoalObservation", contract.CONTROL_QOS),
    "camera/color/image_raw": ("sensor_msgs/msg/Image", contract.SENSOR_QOS),
}


def write_bag(
    directory: Path,
    episodes: int = 3,
    steps: int = 4,
    envs: tuple[str, ...] = ("env0",),
    close: bool = True,
) -> list[EpisodeInfo]:
    """A bag like the recorder writes: per episode and environment, a START event, observations
    and camera frames every step, an END event, and the episode's record.

    Environments run side by side, 1 ms apart; an episode lasts ``steps + 1`` steps of 40 ms.
    """
    writer = BagWriter(directory, manifest={"task": "reach", "seed": 3})
    for env in envs:
        for name, (type_name, qos) in TOPIC_TYPES.items():
            writer.add_topic(f"/{env}/{name}", type_name, qos=qos)
    writer.add_topic("/episode_events", "grasp_msgs/msg/EpisodeEvent", qos=contract.EVENT_QOS)
    infos = []
    t = T0
    for episode in range(episodes):
        starts = {}
        for i, env in enumerate(envs):
            starts[env] = t + i * 1_000_000
            start = cdr(
                event(EpisodeEvent.EVENT_START, env, episode), "grasp_msgs/msg/EpisodeEvent"
            )
            writer.write("/episode_events", start, starts[env])
        for step in range(steps + 1):
            t += STEP_NS
            for i, env in enumerate(envs):
                at = t + i * 1_000_000
                obs = cdr(observation(env, episode, step), "grasp_msgs/msg/GoalObservation")
                writer.write(f"/{env}/observation", obs, at, at - 1000, step)
                frame = cdr(image(episode, step), "sensor_msgs/msg/Image")
                writer.write(f"/{env}/camera/color/image_raw", frame, at + 10)
        for i, env in enumerate(envs):
            end = t + i * 1_000_000 + 20
            data = cdr(event(EpisodeEvent.EVENT_END, env, episode), "grasp_msgs/msg/EpisodeEvent")
            writer.write("/episode_events", data, end)
        # As the recorder's periodic flush: each episode's chunks reach the file before its
        # record, so a cut-off file holds whole episodes up to the cut.
        writer.flush()
        for i, env in enumerate(envs):
            end = t + i * 1_000_000 + 20
            info = EpisodeInfo(
                env, episode, "train", "reach", 3, starts[env], end, steps,
                -1.5 - episode, episode % 2 == 0,
            )  # fmt: skip
            infos.append(writer.add_episode(info))
        t += STEP_NS
    if close:
        writer.close()
    return infos


@pytest.fixture
def bag(tmp_path) -> Path:
    write_bag(tmp_path / "bag")
    return tmp_path / "bag"


@pytest.fixture
def two_envs(tmp_path) -> Path:
    write_bag(tmp_path / "two", envs=("env0", "env1"))
    return tmp_path / "two"


class FakeClock:
    """Monotonic time that only sleeping advances; so playback is checked without waiting."""

    def __init__(self) -> None:
        self.t = 100.0
        self.sleeps: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        assert seconds >= 0
        self.sleeps.append(seconds)
        self.t += seconds


def _play(plan, rate, loop=False, stop=None, **options):
    clock = FakeClock()
    published: list[tuple[float, BagMessage]] = []
    stats = bag_play.play(
        plan.messages,
        lambda m: published.append((clock.now(), m)),
        rate=rate,
        loop=loop,
        stop=(lambda: stop(published)) if stop else None,
        now=clock.now,
        sleep=clock.sleep,
        **options,
    )
    return stats, published, clock


# -- the scheduler ------------------------------------------------------------------------------


def test_plays_every_message_in_log_time_order_at_recorded_speed(bag):
    expected = list(read_messages(bag))
    stats, published, clock = _play(bag_play.plan_playback(bag), rate=1.0)
    assert [m for _, m in published] == expected
    assert [m.log_time_ns for _, m in published] == sorted(m.log_time_ns for m in expected)
    assert stats.published == len(expected) and stats.passes == 1 and not stats.stopped
    start = published[0][0]
    for at, message in published:
        assert at - start == pytest.approx((message.log_time_ns - T0) / 1e9, abs=1e-9)
    assert max(clock.sleeps) <= bag_play.MAX_SLEEP_S


@pytest.mark.parametrize("rate", [2.0, 0.5])
def test_the_rate_scales_the_gaps(bag, rate):
    _, published, _ = _play(bag_play.plan_playback(bag), rate=rate)
    start = published[0][0]
    for at, message in published:
        assert at - start == pytest.approx((message.log_time_ns - T0) / 1e9 / rate, abs=1e-9)


@pytest.mark.parametrize("rate", [0, None])
def test_rate_zero_plays_as_fast_as_possible(bag, rate):
    stats, published, clock = _play(bag_play.plan_playback(bag), rate=rate)
    assert clock.sleeps == []
    assert [m for _, m in published] == list(read_messages(bag))


def test_loop_repeats_until_stopped_and_restarts_the_timing(bag):
    once = list(read_messages(bag))
    n = len(once)
    stats, published, _ = _play(
        bag_play.plan_playback(bag), rate=1.0, loop=True, stop=lambda done: len(done) >= 2 * n + 5
    )
    assert stats.stopped and stats.passes == 3 and stats.published == 2 * n + 5
    assert [m for _, m in published] == once + once + once[:5]
    span = (once[-1].log_time_ns - once[0].log_time_ns) / 1e9
    # The second pass starts right where the first ended, paced like it.
    assert published[n][0] - published[0][0] == pytest.approx(span, abs=1e-9)
    assert published[n + 4][0] - published[n][0] == pytest.approx(
        (once[4].log_time_ns - once[0].log_time_ns) / 1e9, abs=1e-9
    )


def test_a_stop_request_ends_a_wait_promptly():
    messages = [
        BagMessage("/a", "std_msgs/msg/String", T0, T0, b""),
        BagMessage("/a", "std_msgs/msg/String", T0 + 3_600 * 10**9, T0, b""),  # an hour later
    ]
    clock = FakeClock()
    published = []
    start = clock.now()
    stats = bag_play.play(
        lambda: messages,
        published.append,
        stop=lambda: clock.now() - start > 1.0,
        now=clock.now,
        sleep=clock.sleep,
    )
    assert stats.stopped and published == messages[:1]
    assert clock.now() - start <= 1.0 + bag_play.MAX_SLEEP_S + 1e-9


def test_the_clock_follows_bag_time_between_messages():
    messages = [
        BagMessage("/a", "std_msgs/msg/String", T0, T0, b""),
        BagMessage("/a", "std_msgs/msg/String", T0 + 10**9, T0, b""),
    ]
    clock = FakeClock()
    ticks: list[tuple[float, int]] = []
    bag_play.play(
        lambda: messages,
        lambda m: None,
        rate=2.0,
        on_clock=lambda ns: ticks.append((clock.now(), ns)),
        clock_period_s=0.1,
        now=clock.now,
        sleep=clock.sleep,
    )
    times = [ns for _, ns in ticks]
    assert times[0] == T0 and times[-1] == T0 + 10**9
    assert times == sorted(times) and len(ticks) >= 5  # 0.5 s of waiting at 10 Hz
    for wall, ns in ticks:  # bag time runs at twice the wall clock
        assert ns - T0 == pytest.approx((wall - ticks[0][0]) * 2.0 * 1e9, abs=1e3)


def test_bad_rates_are_refused(bag):
    with pytest.raises(ValueError, match="rate"):
        bag_play.play(lambda: [], print, rate=-1.0)
    parser = argparse.ArgumentParser()
    bag_play.add_arguments(parser)
    with pytest.raises(SystemExit):
        parser.parse_args([str(bag), "--rate", "-2"])
    with pytest.raises(SystemExit):
        parser.parse_args([str(bag), "--prefix", "my replay"])
    args = parser.parse_args([str(bag), "--rate", "0", "--loop", "--clock", "--episode", "1"])
    assert (args.rate, args.loop, args.clock, args.episode) == (0.0, True, 40.0, 1)
    args = parser.parse_args([str(bag), "--prefix", "replay/", "--clock", "10"])
    assert (args.prefix, args.clock) == ("/replay", 10.0)


# -- what is played -----------------------------------------------------------------------------


def test_topic_selection(bag):
    plan = bag_play.plan_playback(bag, topics=["/env0/observation", "episode_events"])
    assert [t.name for t in plan.topics] == ["/env0/observation", "/episode_events"]
    played = list(plan.messages())
    assert {m.topic for m in played} == {"/env0/observation", "/episode_events"}
    assert len(played) == 3 * (5 + 2)
    with pytest.raises(BagError, match=rf"{bag}: no topic /env0/depth"):
        bag_play.plan_playback(bag, topics=["/env0/depth"])


def test_episode_selection_plays_its_window_only(bag):
    plan = bag_play.plan_playback(bag, episode=1)
    assert plan.episode is not None and plan.episode.episode == 1
    played = list(plan.messages())
    observations = [m.deserialize() for m in played if m.topic == "/env0/observation"]
    assert [(o.episode, o.step) for o in observations] == [(1, s) for s in range(5)]
    events = [m.deserialize() for m in played if m.topic == "/episode_events"]
    assert [(e.event, e.episode) for e in events] == [(0, 1), (1, 1)]
    assert sum(m.topic.endswith("image_raw") for m in played) == 5
    assert played[0].log_time_ns == plan.episode.start_ns
    assert played[-1].log_time_ns == plan.episode.end_ns

    offset = bag_play.plan_playback(bag, episode=1, start_offset_s=0.1)
    skipped = list(offset.messages())
    assert skipped == [m for m in played if m.log_time_ns >= plan.episode.start_ns + 10**8]

    with pytest.raises(BagError, match=r"no episode 7 \(recorded: env0 #0, env0 #1, env0 #2\)"):
        bag_play.plan_playback(bag, episode=7)


def test_an_environment_plays_its_own_topics_and_events(two_envs):
    with pytest.raises(BagError, match="episode 1 was recorded for environments env0, env1"):
        bag_play.plan_playback(two_envs, episode=1)
    plan = bag_play.plan_playback(two_envs, episode=1, env_namespace="/env1")
    assert {t.name for t in plan.topics} == {
        "/env1/observation",
        "/env1/camera/color/image_raw",
        "/episode_events",
    }
    played = list(plan.messages())
    events = [m.deserialize() for m in played if m.topic == "/episode_events"]
    assert [(e.env_namespace, e.episode, e.event) for e in events] == [
        ("env1", 1, 0),
        ("env1", 1, 1),
    ]
    frames = [m.deserialize() for m in played if m.topic == "/env1/observation"]
    assert {o.header.frame_id for o in frames} == {"env1"} and len(frames) == 5

    whole = bag_play.plan_playback(two_envs, env_namespace="env0")
    assert all(not m.topic.startswith("/env1/") for m in whole.messages())
    with pytest.raises(BagError, match="no topic or episode of environment 'env5'"):
        bag_play.plan_playback(two_envs, env_namespace="env5")


def test_recorded_qos_is_offered_again():
    profiles = [
        contract.CONTROL_QOS,
        contract.STATE_QOS,
        contract.SENSOR_QOS,
        contract.EVENT_QOS,
        contract.LATCHED_QOS,
    ]
    for profile in profiles:
        assert bag_play.playback_qos([qos_dict(profile)]) == profile
    # As rosbag2 writes them: infinite durations as int64 nanoseconds, policies by name.
    rosbag2 = {
        "history": "keep_last", "depth": 5, "reliability": "best_effort",
        "durability": "transient_local", "deadline": {"sec": 9223372036, "nsec": 854775807},
        "lifespan": {"sec": 9223372036, "nsec": 854775807}, "liveliness": "automatic",
        "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
        "avoid_ros_namespace_conventions": False,
    }  # fmt: skip
    qos = bag_play.playback_qos([rosbag2])
    assert (qos.history, qos.depth, qos.reliability, qos.durability) == (
        HistoryPolicy.KEEP_LAST,
        5,
        ReliabilityPolicy.BEST_EFFORT,
        DurabilityPolicy.TRANSIENT_LOCAL,
    )
    assert bag_play.playback_qos([]) == QoSProfile(depth=10)
    merged = bag_play.playback_qos([qos_dict(qos_profile_sensor_data), rosbag2])
    assert merged.durability == DurabilityPolicy.TRANSIENT_LOCAL and merged.depth == 5
    assert bag_play.qos_from_dict({"history": 1, "reliability": "nonsense"}).reliability == (
        ReliabilityPolicy.RELIABLE
    )


# -- inspect ------------------------------------------------------------------------------------


def test_the_episode_table(two_envs, capsys):
    rows = bag_inspect.episode_table(two_envs)
    assert [(r.env_namespace, r.episode) for r in rows] == [
        (env, e) for e in range(3) for env in ("env0", "env1")
    ]
    for row in rows:
        assert (row.task, row.steps, row.phase, row.seed) == ("reach", 4, "train", 3)
        assert row.episode_return == -1.5 - row.episode
        assert row.is_success == (row.episode % 2 == 0)
        assert row.duration_s == pytest.approx((5 * STEP_NS + 20) / 1e9)
        assert row.complete and row.file == "two_0.mcap"
    only = bag_inspect.episode_table(two_envs, env_namespace="/env1", episode=2)
    assert [(r.env_namespace, r.episode) for r in only] == [("env1", 2)]

    args = argparse.Namespace(
        path=str(two_envs), env="env0", episode=None, png=None, every=4, topic=None
    )
    assert bag_inspect.run(args) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == [
        "env", "episode", "phase", "task", "seed", "steps", "return", "success", "duration",
        "file",
    ]  # fmt: skip
    assert lines[2].split() == [
        "env0",
        "0",
        "train",
        "reach",
        "3",
        "4",
        "-1.50",
        "yes",
        "0.200",
        "s",
        "two_0.mcap",
    ]
    assert lines[3].split()[:8] == ["env0", "1", "train", "reach", "3", "4", "-2.50", "no"]
    assert lines[-1] == "3 episodes, 2 successful (67 %), mean return -2.50"


def _decode_png(data: bytes) -> np.ndarray:
    """An 8-bit RGB PNG as an (H, W, 3) array; Pillow checks every chunk's CRC on the way."""
    assert data[:8] == PNG_SIGNATURE
    with PILImage.open(io.BytesIO(data)) as png:
        assert (png.format, png.mode) == ("PNG", "RGB")
        return np.asarray(png)


@pytest.mark.parametrize("every", [1, 2, 4])
def test_the_png_strip_holds_every_nth_frame_of_the_episode(bag, tmp_path, every):
    (episode,) = bag_inspect.list_episodes(bag, episode=1)
    png = tmp_path / "strip.png"
    strip = bag_inspect.render_strip(bag, episode, png, every=every)
    chosen = list(range(0, 5, every))
    assert (strip.frames, strip.total) == (len(chosen), 5)
    pixels = _decode_png(png.read_bytes())
    height, width = FRAME
    assert pixels.shape == (height, len(chosen) * width + 2 * (len(chosen) - 1), 3)
    assert (strip.height, strip.width) == pixels.shape[:2]
    for i, step in enumerate(chosen):
        x = i * (width + 2)
        np.testing.assert_array_equal(pixels[:, x : x + width], frame_pixels(1, step))


def test_inspect_command_renders_a_strip(two_envs, tmp_path, capsys):
    png = tmp_path / "out.png"
    args = argparse.Namespace(
        path=str(two_envs), env="env1", episode=2, png=str(png), every=2, topic=None
    )
    assert bag_inspect.run(args) == 0
    out = capsys.readouterr().out
    assert f"saved 3 of 5 frames of episode 2 (env1) to {png}" in out
    assert _decode_png(png.read_bytes()).shape == (6, 3 * 8 + 2 * 2, 3)
    args.env = None  # episode 2 of which environment?
    assert bag_inspect.run(args) == 2
    assert "choose one with --env" in capsys.readouterr().err
    args.env, args.topic = "env1", "/env1/observation"
    assert bag_inspect.run(args) == 2
    err = capsys.readouterr().err
    assert "holds grasp_msgs/msg/GoalObservation, not images" in err


def test_image_decoding():
    rgb = rgb_from_image(image(0, 1))
    np.testing.assert_array_equal(rgb, frame_pixels(0, 1))
    np.testing.assert_array_equal(rgb_from_image(image(0, 1, "bgr8")), rgb)
    with pytest.raises(ValueError, match="'32FC1' image"):
        rgb_from_image(Image(height=1, width=1, encoding="32FC1", step=4, data=b"...."))
    with pytest.raises(ValueError, match="malformed"):
        rgb_from_image(Image(height=2, width=2, encoding="rgb8", step=6, data=b"\x00"))


def test_depth_decoding_in_either_byte_order():
    depth = np.array([[0.5, 1.25, 3.0], [np.inf, 0.75, 2.0]], dtype=np.float32)
    for order, big in (("<f4", False), (">f4", True)):
        msg = Image(height=2, width=3, encoding="32FC1", is_bigendian=big, step=12)
        msg.data = depth.astype(order).tobytes()
        np.testing.assert_array_equal(depth_from_image(msg), depth)
    padded = Image(height=2, width=3, encoding="32FC1", step=16)  # rows padded to 16 bytes
    padded.data = np.pad(depth, ((0, 0), (0, 1))).astype("<f4").tobytes()
    np.testing.assert_array_equal(depth_from_image(padded), depth)
    with pytest.raises(ValueError, match="'rgb8' depth image"):
        depth_from_image(Image(height=1, width=1, encoding="rgb8", step=3, data=b"..."))
    with pytest.raises(ValueError, match="malformed"):
        depth_from_image(Image(height=2, width=2, encoding="32FC1", step=8, data=b"\x00"))


def test_camera_topics_are_absolute_under_the_environment_namespace():
    assert bag_inspect.camera_topic("env1") == "/env1/camera/color/image_raw"
    assert bag_inspect.camera_topic("/env1") == "/env1/camera/color/image_raw"
    assert bag_inspect.camera_topic("") == "/camera/color/image_raw"
    assert topic_of("env0", "observation") == "/env0/observation"
    assert topic_of("", "command") == "/command"


# -- bad input ----------------------------------------------------------------------------------


def _foreign_mcap(path: Path) -> None:
    with path.open("wb") as stream:
        writer = Writer(stream)
        writer.start(profile="x-telemetry", library="test")
        schema = writer.register_schema("foo", "jsonschema", b"{}")
        channel = writer.register_channel("/foo", "json", schema)
        writer.add_message(channel, T0, b"{}", T0)
        writer.finish()


def _commands(path: Path, png: Path | None = None):
    inspect_args = argparse.Namespace(
        path=str(path), env=None, episode=None, png=png and str(png), every=4, topic=None
    )
    play_args = argparse.Namespace(
        path=str(path), topics=None, env=None, episode=None, start_offset=0.0, rate=0.0,
        loop=False, prefix="", clock=None, wait_for_subscribers=0.0,
    )  # fmt: skip
    return [(bag_inspect.run, inspect_args), (bag_play.run, play_args)]


def test_bad_files_give_one_line_naming_the_file(tmp_path, capsys):
    text = tmp_path / "notes.mcap"
    text.write_text("not a bag at all")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    foreign = tmp_path / "telemetry.mcap"
    _foreign_mcap(foreign)
    header_only = tmp_path / "cut.mcap"
    header_only.write_bytes(b"\x89MCAP0\r\n\x01\x05")
    cases = [
        (tmp_path / "missing", "no such file or directory"),
        (text, "not an MCAP file (wrong magic bytes)"),
        (empty, "empty file"),
        (foreign, "MCAP profile 'x-telemetry': not a ROS 2 bag (expected 'ros2')"),
        (header_only, "MCAP file cut off inside its header"),
    ]
    for path, problem in cases:
        for call in (
            bag_inspect.episode_table,
            bag_play.plan_playback,
            lambda p: bag_inspect.render_strip(p, EpisodeInfo("", 0, "train", "", 0, 0, 0), "x"),
        ):
            with pytest.raises(BagError, match=re.escape(problem)) as error:
                call(path)
            assert str(error.value).startswith(f"{path}: ")
        for run, args in _commands(path):
            assert run(args) == 2
            captured = capsys.readouterr()
            assert captured.err.strip() == f"bag: {path}: {problem}"
            assert "Traceback" not in captured.err + captured.out


def test_a_bag_without_frames_or_episodes_says_so(tmp_path, capsys):
    directory = tmp_path / "plain"
    with BagWriter(directory) as writer:
        writer.add_topic("/env0/observation", "grasp_msgs/msg/GoalObservation")
        writer.write(
            "/env0/observation",
            cdr(observation("env0", 0, 0), "grasp_msgs/msg/GoalObservation"),
            T0,
        )
    for run, args in _commands(directory, png=tmp_path / "x.png"):
        if run is bag_inspect.run:
            assert run(args) == 2
            captured = capsys.readouterr()
            assert captured.out.startswith("no episodes recorded")
            assert captured.err.strip() == f"bag: {directory}: no episode to render"
    (episode,) = [EpisodeInfo("env0", 0, "train", "reach", 0, T0, T0)]
    with pytest.raises(BagError, match=r"no camera frames on '/env0/camera/color/image_raw'"):
        bag_inspect.render_strip(directory, episode, tmp_path / "x.png")


def test_a_cut_off_recording_yields_what_it_can_with_a_warning(tmp_path, capsys):
    directory = tmp_path / "live"
    write_bag(directory, episodes=3, close=False)  # still recording: no summary yet
    (file,) = directory.glob("*.mcap")
    data = file.read_bytes()
    file.write_bytes(data[: int(len(data) * 0.8)])  # and then killed mid-write
    with pytest.warns(BagWarning, match="no index"):
        rows = bag_inspect.episode_table(directory)
    assert 1 <= len(rows) < 3 and [r.episode for r in rows] == list(range(len(rows)))

    with pytest.warns(BagWarning, match="no index"):
        plan = bag_play.plan_playback(directory)
    with pytest.warns(BagWarning):
        _, published, _ = _play(plan, rate=1.0)
    observations = [m.deserialize() for _, m in published if m.topic == "/env0/observation"]
    assert 5 <= len(observations) < 15
    assert [(o.episode, o.step) for o in observations] == [
        (i // 5, i % 5) for i in range(len(observations))
    ]

    warned: list[str] = []
    args = _commands(directory)[0][1]
    assert bag_inspect.run(args, warned.append) == 0
    assert any("no index" in w and str(file) in w for w in warned)
    assert "episode" in capsys.readouterr().out


def test_a_damaged_chunk_skips_its_frames_with_a_warning(bag, tmp_path):
    path = bag / "bag_0.mcap"
    with path.open("rb") as stream:
        summary = mcap.reader.make_reader(stream).get_summary()
    images = {i for i, c in summary.channels.items() if c.topic.endswith("image_raw")}
    chunk = next(c for c in summary.chunk_indexes if set(c.message_index_offsets) & images)
    data = bytearray(path.read_bytes())
    middle = chunk.chunk_start_offset + chunk.chunk_length // 2
    data[middle : middle + 16] = bytes(16)
    path.write_bytes(bytes(data))
    (episode,) = bag_inspect.list_episodes(bag, episode=0)
    with pytest.warns(BagWarning, match=f"{path}: chunk at byte {chunk.chunk_start_offset}"):
        frames = bag_inspect.episode_frames(bag, episode)
    assert len(frames) < 5
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the other topics are intact
        observations = list(read_messages(bag, ["/env0/observation"]))
    assert len(observations) == 15
