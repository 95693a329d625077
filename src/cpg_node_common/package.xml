<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cpg_node_common</name>
  <version>0.1.0</version>
  <description>What the CPG, simulator and controller nodes share on the ROS side: main(), parameter descriptors and guards, stamps, input contracts, the /clock guard, publication counting, and the REP-103 conversions (pure numpy, also used by the cores).</description>
  <maintainer email="maintainers@cpg-flight.dev">CPG flapping-flight maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
