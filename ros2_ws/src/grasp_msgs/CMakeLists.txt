cmake_minimum_required(VERSION 3.16)
project(grasp_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/ArmCommand.msg"
  "msg/GoalObservation.msg"
  "msg/EpisodeSummary.msg"
  "msg/EpisodeEvent.msg"
  "msg/TaskSpec.msg"
  "msg/FingerContact.msg"
  "msg/TactileState.msg"
  "msg/GraspEpsilon.msg"
  "msg/Damage.msg"
  "msg/ObjectEstimate.msg"
  "srv/Reset.srv"
  "srv/GetTaskSpec.srv"
  "srv/GetRecorderState.srv"
  "action/Move.action"
  "action/Grasp.action"
  DEPENDENCIES builtin_interfaces std_msgs geometry_msgs action_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
