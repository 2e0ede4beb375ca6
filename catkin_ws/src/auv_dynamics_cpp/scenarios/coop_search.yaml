# Cooperative search (paper §5.1, Fig. 7): six red AUVs search a 1.2 km x
# 0.6 km area with four obstacles within the time budget; two blue threats
# lie moored in it, between two search lanes, and strike any red vehicle that
# comes within strike range. Sized so that a lawnmower ("Z") search at 2 m/s
# covers roughly 85 % of the area in the time budget (each vehicle's strip is
# 200 m wide: two 500 m legs).
# The mission section is read by bt_synth (bt_synth/scenario.py).
name: coop_search
description: Six red AUVs search an obstructed area containing two moored blue threats
seed: 11
time_budget: 560.0
dt: 0.02
area: {x_min: 0.0, x_max: 1200.0, y_min: 0.0, y_max: 600.0}
obstacles:
  - {x: 250.0, y: 260.0, radius: 30.0}
  - {x: 650.0, y: 420.0, radius: 25.0}
  - {x: 850.0, y: 180.0, radius: 35.0}
  - {x: 1050.0, y: 470.0, radius: 20.0}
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
  capacity: 2
  damage: 0.5
  destroy_below: 0.3
  reload_time: 2.0
coverage:
  cell_size: 10.0
  update_period: 0.2
  revisit_time: 10.0
randomize:
  position_sigma: 8.0
  yaw_sigma: 0.05
  obstacle_sigma: 15.0
teams:
  red:
    vehicles:
      - {start: [50.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [250.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [450.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [650.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [850.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
      - {start: [1050.0, 30.0, 1.5707963], role: searcher, L: 1.0, speed: 1.5}
  blue:
    vehicles:
      - {start: [400.0, 330.0, 0.0], role: threat, L: 1.0, speed: 0.0}
      - {start: [1000.0, 300.0, 3.1415927], role: threat, L: 1.0, speed: 0.0}
mission:
  metric: search
  team: red
  manual_tree: coop_search_manual.xml
  opponent_trees: {blue: moored_threat.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 16
  weights: {task: 1.0, time: 0.1}
  overlap_penalty: 0.5
  # A run in which a red vehicle comes within 5 m of an obstacle or of the
  # area's edge counts as unsafe, like a touch (S_r = -inf): about 2 s at top
  # speed, too near to turn away. The manual tree keeps at least 7 m (64
  # runs of seed 1000 and 4 runs of each seed 0-9).
  safety_margin: 5.0
