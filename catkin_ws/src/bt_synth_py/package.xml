<?xml version="1.0"?>
<package format="3">
  <name>bt_synth_py</name>
  <version>0.1.0</version>
  <description>Behavior-tree synthesis for multi-AUV missions: BT engine, Groot XML, libraries, scenarios, fitness, MCTS-QPSO, CLI and rospy synthesis node (bt_synthesizer, action bt_synth_py/Synthesize).</description>
  <maintainer email="maintainers@auv-bt.dev">auv-bt maintainers</maintainer>
  <license>MIT</license>

  <buildtool_depend>catkin</buildtool_depend>
  <build_depend>message_generation</build_depend>
  <depend>actionlib_msgs</depend>
  <depend>std_msgs</depend>
  <exec_depend>message_runtime</exec_depend>
  <exec_depend>actionlib</exec_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>rostest</test_depend>
</package>
