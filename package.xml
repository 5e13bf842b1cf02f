<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>qrl_nav</name>
  <version>0.1.0</version>
  <description>
    Quantum, hybrid and classical DDPG navigation for a differential-drive robot in
    LiDAR-observed mazes: a PyBullet simulator node, a policy node and a trainer node.
  </description>
  <maintainer email="qrl-nav@example.org">qrl_nav developers</maintainer>
  <license>Apache-2.0</license>
  <author>The qrl_nav authors</author>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rmw_dds_common</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Not in rosdep's keys, installed with pip into the Python that runs the nodes
       (`pip install torch==2.13.0 && pip install .`, README "Deploy on a robot"): torch,
       pybullet, gymnasium, mcap, zstandard, lz4, cyclonedds (the transport without
       ROS 2); training extras: tensorboard; `pip install .[sweep]`: ray. -->

  <!-- Style: ruff with ament's rules (pyproject.toml, test/test_lint.py), not ament_flake8,
       ament_pep257 or ament_copyright, which no test runs. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
