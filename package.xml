<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>fwgp_ros</name>
  <version>0.1.0</version>
  <description>Learned task-space tracking control with sparse online Gaussian process forward models
    (Bócsi, Hennig, Csató, Peters, ICRA 2012) for a simulated 7-DoF Barrett WAM in MuJoCo.</description>
  <maintainer email="fwgp-ros@example.org">fwgp_ros developers</maintainer>
  <license>Apache-2.0</license>

  <!-- Every import of the nodes, launch files and tools that has a rosdep key for Jazzy
       (Ubuntu 24.04). mujoco, mcap, numba/llvmlite (python3-numba has no key for noble) and a
       matplotlib as new as the tested one come from PyPI: requirements/runtime.txt. -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosidl_parser</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- scipy: the simulated drives' bounded least squares (sim_bridge/wam.py). -->
  <exec_depend>python3-scipy</exec_depend>

  <!-- The other test tools (pytest-timeout, rosbags, colcon for test_packaging):
       requirements/test.txt. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
