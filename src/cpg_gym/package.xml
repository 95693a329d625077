<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>cpg_gym</name>
  <version>0.1.0</version>
  <description>Gymnasium environment CpgFlight-v0: a learned policy corrects the CPG parameters of the in-process closed loop.</description>
  <maintainer email="maintainers@cpg-flight.dev">CPG flapping-flight maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>cpg_bringup</exec_depend>
  <exec_depend>cpg_controller</exec_depend>
  <exec_depend>cpg_flight_sim</exec_depend>
  <exec_depend>cpg_network</exec_depend>
  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
