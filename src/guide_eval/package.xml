<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_eval</name>
  <version>0.1.0</version>
  <description>The paper's experiment on simulated participants: the user test, its report, figures and statistics (paired differences with CIs, t and Wilcoxon tests, Holm over a family, TOST for sameness), the reproduction over seeds.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>guide_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>guide_common</exec_depend>
  <exec_depend>guide_drivers</exec_depend>
  <exec_depend>guide_hppn</exec_depend>
  <exec_depend>guide_policy</exec_depend>
  <exec_depend>guide_sim</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
