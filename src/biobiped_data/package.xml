<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_data</name>
  <version>0.1.0</version>
  <description>The stack's data layer: its topic table, rosbag2-MCAP bags written and read (repair on read, the column fast path), a run's samples from its bag.</description>
  <maintainer email="biobiped@example.com">BioBiped developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>python3-markdown</exec_depend>
  <exec_depend>biobiped_model</exec_depend>
  <exec_depend>biobiped_ros</exec_depend>
  <exec_depend>biobiped_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
