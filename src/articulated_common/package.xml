<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>articulated_common</name>
  <version>0.1.0</version>
  <description>The small pieces every package of the articulated robots stack shares: node
    parameters as typed specs (descriptions, ranges, read-only), usage text for --help,
    QoS overrides and a clean start-up/shutdown for every node, SE(2), quaternions, stamps
    and bag I/O (rosbags).</description>
  <maintainer email="maintainers@example.com">Articulated robots stack maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <test_depend>python3-scipy</test_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
