<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_rt</name>
  <version>0.1.0</version>
  <description>The controller's per-period path compiled: wait for the joint and motor states, take them, call the compiled law (biobiped_control.kernel.command_c), publish the motor commands; on rcl, in a thread the Python node starts.</description>
  <maintainer email="team@biobiped.invalid">BioBiped team</maintainer>
  <license>Apache-2.0</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <depend>rcl</depend>
  <depend>rcutils</depend>
  <depend>rosidl_runtime_c</depend>
  <depend>sensor_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>biobiped_msgs</depend>
  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
