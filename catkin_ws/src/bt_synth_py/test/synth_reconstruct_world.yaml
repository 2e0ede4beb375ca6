# World of the task-reconstruction rostest (synth_reconstruct.test): three red AUVs search a
# 600 m x 300 m area; one blue vehicle lies moored 15 m behind red_0's start, inside the strike
# range, so the checker can disable red_0 through /fleet/strike (every strike fired hits and
# destroys). No randomised starts, so the distance is exact.
name: synth_reconstruct_world
description: Three red searchers, one of them next to a moored blue vehicle (reconstruction rostest)
seed: 5
time_budget: 300.0
dt: 0.02
area: {x_min: 0.0, x_max: 600.0, y_min: 0.0, y_max: 300.0}
obstacles: []
sensors:
  sonar_range: 150.0
  detection_prob_per_s: 0.8
  classification_dwell: 5.0
  swath_half_width: 50.0
  comms_range: 500.0
  update_period: 0.1
  max_contacts: 16
engagement:
  strike_range: 30.0
  hit_probability: 1.0
  capacity: 2
  damage: 1.0
  destroy_below: 0.5
  reload_time: 2.0
coverage:
  cell_size: 10.0
  update_period: 0.2
  revisit_time: 10.0
teams:
  red:
    vehicles:
      - {start: [60.0, 40.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [300.0, 40.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [500.0, 40.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
  blue:
    vehicles:
      - {start: [60.0, 25.0, 1.5707963], role: threat, L: 1.0, speed: 0.0}
mission:
  metric: search
  team: red
  manual_tree: coop_search_manual.xml
  opponent_trees: {blue: moored_threat.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 4
  weights: {task: 1.0, time: 0.1}
  overlap_penalty: 0.5
