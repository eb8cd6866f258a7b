<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>biobiped_design</name>
  <version>0.1.0</version>
  <description>Design studies on the study's pipeline: sweeps of stiffnesses and attachments, motor-gearbox dimensioning, the Monte Carlo over robots that differ from the model, and their executors (process pool, Dask, journal); the biobiped sweep, dimension and robustness commands.</description>
  <maintainer email="biobiped@example.com">BioBiped developers</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>biobiped_model</exec_depend>
  <exec_depend>biobiped_data</exec_depend>
  <exec_depend>biobiped_planning</exec_depend>
  <exec_depend>biobiped_bringup</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
