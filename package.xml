<?xml version="1.0"?>
<?xml-model href="https://round-lake.dustinice.workers.dev:443/http/download.ros.org/schema/package_format3.xsd" schematypens="https://round-lake.dustinice.workers.dev:443/http/www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ascurve_ros</name>
  <version>0.1.0</version>
  <description>
    Vibration-free point-to-point motion for lightly damped systems: asymmetric S-curve
    profiles whose smoothness and asymmetry place a double zero on the vibratory pole,
    a 333 Hz setpoint streamer, a simulated belt stage with a flexible beam, and a
    residual-vibration monitor.
  </description>
  <maintainer email="maintainers@ascurve-ros.invalid">ascurve_ros maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/ascurve.launch.xml: `ros2 launch`, the XML front end and the node action -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- the compiled kernels of the robust tuner (ascurve_ros/core/kernels.py) -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <test_depend>ament_copyright</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
