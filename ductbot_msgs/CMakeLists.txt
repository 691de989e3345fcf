cmake_minimum_required(VERSION 3.8)
project(ductbot_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BrushState.msg"
  "msg/PlantTruth.msg"
  "msg/ReferenceState.msg"
  "msg/ReferenceTrajectory.msg"
  "msg/TrackingError.msg"
  "msg/WheelTorques.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
