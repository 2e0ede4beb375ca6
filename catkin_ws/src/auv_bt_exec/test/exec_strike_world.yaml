# World of the strike rostest (exec_strike.test): red_0 sits 20 m from the moored blue_0 (inside
# the 30 m strike range) and 300 m from blue_1 (outside it). Every strike that is fired hits
# (hit_probability 1) and halves the target's survival; no randomised starts, so the
# distances are exact.
name: exec_strike_world
description: One red vehicle between a near and a far moored blue vehicle (strike rostest)
seed: 3
time_budget: 120.0
dt: 0.02
area: {x_min: 0.0, x_max: 600.0, y_min: 0.0, y_max: 400.0}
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
  damage: 0.5
  destroy_below: 0.1
  reload_time: 2.0
coverage:
  cell_size: 10.0
  update_period: 0.2
  revisit_time: 10.0
teams:
  red:
    vehicles:
      - {start: [100.0, 200.0, 0.0], role: searcher, L: 1.0, speed: 0.0}
  blue:
    vehicles:
      - {start: [120.0, 200.0, 3.1415927], role: threat, L: 1.0, speed: 0.0}
      - {start: [400.0, 200.0, 3.1415927], role: threat, L: 1.0, speed: 0.0}
