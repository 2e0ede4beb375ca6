# Adversarial engagement (paper §5.2, Eq. 2): four red AUVs against four blue
# AUVs in a 1 km square with three obstacles. Red waits together in its
# staging area in the west; blue's pickets are spread over the east at
# different distances from it and converge on it at full speed
# (blue_adversarial.xml: avoid, strike, pursue, advance), so they arrive one
# by one. Engaging pays: a red team that meets each picket together disables
# it before the next one comes (the hand-designed tree, Eq. 2 about +0.14 on
# the 16 runs of seed 1000), one that holds, strikes only what comes within
# range or only evades is beaten in detail or caught (Eq. 2 -0.7 to -0.03), and
# fleeing cannot outrun pursuers as fast as the evader. The task benefit is
# Eq. 2 at the end of the run: sum over red of L_i * v_i minus sum over blue
# of L_j * v_j (v: survival probability, 0 once disabled), divided by the red
# total of L. The mission section is read by bt_synth (bt_synth/scenario.py).
name: adversarial
description: Four red AUVs in a staging area against four blue pickets that converge on it one by one
seed: 23
time_budget: 400.0
dt: 0.02
area: {x_min: 0.0, x_max: 1000.0, y_min: 0.0, y_max: 1000.0}
obstacles:
  - {x: 420.0, y: 300.0, radius: 25.0}
  - {x: 560.0, y: 640.0, radius: 30.0}
  - {x: 300.0, y: 780.0, radius: 20.0}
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
  position_sigma: 15.0
  yaw_sigma: 0.1
  obstacle_sigma: 15.0
teams:
  red:
    vehicles:
      - {start: [210.0, 500.0, 0.0], role: striker, L: 1.0, speed: 0.0}
      - {start: [150.0, 440.0, 0.0], role: striker, L: 1.0, speed: 0.0}
      - {start: [150.0, 560.0, 0.0], role: striker, L: 1.0, speed: 0.0}
      - {start: [90.0, 500.0, 0.0], role: striker, L: 1.0, speed: 0.0}
  blue:
    vehicles:
      - {start: [480.0, 700.0, 3.1415927], role: picket, L: 1.0, speed: 1.5}
      - {start: [650.0, 250.0, 3.1415927], role: picket, L: 1.0, speed: 1.5}
      - {start: [820.0, 600.0, 3.1415927], role: picket, L: 1.0, speed: 1.5}
      - {start: [950.0, 350.0, 3.1415927], role: picket, L: 1.0, speed: 1.5}
mission:
  metric: adversarial
  team: red
  manual_tree: adversarial_manual.xml
  opponent_trees: {blue: blue_adversarial.xml}
  control_period: 1.0
  physics_dt: 0.05
  runs: 16
  weights: {task: 1.0, time: 0.1}
  # A run in which a red vehicle comes within 5 m of an obstacle or of the
  # area's edge counts as unsafe, like a touch (S_r = -inf), as in
  # coop_search; the manual tree keeps at least 18 m (64 runs of seed 1000).
  safety_margin: 5.0
  # Its runs disagree: 4 runs per evaluation rank trees largely by chance
  # (campaign trees at 1.02-1.15 of the manual tree on their own runs,
  # 0.76-0.96 on unseen ones), so a search confirms a tree better than its
  # incumbent on 8 more runs before it moves on, charged 8 / 4 evaluations
  # (docs/SEARCH.md, "Confirmation runs, measured").
  confirmation_runs: 8
