cmake_minimum_required(VERSION 3.8)
project(rsw_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/PlantState.msg"
  "msg/ControlInput.msg"
  "msg/AttackEvent.msg"
  "msg/PlantStep.msg"
  "msg/MonitorStatus.msg"
  "msg/MonitorAlarm.msg"
  "msg/DetectorStatus.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
