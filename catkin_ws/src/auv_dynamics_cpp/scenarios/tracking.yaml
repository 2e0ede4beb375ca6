# Cooperative tracking (paper §5.1): two red AUVs keep a moving blue target in
# sonar range. The target patrols a 600 m square loop of waypoints at 1.5 m/s
# (target_patrol.xml) past two obstacles; it starts about 130 m ahead of the red
# pair, inside sonar range, and pulls away at its top speed. The task benefit is the
# fraction of the time budget during which at least one red vehicle holds the
# target on sonar.
name: tracking
description: Two red AUVs keep a patrolling blue target in sonar range
seed: 37
time_budget: 400.0
dt: 0.02
area: {x_min: 0.0, x_max: 1000.0, y_min: 0.0, y_max: 1000.0}
obstacles:
  - {x: 800.0, y: 500.0, radius: 25.0}
  - {x: 480.0, y: 820.0, radius: 30.0}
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
  hit_probability: 0.7
  capacity: 0
  damage: 0.5
  destroy_below: 0.3
  reload_time: 2.0
coverage:
  cell_size: 10.0
  update_period: 0.2
  revisit_time: 10.0
randomize:
  position_sigma: 10.0
  yaw_sigma: 0.1
  obstacle_sigma: 10.0
teams:
  red:
    vehicles:
      - {start: [150.0, 220.0, 0.0], role: tracker, L: 1.0, speed: 1.0}
      - {start: [180.0, 140.0, 0.4], role: tracker, L: 1.0, speed: 1.0}
  blue:
    vehicles:
      - {start: [300.0, 250.0, 0.0], role: target, L: 1.0, speed: 1.5, max_speed: 1.5}
mission:
  metric: tracking
  team: red
  manual_tree: tracking_manual.xml
  opponent_trees: {blue: target_patrol.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 16
  weights: {task: 1.0, time: 0.1}
  target: blue_0
