<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_bringup</name>
  <version>0.1.0</version>
  <description>Launch files of the guide: data collection (drivers, mocap topics, random guidance, recording) and guidance (drivers, hppn_node, policy_controller), each with sim:=none|participant|hppn to swap the drivers for a simulated world.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>guide_drivers</exec_depend>
  <exec_depend>guide_sim</exec_depend>
  <exec_depend>guide_hppn</exec_depend>
  <exec_depend>guide_policy</exec_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
