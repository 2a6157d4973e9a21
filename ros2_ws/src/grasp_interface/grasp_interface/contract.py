"""The ROS contract between a grasp environment (simulator or robot driver) and a learner.

One table, :data:`ENDPOINTS`, names every topic, service and action with its type, its QoS and
who publishes or serves it. The sim node, a real robot driver, the learner, the recorder and the
docs (docs/interface.md, docs/figures/architecture.py) all read it; nothing else spells a topic
name or chooses a QoS for one.

Names are relative, so a node started under a namespace (one namespace per environment) serves
``/<ns>/command``, ``/<ns>/observation`` and so on. Every position on the contract is in
:data:`BASE_FRAME` (REP-103: x forward, y left, z up; metres), as a real Panda driver reports it.

``python -m grasp_interface.contract`` prints the table as Markdown (docs/interface.md shows it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.subscription import Subscription
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import String

from grasp_interface import frames
from grasp_msgs.action import Grasp, Move
from grasp_msgs.msg import (
    ArmCommand,
    Damage,
    EpisodeEvent,
    EpisodeSummary,
    GoalObservation,
    ObjectEstimate,
    TactileState,
)
from grasp_msgs.srv import GetRecorderState, GetTaskSpec, Reset

BASE_FRAME = frames.BASE_FRAME
"""The frame of every position, orientation and goal on the contract: the robot base."""

# Lockstep control: every command must arrive and be answered, in order. KEEP_LAST with a depth
# well above the number of commands in flight (one per environment) never drops one.
CONTROL_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=16,
)
# Joint states, poses, tactile and episode summaries: the ROS default (reliable, depth 10), as
# robot_state_publisher and rosbag2 expect.
STATE_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
)
# Camera images: sensor-data QoS (best effort, shallow), like camera drivers: a late frame is
# worth less than the next one.
SENSOR_QOS = qos_profile_sensor_data
# Episode events: few, and a recorder must see every one of them to cut episodes correctly.
EVENT_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
)
# Latched: the run manifest, so that a recorder started after the learner still receives it;
# and /tf_static, as tf2's static broadcaster does.
LATCHED_QOS = QoSProfile(
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
)

ENVIRONMENT = "environment"
"""Who serves the environment side: ``sim_node``, or a real robot driver."""
LEARNER = "learner"
"""Who drives environments: ``train`` or ``evaluate``."""
RECORDER = "recorder"
"""Who records episodes into bags: ``grasp_bag``'s ``record``."""
PERCEPTION = "perception"
"""Who estimates the object from the camera, in an environment's namespace:
``grasp_perception``'s ``perception_node``."""


@dataclass(frozen=True)
class Endpoint:
    """One topic, service or action of the contract.

    Attributes:
        name: Relative name (resolved in the node's namespace).
        kind: ``"topic"``, ``"service"`` or ``"action"``.
        type: The message, service or action class.
        provider: Who publishes the topic or serves the service or action: :data:`ENVIRONMENT`,
            :data:`LEARNER`, :data:`RECORDER` or :data:`PERCEPTION`.
        qos: The QoS a topic is published and subscribed with; ``None`` for services and
            actions (rclpy's defaults).
        description: What it carries, with units and frame.
        recorded: Whether the recorder keeps it in a bag by default.
        subscribers: Who listens to a topic.
    """

    name: str
    kind: str
    type: type
    provider: str
    qos: QoSProfile | None
    description: str
    recorded: bool = False
    subscribers: str = "recorder, viewers"

    @property
    def type_name(self) -> str:
        """The ROS type name, e.g. ``grasp_msgs/msg/ArmCommand``."""
        module = self.type.__module__.split(".")
        return f"{module[0]}/{module[1]}/{self.type.__name__}"

    @property
    def direction(self) -> str:
        """Who talks to whom, e.g. ``learner → environment``."""
        if self.kind != "topic":
            return f"served by the {self.provider}"
        return f"{self.provider} → {self.subscribers}"


COMMAND = Endpoint(
    "command", "topic", ArmCommand, LEARNER, CONTROL_QOS,
    "one control step: a normalised action or absolute joint targets, with a sequence number, "
    "the session token and the episode",
    recorded=True, subscribers=ENVIRONMENT,
)  # fmt: skip
EXPERT_COMMAND = Endpoint(
    "expert_command", "topic", ArmCommand, LEARNER, CONTROL_QOS,
    "demonstrations only: the expert's own action for each command (the same seq), where the "
    "command sent carries the injected noise (DART), so that behaviour cloning learns the "
    "correction rather than the noise",
    recorded=True, subscribers=RECORDER,
)  # fmt: skip
OBSERVATION = Endpoint(
    "observation", "topic", GoalObservation, ENVIRONMENT, CONTROL_QOS,
    "the answer to each command (and each reset): observation, goals, reward, status",
    recorded=True, subscribers=LEARNER,
)  # fmt: skip
JOINT_STATES = Endpoint(
    "joint_states", "topic", JointState, ENVIRONMENT, STATE_QOS,
    "the 7 arm joints and 2 finger joints: rad, m; rad/s, m/s; N m, N",
    recorded=True,
)  # fmt: skip
TACTILE = Endpoint(
    "tactile", "topic", TactileState, ENVIRONMENT, STATE_QOS,
    "per finger pad: contact count, normal and lateral force (N), centroid (m, base frame), "
    "peak pressure (Pa)",
    recorded=True,
)  # fmt: skip
DAMAGE = Endpoint(
    "damage", "topic", Damage, ENVIRONMENT, STATE_QOS,
    "soft objects, with every observation: damaged flag, peak pad force (N), peak pressure (Pa), "
    "peak impact energy (J), reason",
    recorded=True,
)  # fmt: skip
OBJECT_POSE = Endpoint(
    "object_pose", "topic", PoseStamped, ENVIRONMENT, STATE_QOS,
    "the object's pose in the base frame (tasks with an object)",
    recorded=True,
)  # fmt: skip
GOAL_POSE = Endpoint(
    "goal_pose", "topic", PoseStamped, ENVIRONMENT, STATE_QOS,
    "the episode's goal position in the base frame",
    recorded=True,
)  # fmt: skip
EPISODE = Endpoint(
    "episode", "topic", EpisodeSummary, ENVIRONMENT, STATE_QOS,
    "one summary per finished episode: steps, return, success, seed, status",
    recorded=True,
)  # fmt: skip
RGB_IMAGE = Endpoint(
    "camera/color/image_raw", "topic", Image, ENVIRONMENT, SENSOR_QOS,
    "RGB frames, rgb8 (when camera_rate > 0)",
    recorded=True,
)  # fmt: skip
RGB_INFO = Endpoint(
    "camera/color/camera_info", "topic", CameraInfo, ENVIRONMENT, SENSOR_QOS,
    "pinhole model of the colour images",
    recorded=True,
)  # fmt: skip
DEPTH_IMAGE = Endpoint(
    "camera/depth/image_raw", "topic", Image, ENVIRONMENT, SENSOR_QOS,
    "depth frames, 32FC1 in metres, registered to the colour images",
    recorded=True,
)  # fmt: skip
DEPTH_INFO = Endpoint(
    "camera/depth/camera_info", "topic", CameraInfo, ENVIRONMENT, SENSOR_QOS,
    "pinhole model of the depth images",
    recorded=True,
)  # fmt: skip
CAMERA_POSE = Endpoint(
    "camera/pose", "topic", PoseStamped, ENVIRONMENT, LATCHED_QOS,
    "the camera's optical frame in the base frame, latched (when camera_rate > 0): /tf_static "
    "carries it too where tf2_msgs is installed",
    recorded=True, subscribers="perception, recorder, viewers",
)  # fmt: skip
RESET = Endpoint(
    "reset", "service", Reset, ENVIRONMENT, None,
    "start an episode (seed; goal and object overrides in the base frame), opening or "
    "continuing the caller's session; or end the session",
)  # fmt: skip
TASK_SPEC = Endpoint(
    "get_task_spec", "service", GetTaskSpec, ENVIRONMENT, None,
    "dimensions, bounds, reward definition and observation layout of the task",
)  # fmt: skip
GRIPPER_MOVE = Endpoint(
    "gripper/move", "action", Move, ENVIRONMENT, None,
    "move the fingers to a width at a speed, as franka_gripper's move",
)  # fmt: skip
GRIPPER_GRASP = Endpoint(
    "gripper/grasp", "action", Grasp, ENVIRONMENT, None,
    "close on an object with a force, as franka_gripper's grasp",
)  # fmt: skip
EPISODE_EVENTS = Endpoint(
    "episode_events", "topic", EpisodeEvent, LEARNER, EVENT_QOS,
    "episode starts and ends, in the learner's namespace",
    subscribers="recorder",
)  # fmt: skip
RUN_MANIFEST = Endpoint(
    "run_manifest", "topic", String, LEARNER, LATCHED_QOS,
    "the run's manifest as JSON, in the learner's namespace",
    subscribers="recorder",
)  # fmt: skip

OBJECT_ESTIMATE = Endpoint(
    "object_estimate", "topic", ObjectEstimate, PERCEPTION, STATE_QOS,
    "the object's centre in the base frame with its covariance, from each camera frame (and the "
    "hand), or 'not seen' with the reason; the frame's stamp and the estimate's age",
    recorded=True,
)  # fmt: skip

RECORDER_STATE = Endpoint(
    "~/get_state", "service", GetRecorderState, RECORDER, None,
    "whether the recorder records the next episode from its first step (it has matched every "
    "publisher of what it records and holds the run manifest), and if not, what it waits for; "
    "a learner with recorders:=N asks N of them before its first episode",
)  # fmt: skip

ENDPOINTS: tuple[Endpoint, ...] = (
    COMMAND,
    EXPERT_COMMAND,
    OBSERVATION,
    JOINT_STATES,
    TACTILE,
    DAMAGE,
    OBJECT_POSE,
    GOAL_POSE,
    EPISODE,
    RGB_IMAGE,
    RGB_INFO,
    DEPTH_IMAGE,
    DEPTH_INFO,
    CAMERA_POSE,
    RESET,
    TASK_SPEC,
    GRIPPER_MOVE,
    GRIPPER_GRASP,
    EPISODE_EVENTS,
    RUN_MANIFEST,
    OBJECT_ESTIMATE,
    RECORDER_STATE,
)
"""Every endpoint of the contract, environment side first."""

ENVIRONMENT_TOPICS: dict[str, Endpoint] = {
    e.name: e for e in ENDPOINTS if e.kind == "topic" and e.provider == ENVIRONMENT
}
"""The topics an environment node (sim or robot) publishes, by name."""


def endpoint(name: str) -> Endpoint:
    """The endpoint called ``name``.

    Raises:
        KeyError: If the contract has no such endpoint.
    """
    for candidate in ENDPOINTS:
        if candidate.name == name:
            return candidate
    raise KeyError(f"no endpoint {name!r} in the grasp contract")


def join_namespace(namespace: str, name: str) -> str:
    """``name`` under ``namespace``: ``env0`` gives the relative ``env0/command``, ``/env0`` the
    absolute ``/env0/command``, and ``""`` leaves ``name`` as it is.
    """
    return f"{namespace.rstrip('/')}/{name}" if namespace else name


def create_publisher(node: Node, endpoint: Endpoint, namespace: str = "") -> Publisher:
    """A publisher of ``endpoint`` on ``node``, with the contract's type and QoS."""
    return node.create_publisher(
        endpoint.type, join_namespace(namespace, endpoint.name), endpoint.qos
    )


def create_subscription(
    node: Node,
    endpoint: Endpoint,
    callback: Callable[[Any], None],
    namespace: str = "",
    qos: QoSProfile | None = None,
) -> Subscription:
    """A subscription to ``endpoint`` on ``node``, with the contract's type and QoS (or ``qos``,
    e.g. a deeper queue for a recorder).
    """
    return node.create_subscription(
        endpoint.type, join_namespace(namespace, endpoint.name), callback, qos or endpoint.qos
    )


def describe_qos(qos: QoSProfile | None) -> str:
    """A short human description of a QoS profile, e.g. ``reliable, keep last 16``."""
    if qos is None:
        return ""
    parts = [
        "reliable" if qos.reliability == ReliabilityPolicy.RELIABLE else "best effort",
        f"keep last {qos.depth}" if qos.history == HistoryPolicy.KEEP_LAST else "keep all",
    ]
    if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL:
        parts.append("latched")
    return ", ".join(parts)


def markdown_table() -> str:
    """The contract as a Markdown table, as docs/interface.md shows it."""
    rows = [
        "| name | kind | type | direction | QoS | what |",
        "|---|---|---|---|---|---|",
    ]
    for e in ENDPOINTS:
        rows.append(
            f"| `{e.name}` | {e.kind} | `{e.type_name}` | {e.direction} | "
            f"{describe_qos(e.qos)} | {e.description} |"
        )
    return "\n".join(rows)


if __name__ == "__main__":
    print(markdown_table())
