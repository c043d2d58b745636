<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smart_beam_bench</name>
  <version>0.1.0</version>
  <description>
    Benchmarks of the smart_beam node suite: real-time and lock-step figures against the
    machine's own baselines (bench_ros), a long real-time soak (memory, drift, gaps) and
    the cost of a stopped reader to a reliable writer (bench_dead_reader).
  </description>
  <maintainer email="maintainers@users.noreply.smartbeam.example">smart_beam maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- setup.py's install_requires names the same dependencies (test/test_packaging.py) -->
  <exec_depend>smart_beam_core</exec_depend>
  <exec_depend>smart_beam</exec_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-websockets</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
