<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_viz</name>
  <version>0.1.0</version>
  <description>Seeing the robot: pictures and videos of runs (MuJoCo's offscreen renderer), the robot as a Foxglove 3-D scene (for the sim's bags, through its scene hook), the live Foxglove view.</description>
  <maintainer email="biobiped@example.com">BioBiped developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>biobiped_model</exec_depend>
  <exec_depend>biobiped_ros</exec_depend>
  <exec_depend>biobiped_data</exec_depend>
  <exec_depend>biobiped_sim</exec_depend>
  <exec_depend>biobiped_msgs</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
