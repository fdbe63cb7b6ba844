cmake_minimum_required(VERSION 3.8)
project(guide_msgs)

find_package(ament_cmake REQUIRED)
find_package(ament_cmake_python REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/WheelCommand.msg"
  "msg/RobotMotion.msg"
  "msg/HumanResponse.msg"
  "msg/HppnState.msg"
  "msg/EpisodeEvent.msg"
  DEPENDENCIES std_msgs
)

# The paper's constants, shared by every Python package of the workspace.
ament_python_install_package(guide_paper PACKAGE_DIR python/guide_paper)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
