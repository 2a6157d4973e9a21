<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>grasp_perception</name>
  <version>0.1.0</version>
  <description>The object's position from the RGB-D camera: segmentation by colour and by height above the table, a fit of the object's known shape, a covariance, and "not seen". No simulator, no torch: it runs beside a real camera.</description>
  <maintainer email="maintainers@grasp.invalid">grasp maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>grasp_interface</exec_depend>
  <exec_depend>grasp_msgs</exec_depend>
  <exec_depend>grasp_runtime</exec_depend>
  <!-- From pip in this repository's setup; rosdep keys on a native install. -->
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
