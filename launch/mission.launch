<!-- Closed-loop mission: the fleet simulator plus one bt_executive per team.
     Each executive ticks all vehicles of its team as one batch (as the rollouts do) with the
     team's Groot XML tree; a tree published later on /<v>/bt/xml replaces it. Examples:
       roslaunch launch/mission.launch
       roslaunch launch/mission.launch real_time_factor:=5 red_tree:=/tmp/designed.xml
       roslaunch launch/mission.launch record:=true bag:=/tmp/mission.bag btlog_dir:=/tmp/btlogs
       roslaunch launch/mission.launch blue_tree:=none
       roslaunch launch/mission.launch rviz:=true real_time_factor:=5
       roslaunch launch/mission.launch synth:=true synth_budget:=200 synth_seed:=2
     synth:=true designs the red team's tree over ROS instead of reading red_tree: bt_synthesizer
     (bt_synth_py) runs MCTS-QPSO on the scenario at start (~auto) and publishes the tree, latched,
     on /<v>/bt/xml of every red vehicle; the red executive holds the team until it arrives, then
     runs it. The node keeps serving the action /bt_synthesizer/synthesize (bt_synth_py/Synthesize)
     for new designs; its files go under synth_output_dir. When a red vehicle is disabled or lost it
     re-plans the tree for the mission that is left and publishes it to the survivors
     (synth_reconstruct:=false turns that off).
     *_tree:=none (or an empty value) starts no executive for that team (its vehicles then stop:
     the simulator holds a command for at most 1 s).
     Groot2 attaches to each running vehicle ("Monitor", localhost): red's k-th vehicle on port
     groot_port + 2 k, blue's on groot_port + 100 + 2 k.
     Faults: by default a dead fleet_sim ends the whole mission (it is required), and so does a dead
     executive. respawn_sim:=true restarts fleet_sim instead (after 1 s): its clock starts again at
     0, and the executives notice the jump back, drop their readings, restart their trees and
     resume ticking as the new simulator's odometry arrives. -->
<launch>
  <arg name="scenario" default="coop_search" doc="name of a scenario shipped in auv_dynamics_cpp/scenarios"/>
  <arg name="scenario_file" default="$(find auv_dynamics_cpp)/scenarios/$(arg scenario).yaml"
       doc="path of the scenario YAML file (overrides scenario)"/>
  <arg name="seed" default="-1" doc="world seed (up to 64 bits; scripts/run_mission.sh --seed K gives run 0 of evaluate --seed K); -1: the scenario's"/>
  <arg name="real_time_factor" default="1.0" doc="sim seconds per wall second"/>
  <arg name="physics_dt" default="0" doc="fleet_sim's physics step (s); 0: the scenario's dt (run_mission.sh: the mission's physics_dt)"/>
  <arg name="red_tree" default="$(find bt_synth_py)/trees/coop_search_manual.xml" doc="red team's tree (none: no executive)"/>
  <arg name="blue_tree" default="$(find bt_synth_py)/trees/moored_threat.xml" doc="blue team's tree (none: no executive)"/>
  <arg name="control_period" default="1.0" doc="s of sim time between ticks (the scenario's rollout period)"/>
  <arg name="odom_timeout" default="0.5" doc="s of sim time without odometry before a vehicle is stopped"/>
  <arg name="groot_port" default="1667" doc="Groot2 live monitor port of red's first vehicle; 0: off"/>
  <arg name="btlog_dir" default="" doc="if set, one Groot2 replay file per vehicle: DIR/VEHICLE.btlog"/>
  <arg name="record" default="false" doc="record a bag of the run"/>
  <arg name="bag" default="$(env HOME)/.ros/mission.bag" doc="bag file written when record:=true"/>
  <arg name="record_topics" default="" doc="topics the bag records, space-separated (python -m auv_bt_exec.mission_topics SCENARIO); empty: the regex below"/>
  <arg name="synth" default="false" doc="design red's tree at start with bt_synthesizer (red_tree is then unused)"/>
  <arg name="synth_budget" default="200" doc="synth: fitness evaluations of the start-up design"/>
  <arg name="synth_seed" default="0" doc="synth: seed of the search and its rollouts"/>
  <arg name="synth_start" default="" doc="synth: manual (the scenario's hand-designed tree) or a tree file to start the search from; empty: from nothing"/>
  <arg name="synth_runs" default="0" doc="synth: seeded runs per evaluation; 0: the scenario's mission.runs"/>
  <arg name="synth_algorithm" default="mcts-qpso" doc="synth: mcts-qpso, mcts, qpso, no-group, gp, random"/>
  <arg name="synth_horizon" default="0" doc="synth: s of simulated time per rollout; 0: the scenario's time_budget"/>
  <arg name="synth_output_dir" default="" doc="synth: where the designs are written; empty: ~/.ros/bt_synthesizer"/>
  <arg name="rviz" default="false" doc="open RViz with launch/mission.rviz (scripts/setup.sh installs rviz)"/>
  <arg name="synth_reconstruct" default="true" doc="synth: re-plan red's tree when a red vehicle is disabled or lost"/>
  <arg name="synth_reconstruct_budget" default="24" doc="synth: fitness evaluations of a re-plan"/>
  <arg name="synth_reconstruct_runs" default="4" doc="synth: seeded runs per evaluation of a re-plan"/>
  <arg name="output" default="screen"/>
  <arg name="respawn_sim" default="false" doc="restart fleet_sim when it dies (false: a dead simulator ends the mission)"/>

  <include file="$(dirname)/sim.launch">
    <arg name="scenario_file" value="$(arg scenario_file)"/>
    <arg name="seed" value="$(arg seed)"/>
    <arg name="real_time_factor" value="$(arg real_time_factor)"/>
    <arg name="output" value="$(arg output)"/>
    <arg name="respawn" value="$(arg respawn_sim)"/>
    <arg name="dt" value="$(arg physics_dt)"/>
    <!-- Sim time starts once the executives started from tree files command their vehicles, so
         the closed loop ticks from t = 0 as the rollouts do. -->
    <arg name="wait_for_teams" value="$(eval ' '.join(([] if synth or red_tree in ('', 'none') else ['red'])
                                                     + ([] if blue_tree in ('', 'none') else ['blue'])))"/>
  </include>

  <node if="$(eval not synth and arg('red_tree') not in ('', 'none'))" pkg="auv_bt_exec" type="bt_executive" name="bt_executive_red"
        output="$(arg output)" required="true">
    <param name="scenario" value="$(arg scenario_file)"/>
    <param name="team" value="red"/>
    <param name="tree" value="$(arg red_tree)"/>
    <param name="control_period" value="$(arg control_period)"/>
    <param name="odom_timeout" value="$(arg odom_timeout)"/>
    <param name="btlog_dir" value="$(arg btlog_dir)"/>
    <param name="groot_port" value="$(arg groot_port)"/>
  </node>
  <group if="$(arg synth)">
    <node pkg="auv_bt_exec" type="bt_executive" name="bt_executive_red" output="$(arg output)" required="true">
      <param name="scenario" value="$(arg scenario_file)"/>
      <param name="team" value="red"/>
      <param name="tree" value=""/>
      <param name="control_period" value="$(arg control_period)"/>
      <param name="odom_timeout" value="$(arg odom_timeout)"/>
      <param name="btlog_dir" value="$(arg btlog_dir)"/>
      <param name="groot_port" value="$(arg groot_port)"/>
    </node>
    <!-- bt_synthesizer: ~auto designs at start with the ~scenario ... ~horizon goal below; see
         catkin_ws/src/bt_synth_py/README.md for every parameter, the action and the topics. -->
    <node pkg="bt_synth_py" type="bt_synthesizer" name="bt_synthesizer" output="$(arg output)" required="true">
      <param name="auto" value="true"/>
      <param name="scenario" value="$(arg scenario_file)"/>
      <param name="algorithm" value="$(arg synth_algorithm)"/>
      <param name="budget" value="$(arg synth_budget)"/>
      <param name="seed" value="$(arg synth_seed)"/>
      <param name="start" value="$(arg synth_start)"/>
      <param name="runs" value="$(arg synth_runs)"/>
      <param name="horizon" value="$(arg synth_horizon)"/>
      <param name="output_dir" value="$(arg synth_output_dir)"/>
      <param name="reconstruct" value="$(arg synth_reconstruct)"/>
      <param name="reconstruct_budget" value="$(arg synth_reconstruct_budget)"/>
      <param name="reconstruct_runs" value="$(arg synth_reconstruct_runs)"/>
    </node>
  </group>
  <node if="$(eval arg('blue_tree') not in ('', 'none'))" pkg="auv_bt_exec" type="bt_executive" name="bt_executive_blue"
        output="$(arg output)" required="true">
    <param name="scenario" value="$(arg scenario_file)"/>
    <param name="team" value="blue"/>
    <param name="tree" value="$(arg blue_tree)"/>
    <param name="control_period" value="$(arg control_period)"/>
    <param name="odom_timeout" value="$(arg odom_timeout)"/>
    <param name="btlog_dir" value="$(arg btlog_dir)"/>
    <param name="groot_port" value="$(eval int(arg('groot_port')) + 100 if int(arg('groot_port')) else 0)"/>
  </node>

  <!-- RViz (installed by scripts/setup.sh): fleet markers with each vehicle's recent track and
       its sonar contacts, the coverage grid of each team, the vehicles' tf frames. -->
  <node if="$(arg rviz)" pkg="rviz" type="rviz" name="rviz" args="-d $(dirname)/mission.rviz" output="log"/>

  <!-- Named topics are subscribed at once; the regex finds topics only when it next asks the master,
       so a vehicle's first seconds can be missing (auv_bt_exec.mission_topics; run_mission.sh names them). -->
  <node if="$(eval arg('record') and arg('record_topics') != '')" pkg="rosbag" type="record" name="mission_recorder"
        output="log" args="-O $(arg bag) $(arg record_topics)"/>
  <node if="$(eval arg('record') and arg('record_topics') == '')" pkg="rosbag" type="record" name="mission_recorder"
        output="log"
        args="-O $(arg bag) -e '/clock|/fleet/(state|events|markers|coverage(/.*)?)|/[a-z]+_[0-9]+/(odom|cmd|status|contacts|bt/status|bt/running_xml)'"/>
</launch>
