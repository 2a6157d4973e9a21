"""`ros2 run grasp_sim sim_node` and `ros2 run grasp_learner train` resolve and start."""

import importlib.util
import os
import time
from pathlib import Path

import pytest
from ament_index_python.packages import get_package_prefix, get_resource

from grasp_interface import contract
from grasp_msgs.srv import GetTaskSpec
from tests.conftest import executable
from tests.ros.queries import ask

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    "package,name",
    [
        ("grasp_sim", "sim_node"),
        ("grasp_learner", "train"),
        ("grasp_learner", "evaluate"),
        ("grasp_learner", "plot"),
        ("grasp_learner", "demonstrate"),
        ("grasp_bag", "record"),
        ("grasp_bag", "bag"),
        ("grasp_perception", "perception_node"),
    ],
)
def test_resolves_like_ros2_run(package, name):
    # `ros2 run` finds the package through the ament index, then looks in <prefix>/lib/<package>.
    content, prefix = get_resource("packages", package)
    assert prefix == get_package_prefix(package)
    path = executable(package, name)
    assert path.is_file() and os.access(path, os.X_OK), path
    assert path == Path(prefix) / "lib" / package / name


def test_sim_node_starts_and_serves(start_node, rclpy_node):
    sim = start_node("grasp_sim", "sim_node")
    client = rclpy_node.create_client(GetTaskSpec, "get_task_spec")
    assert client.wait_for_service(timeout_sec=30.0), sim.output()
    spec = ask(rclpy_node, client, GetTaskSpec.Request()).spec
    assert (spec.task, spec.observation_dim, spec.goal_dim, spec.action_dim) == ("reach", 6, 3, 3)
    if importlib.util.find_spec("tf2_msgs") is not None:
        _assert_tf_static_places_the_world(rclpy_node)
    assert sim.stop() == 0
    output = sim.output()
    assert "serving task 'reach'" in output
    # Without tf2 (the pip install) the node says so once, at start-up; with it, not at all.
    tf_lines = output.count("TF unavailable (tf2_msgs not installed)")
    assert tf_lines == (0 if importlib.util.find_spec("tf2_msgs") else 1), output


def _assert_tf_static_places_the_world(node) -> None:
    import rclpy
    from tf2_msgs.msg import TFMessage

    received = []
    node.create_subscription(TFMessage, "/tf_static", received.append, contract.LATCHED_QOS)
    deadline = time.monotonic() + 10.0
    while not received and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert received, "nothing on /tf_static"
    (world,) = [t for t in received[0].transforms if t.child_frame_id == "world"]
    assert world.header.frame_id == contract.BASE_FRAME
    translation = world.transform.translation
    assert (translation.x, translation.y, translation.z) == (0.6, 0.0, 0.0)


def test_train_starts_and_says_when_no_sim_answers(start_node):
    started = time.monotonic()
    train = start_node("grasp_learner", "train", "--ros-args", "-p", "connect_timeout:=2.0")
    status = train.popen.wait(timeout=60)
    output = train.output()
    assert status == 1, output
    assert "no answer from environment" in output
    assert "ROS_DOMAIN_ID" in output  # the message tells the user what to check
    assert time.monotonic() - started < 60


def test_parameters_come_from_ros_args(start_node, rclpy_node):
    start_node("grasp_sim", "sim_node", "--ros-args", "-p", "reward_type:=dense")
    client = rclpy_node.create_client(GetTaskSpec, "get_task_spec")
    assert ask(rclpy_node, client, GetTaskSpec.Request()).spec.reward_type == "dense"


def test_sim_node_parameters_are_described_with_ranges(start_node, rclpy_node):
    from rcl_interfaces.srv import DescribeParameters

    start_node("grasp_sim", "sim_node")
    client = rclpy_node.create_client(DescribeParameters, "/sim/describe_parameters")
    names = ["camera_width", "camera_fov", "joint_state_rate", "command_timeout", "task"]
    response = ask(rclpy_node, client, DescribeParameters.Request(names=names))
    described = {d.name: d for d in response.descriptors}
    assert all(d.read_only and d.description for d in described.values())
    assert described["camera_width"].integer_range[0].from_value == 1
    rate = described["joint_state_rate"].floating_point_range[0]
    assert (rate.from_value, rate.to_value) == (0.0, 25.0)
    assert described["command_timeout"].floating_point_range[0].from_value == 0.0
    assert not described["task"].floating_point_range and not described["task"].integer_range


@pytest.mark.parametrize(
    "package,name,param,message",
    [
        ("grasp_sim", "sim_node", "task:=juggle", "juggle"),
        ("grasp_sim", "sim_node", "pose_rate:=30.0", "pose_rate"),
        ("grasp_sim", "sim_node", "contact_start_aim:=0.5", "needs contact starts"),
        ("grasp_learner", "train", "preset:=nonsense", "nonsense"),
        ("grasp_learner", "train", "gamma:=1.5", "gamma"),
        ("grasp_bag", "record", "episodes:=sometimes", "sometimes"),
        ("grasp_bag", "record", "topics:=[odometry]", "odometry"),
        ("grasp_perception", "perception_node", "object_shape:=cone", "shape must be one of"),
        ("grasp_perception", "perception_node", "object_size:=-0.1", "object_size"),
    ],
)
def test_bad_parameters_give_one_clear_line(start_node, package, name, param, message):
    node = start_node(package, name, "--ros-args", "-p", param)
    assert node.popen.wait(timeout=60) == 2
    output = node.output()
    assert message in output
    assert "Traceback" not in output
