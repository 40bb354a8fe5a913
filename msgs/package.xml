<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>auv_formation_msgs</name>
  <version>0.1.0</version>
  <description>
    Messages of the distributed AUV leader-follower formation (project auv-formation):
    acoustic packets and their delayed deliveries, the Markov-switching topology, link
    statistics, actuator state and the LMI-certified controller gains. The Rust nodes in
    nodes/ mirror every message field for field (checked by nodes/tests/msgs.rs).
  </description>
  <maintainer email="auv-formation@example.org">auv-formation developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>std_msgs</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
