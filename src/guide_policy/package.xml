<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>guide_policy</name>
  <version>0.1.0</version>
  <description>Linear policy of the guide on HPPN state, its CMA-ES trainer on the HPPN simulator (G Only and G + H rewards), and the supervised LSTM baseline.</description>
  <maintainer email="guide-dev@guide-robotics.org">guide developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>guide_msgs</exec_depend>
  <exec_depend>guide_common</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>guide_hppn</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-torch</exec_depend>
  <!-- cma (pycma, the CMA-ES of train_policy) has no rosdep key: it is installed from PyPI,
       pinned in requirements.txt (the README's robot install says how). So is numba (the
       compiled goal track and policy step), at the pin the tests ran with rather than a
       distribution's older build. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
