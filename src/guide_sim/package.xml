<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_sim</name>
  <version>0.1.0</version>
  <description>The simulated world: simulated blindfolded participants, the offline collector that records their random-guidance sessions into rosbag2 bags, the live session that puts a simulated participant on the robot's topics, the HPPN virtual human, the user test, and sim_world.launch.py, which guide_bringup's launch files include for sim:=participant|hppn.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>guide_msgs</exec_depend>
  <exec_depend>guide_common</exec_depend>
  <exec_depend>guide_collect</exec_depend>
  <exec_depend>guide_hppn</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>guide_drivers</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
