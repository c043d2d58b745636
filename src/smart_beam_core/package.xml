<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smart_beam_core</name>
  <version>0.1.0</version>
  <description>ROS-free core of smart_beam: FEM model of a piezoelectric smart cantilever, balanced
    truncation, sliding mode controller, Kalman observer, exact discretisation, experiments and
    the smart-beam CLI.</description>
  <maintainer email="maintainers@users.noreply.smartbeam.example">smart_beam maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- setup.py's install_requires names the same dependencies (test/test_packaging.py) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-control</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-distributed-pip</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-highspy-pip</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
