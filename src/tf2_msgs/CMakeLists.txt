# tf2_msgs/msg/TFMessage, built from its definition text, for environments without the
# ros-jazzy-tf2-msgs wheel (PyPI has none). The definition is upstream's (ros2/geometry2,
# tf2_msgs/msg/TFMessage.msg), so the type name, wire form and type hash are the same and
# every /tf tool reads it. On a ROS 2 install that has tf2_msgs, skip this package
# (`colcon build --packages-skip tf2_msgs`; the Makefile does so by itself).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
