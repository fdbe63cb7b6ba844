<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_common</name>
  <version>0.1.0</version>
  <description>What every guide package shares: the paper's figures, SE(2) geometry and the B2's drive geometry, node helpers, and the session-bag layer (layout, writer, reader, compressedDepth codec).</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>guide_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- rosbags (bag writer and reader) has no rosdep key: it is installed from PyPI,
       pinned in requirements.txt (the README's robot install says how). So is numba
       (compiled: the simulator's compiled loops), at the pin the tests ran with, and
       mcap (the recovery read of a killed recorder's MCAP, guide_common.bag_recovery). -->
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
