<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>smart_beam</name>
  <version>0.1.0</version>
  <description>
    ROS 2 node suite for the piezoelectric smart cantilever beam: a plant node that
    propagates the exact zero-order-hold model, a sliding mode controller node and a
    logger node (CSV and rosbag2-style MCAP), in real time or in lock-step, plus a
    bringup that runs them as separate processes and a launch file.
  </description>
  <maintainer email="maintainers@users.noreply.smartbeam.example">smart_beam maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- setup.py's install_requires names the same dependencies (test/test_packaging.py) -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>smart_beam_core</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- MCAP writer for the bag: on PyPI only (pip install mcap), no Debian package -->
  <exec_depend>python3-mcap-pip</exec_depend>
  <!-- Foxglove WebSocket server of the live view: on PyPI only (pip install foxglove-sdk) -->
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
