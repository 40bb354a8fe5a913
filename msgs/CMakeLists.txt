cmake_minimum_required(VERSION 3.8)
project(auv_formation_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)

# Keep this list in the order of nodes/src/msg/auv.rs (one Rust struct per file).
rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/AcousticPacket.msg"
  "msg/Delivery.msg"
  "msg/DeliveryList.msg"
  "msg/Link.msg"
  "msg/TopologyState.msg"
  "msg/LinkCount.msg"
  "msg/LinkStatistics.msg"
  "msg/ActuatorState.msg"
  "msg/CertifiedGains.msg"
  "msg/DeliveryBatch.msg"
  "msg/PacketBatch.msg"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
