<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_planning</name>
  <version>0.1.0</version>
  <description>Paper Steps 1-2: excitation patterns, rigid-model forward dynamics with low-gain PD, analytic inverse of the elastic actuation; the planning node.</description>
  <maintainer email="biobiped@example.com">BioBiped developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>biobiped_model</exec_depend>
  <exec_depend>biobiped_ros</exec_depend>
  <exec_depend>biobiped_data</exec_depend>
  <exec_depend>biobiped_sim</exec_depend>
  <exec_depend>biobiped_msgs</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
