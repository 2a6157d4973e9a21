"""The `record` node next to real sim and learner processes; a recorder killed mid-run."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import mcap.reader
import numpy as np
import pytest
import rclpy
from rcl_interfaces.srv import DescribeParameters, GetParameters
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from grasp_bag import read_episodes, read_manifest, read_messages
from grasp_bag.transport.record import record_parameters
from grasp_interface import contract
from grasp_learner.events import EpisodeEvents, publish_manifest
from grasp_learner.ros_env import RosVecEnv
from grasp_msgs.msg import GoalObservation
from grasp_msgs.srv import GetTaskSpec
from tests.conftest import ROOT, executable
from tests.ros.queries import ask

pytestmark = pytest.mark.ros

SHORT = ["-p", "n_epochs:=1", "-p", "n_cycles:=2", "-p", "n_batches:=2",
         "-p", "n_test_rollouts:=3", "-p", "seed:=5"]  # fmt: skip
CAMERA = ["-p", "camera_rate:=25.0", "-p", "camera_width:=32", "-p", "camera_height:=24"]
SIM_TOPICS = ["observation", "joint_states", "tactile", "object_pose", "goal_pose", "episode"]


def _typestore():
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted((ROOT / "ros2_ws" / "src" / "grasp_msgs" / "msg").glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(), f"grasp_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def _rosbags_read(path: Path) -> list[tuple[str, int, object]]:
    store = _typestore()
    with Reader(path) as reader:
        return [
            (c.topic, t, store.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages()
        ]


def _wait_for_subscriptions(node, topics: list[str], count: int, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while any(node.count_subscribers(topic) < count for topic in topics):
        assert time.monotonic() < deadline, f"nothing subscribed to {topics}"
        time.sleep(0.05)


def _start_recorder(start_node, rclpy_node, *params: str, prefix: str = "", count: int = 1):
    """Start a recorder and wait until the graph shows its subscriptions (``count`` recorders)."""
    recorder = start_node("grasp_bag", "record", "--ros-args", *params)
    recorder.wait_for_output("recording", timeout=60.0)
    topics = [f"{prefix}/{name}" for name in SIM_TOPICS] + ["/episode_events"]
    _wait_for_subscriptions(rclpy_node, topics, count)
    return recorder


@pytest.mark.filterwarnings("error::grasp_bag.BagWarning")  # a stopped recorder's bag
def test_records_the_episodes_of_a_training_run(start_node, rclpy_node, tmp_path):
    start_node("grasp_sim", "sim_node", "--ros-args", *CAMERA)
    everything = _start_recorder(start_node, rclpy_node)
    evaluation = _start_recorder(
        start_node, rclpy_node, "-p", "episodes:=eval", "-p", f"output_dir:={tmp_path / 'eval'}",
        "-p", "bag_name:=eval", "-p", "max_episodes_per_file:=1", "-r", "__node:=eval_recorder",
        count=2,
    )  # fmt: skip
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *SHORT, "-p", f"runs_dir:={tmp_path / 'runs'}",
        "-p", "recorders:=2",
    )  # fmt: skip
    assert learner.popen.wait(timeout=300) == 0, learner.output()
    assert "waiting for 2 recorder(s)" in learner.output()
    time.sleep(1.0)  # the last summaries and events in flight
    for recorder in (everything, evaluation):
        assert recorder.stop() == 0, recorder.output()
        assert "Traceback" not in recorder.output()

    (run_dir,) = (tmp_path / "runs").iterdir()
    (bag,) = (run_dir / "bags").iterdir()  # by default under the run the manifest names
    manifest = read_manifest(bag)
    assert manifest == {**json.loads((run_dir / "manifest.json").read_text()), **manifest}
    assert manifest["run_dir"] == str(run_dir.resolve()) and manifest["seed"] == 5

    episodes = read_episodes(bag)
    assert [e.phase for e in episodes] == ["train"] * 4 + ["eval"] * 3
    assert [e.episode for e in episodes] == list(range(7))
    assert all(e.complete and e.steps == 50 and e.task == "reach" for e in episodes)
    for episode in episodes:
        inside = list(read_messages(bag, start_ns=episode.start_ns, end_ns=episode.end_ns + 1))
        observations = [m.deserialize() for m in inside if m.topic == "/observation"]
        # From the reset's observation (step 0) to the last step's, nothing of other episodes.
        assert [o.step for o in observations] == list(range(51))
        assert len({o.episode for o in observations}) == 1
        topics = [m.topic for m in inside]
        assert topics.count("/command") == 50 and topics.count("/joint_states") == 51
        assert topics.count("/episode") == 1 and topics.count("/episode_events") == 2
        assert "/camera/color/image_raw" in topics and "/camera/depth/camera_info" in topics

    # rosbags, knowing only Jazzy's types and our .msg files, reads every message.
    read = _rosbags_read(bag)
    assert len(read) == sum(1 for _ in read_messages(bag))
    assert all(isinstance(m.step, int) for topic, _, m in read if topic == "/observation")
    (mcap_file,) = bag.glob("*.mcap")
    with mcap_file.open("rb") as stream:
        summary = mcap.reader.make_reader(stream).get_summary()
    images = {i for i, c in summary.channels.items() if c.topic.endswith("image_raw")}
    for chunk in summary.chunk_indexes:  # image chunks hold one image topic and nothing else
        channels = set(chunk.message_index_offsets)
        assert len(channels) == 1 or not channels & images

    eval_bag = tmp_path / "eval" / "eval"
    assert [(e.phase, e.episode) for e in read_episodes(eval_bag)] == [
        ("eval", i) for i in (4, 5, 6)
    ]
    files = sorted(eval_bag.glob("*.mcap"))
    assert len(files) == 3 and all(read_manifest(f)["seed"] == 5 for f in files)

    info = subprocess.run(
        [str(executable("grasp_bag", "bag")), "info", str(bag)],
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert info.returncode == 0, info.stderr
    assert "Episodes:   7" in info.stdout and "/observation" in info.stdout


def test_the_recorder_follows_episodes_once_it_has_matched_the_environments(
    start_node, rclpy_node, tmp_path
):
    recorder = start_node(
        "grasp_bag", "record", "--ros-args", "-p", "env_namespaces:=[env3]",
        "-p", f"output_dir:={tmp_path}",
    )  # fmt: skip
    recorder.wait_for_output("recording", timeout=60.0)
    _wait_for_subscriptions(rclpy_node, ["/env3/observation", "/run_manifest"], 1)
    time.sleep(2.0)  # no environment yet: no episode events
    assert rclpy_node.count_subscribers("/episode_events") == 0

    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env3")
    recorder.wait_for_output("matched the publishers of environment(s) ['env3']", timeout=60.0)
    _wait_for_subscriptions(rclpy_node, ["/episode_events"], 1)
    # With the sim there but no recorder for it, the learner stops before its run begins.
    assert recorder.stop() == 0, recorder.output()
    learner = start_node(
        "grasp_learner", "train", "--ros-args", *SHORT, "-p", "env_namespaces:=[env3]",
        "-p", f"runs_dir:={tmp_path / 'runs'}", "-p", "recorders:=1",
        "-p", "connect_timeout:=4.0",
    )  # fmt: skip
    assert learner.popen.wait(timeout=120) == 1, learner.output()
    out = learner.output()
    assert "1 recorder(s) expected" in out and "recorders:=0" in out and "Traceback" not in out
    assert not (tmp_path / "runs").exists()


def test_the_recorder_follows_episodes_only_once_the_environments_have_answered(
    start_node, rclpy_node, tmp_path
):
    """Its own matches say only that it knows the publishers; an environment's answer to
    get_task_spec, asked after the recorder subscribed, says the environment knows it too."""
    observations = contract.create_publisher(rclpy_node, contract.OBSERVATION, "/env4")
    recorder = start_node(
        "grasp_bag", "record", "--ros-args", "-p", "env_namespaces:=[env4]",
        "-p", "topics:=[observation]", "-p", f"output_dir:={tmp_path}",
    )  # fmt: skip
    recorder.wait_for_output("recording", timeout=60.0)
    deadline = time.monotonic() + 30.0
    while observations.get_subscription_count() < 1:
        assert time.monotonic() < deadline, "the recorder never subscribed to /env4/observation"
        time.sleep(0.05)
    time.sleep(3.0)  # matched both ways, but no environment answers get_task_spec
    assert rclpy_node.count_subscribers("/episode_events") == 0

    asked = []
    rclpy_node.create_service(
        GetTaskSpec, "/env4/get_task_spec", lambda request, response: asked.append(1) or response
    )
    deadline = time.monotonic() + 30.0
    while rclpy_node.count_subscribers("/episode_events") < 1:
        assert time.monotonic() < deadline, recorder.output()
        rclpy.spin_once(rclpy_node, timeout_sec=0.05)
    assert asked
    recorder.wait_for_output("matched the publishers of environment(s) ['env4']", timeout=10.0)
    assert recorder.stop() == 0, recorder.output()
    assert "did not answer" not in recorder.output()


def test_a_killed_recorder_loses_at_most_a_second(start_node, rclpy_node, tmp_path):
    start_node("grasp_sim", "sim_node", "--ros-args", "-r", "__ns:=/env0")
    manifest_publisher = publish_manifest(
        rclpy_node, {"task": "reach", "run_dir": str(tmp_path), "observation_frame": "panda_link0"}
    )
    recorder = _start_recorder(
        start_node, rclpy_node, "-p", "env_namespaces:=[env0]", "-p", "bag_name:=crash",
        prefix="/env0",
    )  # fmt: skip
    recorder.wait_for_output("recording to", timeout=30.0)  # the manifest arrived
    env = RosVecEnv(rclpy_node, ["env0"], connect_timeout=30.0)
    events = EpisodeEvents(rclpy_node, ["env0"], "reach")
    rng = np.random.default_rng(0)
    received: dict[tuple[int, int], int] = {}  # (sim episode, step) -> when the driver had it
    ended: dict[int, int] = {}  # learner's episode -> when its END went out
    started = time.monotonic()
    killed_at = None
    cut_episode = None
    resets = 0
    while killed_at is None or time.time_ns() - killed_at < 300_000_000:
        seeds = [int(rng.integers(1 << 30))]
        env.reset(seeds)
        resets += 1
        received[(resets, 0)] = time.time_ns()
        events.episode_started(False, seeds)
        for step in range(1, 51):
            env.step(rng.uniform(-1.0, 1.0, (1, 3)))
            received[(resets, step)] = time.time_ns()
            if killed_at is None and time.monotonic() - started > 4.0 and step == 25:
                recorder.stop(signal.SIGKILL)  # mid-episode, mid-stream
                killed_at = time.time_ns()
                cut_episode = resets - 1
        events.episode_ended(False, 50, np.zeros(1), np.zeros(1, dtype=bool))
        ended[resets - 1] = time.time_ns()
    env.close()
    del manifest_publisher

    bag = tmp_path / "bags" / "crash"
    recovered = subprocess.run(
        [str(executable("grasp_bag", "bag")), "recover", str(bag)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert recovered.returncode == 0, recovered.stderr
    assert "recovered" in recovered.stdout and "Traceback" not in recovered.stderr

    recorded = {
        (m.episode, m.step)
        for topic, _, m in _rosbags_read(bag)
        if topic == "/env0/observation" and isinstance(m.step, int)
    }
    ours = {
        (o.episode, o.step)
        for o in (m.deserialize() for m in read_messages(bag, ["/env0/observation"]))
        if isinstance(o, GoalObservation)
    }
    assert ours == recorded
    before = {key for key, t in received.items() if t < killed_at - 1_000_000_000}
    assert len(before) > 200
    missing = sorted(before - recorded)
    assert not missing, f"{len(missing)} observations older than 1 s before the kill are lost"
    assert not {key for key, t in received.items() if t > killed_at + 100_000_000} & recorded
    # Every episode that ended a second before the kill has its record; the one the kill cut
    # off is marked incomplete if its start made it to disk.
    episodes = {e.episode: e for e in read_episodes(bag)}
    assert {e for e, t in ended.items() if t < killed_at - 1_000_000_000} <= set(episodes)
    for number, episode in episodes.items():
        assert episode.complete == (number != cut_episode), episode


def test_the_recorder_describes_its_parameters_and_refuses_values_out_of_range(
    start_node, rclpy_node
):
    refused = start_node("grasp_bag", "record", "--ros-args", "-p", "every_n:=0")
    assert refused.popen.wait(timeout=60) == 2
    assert "every_n" in refused.output() and "Traceback" not in refused.output()

    recorder = start_node("grasp_bag", "record", "--ros-args", "-p", "topics:=[command, episode]")
    recorder.wait_for_output("recording 2 topics", timeout=60.0)
    parameters = record_parameters()
    described = ask(
        rclpy_node,
        rclpy_node.create_client(DescribeParameters, "/recorder/describe_parameters"),
        DescribeParameters.Request(names=list(parameters)),
    ).descriptors
    assert [d.name for d in described] == list(parameters)
    for descriptor, info in zip(described, parameters.values(), strict=True):
        expected = info.descriptor(read_only=True)
        assert descriptor.description == expected.description != ""
        assert descriptor.read_only
        assert descriptor.integer_range == expected.integer_range, info.name
        assert descriptor.floating_point_range == expected.floating_point_range, info.name
    (topics,) = ask(
        rclpy_node,
        rclpy_node.create_client(GetParameters, "/recorder/get_parameters"),
        GetParameters.Request(names=["topics"]),
    ).values
    assert list(topics.string_array_value) == ["command", "episode"]
