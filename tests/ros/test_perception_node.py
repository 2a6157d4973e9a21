"""The perception node beside a sim node: it sees the sim's camera and publishes the object's
position on the contract, one estimate per frame, in the base frame, with its age.
"""

from __future__ import annotations

import ipaddress
import math
import time

import numpy as np
import psutil
import pytest
import rclpy
from geometry_msgs.msg import PoseStamped

from grasp_interface import contract
from grasp_msgs.msg import ObjectEstimate

pytestmark = pytest.mark.ros


def _collect(node, estimates, poses, count: int, timeout: float = 60.0) -> None:
    """Spins until ``count`` estimates (and, where poses are wanted, an object pose) arrived."""

    def done() -> bool:
        return len(estimates) >= count and (poses is None or len(poses) > 0)

    deadline = time.monotonic() + timeout
    while not done() and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    assert done(), f"{len(estimates)} estimates, {len(poses or [])} object poses"


def test_the_perception_node_finds_the_sim_s_cube(start_node, rclpy_node):
    start_node(
        "grasp_sim", "sim_node", "--ros-args", "-p", "task:=pick_and_place",
        "-p", "mode:=free_running", "-p", "camera_rate:=10.0",
    )  # fmt: skip
    perception = start_node("grasp_perception", "perception_node")
    estimates: list[ObjectEstimate] = []
    poses: list[PoseStamped] = []
    contract.create_subscription(rclpy_node, contract.OBJECT_ESTIMATE, estimates.append)
    contract.create_subscription(rclpy_node, contract.OBJECT_POSE, poses.append)
    _collect(rclpy_node, estimates, poses, 5)
    stamps = [(e.header.stamp.sec, e.header.stamp.nanosec) for e in estimates]
    assert len(set(stamps)) == len(stamps) and stamps == sorted(stamps)  # one per frame
    truth = poses[-1].pose.position  # the cube rests where the episode started it
    for estimate in estimates:
        assert estimate.header.frame_id == contract.BASE_FRAME
        assert estimate.seen and estimate.source == "camera", estimate.reason
        position = np.array([estimate.position.x, estimate.position.y, estimate.position.z])
        assert np.linalg.norm(position - [truth.x, truth.y, truth.z]) < 0.01
        covariance = np.reshape(estimate.covariance, (3, 3))
        assert np.all(np.linalg.eigvalsh(covariance) > 0)
        # The covariance owns the error: within three standard deviations on every axis. No
        # axis is looser than a few pixels' footprint, not even the one that only faces seen
        # edge-on constrain (y, seen from straight in front: the silhouette places it there).
        error = position - [truth.x, truth.y, truth.z]
        assert np.all(np.abs(error) <= 3.0 * np.sqrt(np.diag(covariance))), (error, covariance)
        assert np.diag(covariance).max() < 0.015**2, covariance
        assert 0.0 <= estimate.age < 5.0 and estimate.pixels > 5
    # Its DDS stays on this machine, as every node's does.
    addresses = [c.laddr.ip for c in psutil.Process(perception.pid).net_connections(kind="udp")]
    assert addresses and all(ipaddress.ip_address(a).is_loopback for a in addresses), addresses
    assert perception.stop() == 0
    assert "estimating a box of 40 mm" in perception.output()


def test_an_object_out_of_view_is_said_to_be_unseen(start_node, rclpy_node):
    # The camera looks away from the table (at the floor behind the robot): no cube in view.
    start_node(
        "grasp_sim", "sim_node", "--ros-args", "-p", "task:=pick_and_place",
        "-p", "mode:=free_running", "-p", "camera_rate:=10.0",
        "-p", "camera_eye:=[-0.5, 0.0, 1.0]", "-p", "camera_target:=[-1.5, 0.0, 0.0]",
    )  # fmt: skip
    start_node("grasp_perception", "perception_node")
    estimates: list[ObjectEstimate] = []
    contract.create_subscription(rclpy_node, contract.OBJECT_ESTIMATE, estimates.append)
    _collect(rclpy_node, estimates, None, 3)
    for estimate in estimates:
        assert not estimate.seen and estimate.source == "" and estimate.pixels == 0
        assert "no pixel" in estimate.reason
        assert all(math.isnan(v) for v in (estimate.position.x, *estimate.covariance))
