<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_runtime</name>
  <version>0.1.0</version>
  <description>Runtime machinery the grasp node processes share: clean stops and exit statuses, the lockstep wait, handshakes, ROS domain claims, parameters from YAML.</description>
  <maintainer email="maintainers@grasp.invalid">grasp maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>grasp_interface</exec_depend>
  <exec_depend>grasp_msgs</exec_depend>
  <!-- From pip in this repository's setup; rosdep keys on a native install. -->
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
