<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_sim</name>
  <version>0.1.0</version>
  <description>PyBullet Franka Panda simulator node serving goal-conditioned manipulation tasks.</description>
  <maintainer email="maintainers@grasp.invalid">grasp maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>grasp_msgs</exec_depend>
  <exec_depend>grasp_interface</exec_depend>
  <exec_depend>grasp_runtime</exec_depend>
  <!-- The ROS node that serves the PyBullet backend (sim_node) comes from here. -->
  <exec_depend>grasp_env_server</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- From pip in this repository's setup; rosdep keys on a native install. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- ruckig (the arm's trajectories) has no rosdep key: pip (docker/requirements.txt). -->
  <exec_depend>geometry_msgs</exec_depend>
  <!-- gym_env.py only; gymnasium has no rosdep key: pip (docker/requirements.txt). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
