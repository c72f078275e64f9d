<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>clutch_actuator</name>
  <version>0.1.0</version>
  <description>Hardware-in-the-loop node graph for an electromechanical dry-clutch actuator with a self-energizing rack-and-pinion mechanism: plant simulator or SocketCAN bridge, 1 kHz sliding-mode position controller, and TCU-style engagement supervisor.</description>
  <maintainer email="clutch-actuator@example.com">clutch_actuator maintainers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>std_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>lifecycle_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>builtin_interfaces</depend>
  <depend>action_msgs</depend>
  <depend>clutch_actuator_interfaces</depend>

  <exec_depend>ament_index_python</exec_depend>
  <!-- launch/clutch_actuator.launch.xml -->
  <exec_depend>ros2launch</exec_depend>
  <exec_depend>launch_xml</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <!-- Python packages by rosdep key (ros/rosdistro rosdep/python.yaml); the *-pip keys and
       mcap-ros2-support install from PyPI, pinned in requirements/ros-pip.txt (README). -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-can</exec_depend>
  <exec_depend>python3-cantools-pip</exec_depend>
  <exec_depend>python-crccheck-pip</exec_depend>
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-pytest-timeout</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
