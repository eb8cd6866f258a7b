cmake_minimum_required(VERSION 3.16)
project(biobiped_msgs C CXX)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(builtin_interfaces REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/MotorStates.msg"
  "msg/MotorCommands.msg"
  "msg/TendonStates.msg"
  "msg/FootContacts.msg"
  "msg/MotorTrajectory.msg"
  "srv/ResetToKeyframe.srv"
  "srv/Replan.srv"
  DEPENDENCIES std_msgs geometry_msgs builtin_interfaces
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
