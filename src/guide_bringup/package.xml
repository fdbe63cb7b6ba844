<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_bringup</name>
  <version>0.1.0</version>
  <description>Launch files of the guide: data collection (drivers, mocap topics, random guidance, recording) and guidance (drivers, hppn_node, policy_controller), each with sim:=none|participant|hppn: sim:=participant runs the drivers on their simulated devices, and both simulated worlds include guide_sim's sim_world.launch.py. Every node runs in guide_bringup.middleware's environment (LOCALHOST discovery, the Fast DDS profile in config/, SROS2 with keystore:=); depth_probe checks the depth stream, make_keystore writes the SROS2 keystore.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>guide_common</exec_depend>
  <exec_depend>openssl</exec_depend>  <!-- make_keystore runs the openssl command -->
  <exec_depend>guide_drivers</exec_depend>
  <exec_depend>guide_collect</exec_depend>
  <exec_depend>guide_hppn</exec_depend>
  <exec_depend>guide_policy</exec_depend>
  <!-- Not guide_sim: the robot runs both launch files without it. sim:=participant|hppn
       includes guide_sim's sim_world.launch.py, so a machine that runs those needs
       guide_sim built too (the workspace's full colcon build). -->

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
