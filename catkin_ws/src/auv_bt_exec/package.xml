<?xml version="1.0"?>
<package format="3">
  <name>auv_bt_exec</name>
  <version>0.1.0</version>
  <description>rospy executive that ticks Groot XML behavior trees against the fleet topics.</description>
  <maintainer email="maintainers@auv-bt.dev">auv-bt maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>std_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>rosgraph</exec_depend>
  <exec_depend>auv_dynamics_cpp</exec_depend>
  <exec_depend>bt_synth_py</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosbag</exec_depend>
  <test_depend>rostest</test_depend>
</package>
