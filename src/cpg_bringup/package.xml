<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cpg_bringup</name>
  <version>0.1.0</version>
  <description>Composition of the stack: launcher, topic recorder, in-process closed loop, scenarios and analyses.</description>
  <maintainer email="maintainers@cpg-flight.dev">CPG flapping-flight maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>cpg_network</exec_depend>
  <exec_depend>cpg_flight_sim</exec_depend>
  <exec_depend>cpg_controller</exec_depend>
  <exec_depend>cpg_interfaces</exec_depend>
  <exec_depend>cpg_node_common</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
