# Cooperative search in the paper's setting (§5.1, Fig. 7): six red AUVs
# search a 1.2 km x 0.6 km area within the time budget, from a randomly
# generated initial context. Each run's seed draws
#   - every red start position uniformly in the area inset 30 m from its
#     edges, 30 m or more from every obstacle's edge (redrawn until so),
#     and every red start heading uniformly
#     in [-pi, pi): the vehicles are anywhere, facing anywhere;
#   - the four obstacles' centres uniformly in the area (each circle wholly
#     inside it, clear of the two threats), radii as listed.
# The two blue threats stay moored where the file puts them and strike any
# red vehicle that comes within strike range.
# The physical limit: area / (swath x speed x vehicles) = 720,000 m^2 /
# (100 m x 2 m/s x 6) = 600 s of sweeping with no turn, transit or overlap.
# The time budget (1000 s) is the horizon at which the cooperative search
# (PartitionSearch, coop_search_random_manual.xml) covers about 95 % of the
# area over 16 seeded runs; the lawnmower has finished its pattern by then.
# The red starts listed are used only when 100 draws all land in obstacles.
# The mission section is read by bt_synth (bt_synth/scenario.py).
name: coop_search_random
description: Six red AUVs from random starts search an area with random obstacles and two moored blue threats
seed: 11
time_budget: 1000.0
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
  uniform_start_team: red
  uniform_start_margin: 30.0
  uniform_obstacles: true
teams:
  red:
    vehicles:
      - {start: [100.0, 100.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [600.0, 100.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [1100.0, 100.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [100.0, 500.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [600.0, 500.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [1100.0, 500.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
  blue:
    vehicles:
      - {start: [400.0, 330.0, 0.0], role: threat, L: 1.0, speed: 0.0}
      - {start: [1000.0, 300.0, 3.1415927], role: threat, L: 1.0, speed: 0.0}
mission:
  metric: search
  team: red
  manual_tree: coop_search_random_manual.xml
  opponent_trees: {blue: moored_threat.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 16
  weights: {task: 1.0, time: 0.1}
  overlap_penalty: 0.5
  # A run in which a red vehicle comes within 3 m of an obstacle or of the
  # area's edge counts as unsafe, like a touch (S_r = -inf), so a search sees
  # the near misses of a tree before its rarer touches. 3 m, not coop_search's
  # 5: random obstacles may stand near the edge, and the manual tree keeps at
  # least 5.0 m in 64 runs of seed 1000 (6.7 m in the first 16).
  safety_margin: 3.0
