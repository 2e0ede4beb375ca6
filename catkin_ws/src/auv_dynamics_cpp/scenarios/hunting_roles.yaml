# Cooperative hunting with roles (paper §3, §5.1): the world of hunting.yaml;
# red_0 and red_1 patrol (search and pursue), red_2 is the trap (waits in the
# middle, pursues what comes near); one tree is designed per role.
# Three red AUVs intercept one blue evader in
# an 800 m square. The evader patrols a loop in the middle until a red vehicle
# is classified within 120 m, then flees at up to 1.5 m/s (evader.xml); red is
# faster (2.5 m/s) but must find it first. An interception is a red vehicle within 15 m of the
# evader; the task benefit rewards an early interception, and the closest
# approach when there is none (see bt_synth/fitness.py).
name: hunting_roles
description: Three red AUVs in two roles (patrol, trap) intercept one fleeing blue evader
seed: 41
time_budget: 400.0
dt: 0.02
area: {x_min: 0.0, x_max: 800.0, y_min: 0.0, y_max: 800.0}
obstacles:
  - {x: 250.0, y: 520.0, radius: 25.0}
  - {x: 560.0, y: 300.0, radius: 30.0}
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
  position_sigma: 20.0
  yaw_sigma: 0.2
  obstacle_sigma: 10.0
teams:
  red:
    vehicles:
      - {start: [80.0, 80.0, 0.7853982], role: hunter, L: 1.0, speed: 1.5}
      - {start: [720.0, 80.0, 2.3561945], role: hunter, L: 1.0, speed: 1.5}
      - {start: [400.0, 720.0, -1.5707963], role: hunter, L: 1.0, speed: 1.5}
  blue:
    vehicles:
      - {start: [400.0, 400.0, 0.0], role: evader, L: 1.0, speed: 1.0, max_speed: 1.5}
mission:
  metric: hunting
  team: red
  manual_tree: hunting_manual.xml
  opponent_trees: {blue: evader.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 16
  weights: {task: 1.0, time: 0.1}
  target: blue_0
  intercept_range: 15.0
  roles:
    patrol: {vehicles: [red_0, red_1], manual_tree: hunting_patrol.xml}
    trap: {vehicles: [red_2], manual_tree: hunting_trap.xml}
