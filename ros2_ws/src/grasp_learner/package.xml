<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_learner</name>
  <version>0.1.0</version>
  <description>DDPG + Hindsight Experience Replay learner node driving grasp environments over ROS 2.</description>
  <maintainer email="maintainers@grasp.invalid">grasp maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>grasp_msgs</exec_depend>
  <!-- The contract (topics, task spec, rewards for HER relabelling) and bags (warm starts). -->
  <exec_depend>grasp_interface</exec_depend>
  <exec_depend>grasp_runtime</exec_depend>
  <exec_depend>grasp_bag</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- evaluate's camera frames. -->
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <!-- From pip in this repository's setup; rosdep keys on a native install. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- tensorboard has no rosdep key: pip (docker/requirements.txt). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
