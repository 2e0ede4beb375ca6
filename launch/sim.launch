<!-- Fleet simulator alone. Examples:
       roslaunch launch/sim.launch
       roslaunch launch/sim.launch scenario:=test_six real_time_factor:=10
       roslaunch launch/sim.launch scenario_file:=/path/to/my_world.yaml seed:=3 -->
<launch>
  <arg name="scenario" default="default" doc="name of a scenario shipped in auv_dynamics_cpp/scenarios"/>
  <arg name="scenario_file" default="$(find auv_dynamics_cpp)/scenarios/$(arg scenario).yaml"
       doc="path of the scenario YAML file (overrides scenario)"/>
  <arg name="seed" default="-1" doc="world seed (up to 64 bits); -1 uses the scenario's seed"/>
  <arg name="real_time_factor" default="1.0" doc="sim seconds per wall second; 0 runs as fast as possible"/>
  <arg name="use_sim_time" default="true"/>
  <arg name="dt" default="0" doc="physics step (s); 0: the scenario's dt"/>
  <arg name="wait_for_teams" default="" doc="teams whose vehicles must all have a commander before sim time starts"/>
  <arg name="output" default="screen"/>
  <arg name="respawn" default="false"
       doc="restart fleet_sim when it dies (false: a dead simulator ends the launch, it is required)"/>

  <param name="/use_sim_time" value="$(arg use_sim_time)"/>
  <node pkg="auv_dynamics_cpp" type="fleet_sim" name="fleet_sim" output="$(arg output)"
        required="$(eval not arg('respawn'))" respawn="$(arg respawn)" respawn_delay="1.0">
    <param name="scenario" value="$(arg scenario_file)"/>
    <param name="seed" type="str" value="$(arg seed)"/>
    <param name="real_time_factor" value="$(arg real_time_factor)"/>
    <param name="wait_for_teams" value="$(arg wait_for_teams)"/>
    <param name="dt" value="$(arg dt)"/>
  </node>
</launch>
