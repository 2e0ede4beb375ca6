<?xml version="1.0"?>
<package format="3">
  <name>auv_dynamics_cpp</name>
  <version>0.1.0</version>
  <description>REMUS-class fleet simulator: 3-DOF vehicle dynamics, incremental PID, sonar, engagement and coverage, as a ROS node and a pybind11 batch library. Owns the fleet messages.</description>
  <maintainer email="maintainers@auv-bt.dev">auv-bt maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <build_depend>eigen</build_depend>
  <build_depend>pybind11-dev</build_depend>
  <build_depend>yaml-cpp</build_depend>
  <depend>roscpp</depend>
  <depend>std_msgs</depend>
  <depend>std_srvs</depend>
  <depend>geometry_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>visualization_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>tf2_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>rosunit</test_depend>
</package>
