#!/usr/bin/env bash
# Sources ROS 2 Jazzy and the grasp workspace, keeps DDS on loopback unless told otherwise,
# then runs the given command (e.g. `ros2 run grasp_learner train`).
set -e
# shellcheck disable=SC1091
source /opt/ros/jazzy/setup.bash
# shellcheck disable=SC1091
source /grasp/ros2_ws/install/setup.bash
export FASTRTPS_DEFAULT_PROFILES_FILE="${GRASP_FASTDDS_PROFILE:-/grasp/dds/fastdds_loopback.xml}"
export ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT
exec "$@"
