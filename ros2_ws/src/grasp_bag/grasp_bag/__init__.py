"""Episodes on disk: rosbag2-compatible MCAP bags, written crash-safe, read back, recovered.

A bag is a directory like the ones ``ros2 bag record -s mcap`` writes: ``metadata.yaml`` and
``<name>_0.mcap``, ``<name>_1.mcap``, ... (split by size or episode count). ``ros2 bag info`` and
``ros2 bag play`` (Jazzy), Foxglove and rosbags read them. Besides the messages, every file holds
the run's manifest and one record per episode, so episodes are found without reading messages.

Writing::

    with BagWriter(run_dir / "bags" / "eval") as bag:
        bag.set_manifest(manifest)
        bag.add_topic("/env0/observation", "grasp_msgs/msg/GoalObservation", qos=CONTROL_QOS)
        bag.write("/env0/observation", cdr_bytes, log_time_ns, publish_time_ns)
        bag.add_episode(EpisodeInfo(...))

Reading::

    for episode in read_episodes(bag_dir):
        for message in read_messages(bag_dir, ["/env0/observation"],
                                     start_ns=episode.start_ns, end_ns=episode.end_ns + 1):
            observation = message.deserialize()

A file whose recording was killed lacks its index: readers warn and read it as far as it goes,
and :func:`recover` rewrites it into a complete file.
"""

from grasp_bag.storage.common import BagError, BagWarning, EpisodeInfo
from grasp_bag.storage.definitions import (
    deserialize,
    message_class,
    message_definition,
    qos_dict,
    type_hash,
    type_name_of,
)
from grasp_bag.storage.reader import (
    BagInfo,
    BagMessage,
    FileInfo,
    TopicInfo,
    bag_files,
    bag_info,
    read_episodes,
    read_manifest,
    read_messages,
)
from grasp_bag.storage.recover import RecoveredFile, recover
from grasp_bag.storage.writer import BagWriter

__all__ = [
    "BagError",
    "BagInfo",
    "BagMessage",
    "BagWarning",
    "BagWriter",
    "EpisodeInfo",
    "FileInfo",
    "RecoveredFile",
    "TopicInfo",
    "bag_files",
    "bag_info",
    "deserialize",
    "message_class",
    "message_definition",
    "qos_dict",
    "read_episodes",
    "read_manifest",
    "read_messages",
    "recover",
    "type_hash",
    "type_name_of",
]
