<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_env_server</name>
  <version>0.1.0</version>
  <description>The environment side of the grasp contract for any RobotBackend: sessions, lockstep and free-running stepping, sensor topics, gripper actions. No simulator.</description>
  <maintainer email="maintainers@grasp.invalid">grasp maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>grasp_msgs</exec_depend>
  <exec_depend>grasp_interface</exec_depend>
  <exec_depend>grasp_runtime</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- From pip in this repository's setup; rosdep keys on a native install. -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
