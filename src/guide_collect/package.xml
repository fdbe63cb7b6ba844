<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_collect</name>
  <version>0.1.0</version>
  <description>The data-collection protocol the robot runs: the paper's random guidance (random wheel-speed pairs, episode START/STOP events) and the recorder that writes every session topic into a rosbag2 bag. Needs no simulator.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>guide_msgs</exec_depend>
  <exec_depend>guide_common</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <!-- The recorded topics' message packages, imported by name from bag_layout's types. -->
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
