<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_model</name>
  <version>0.1.0</version>
  <description>BioBiped1 robot model: typed config, geometry, actuation laws (paper eqs. 1-11), motor model, contact law, motor trajectories. Pure Python (numpy, scipy, numba): no rclpy, no MuJoCo.</description>
  <maintainer email="biobiped@example.com">BioBiped developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
