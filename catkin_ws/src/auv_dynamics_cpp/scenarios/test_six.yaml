# Small world for the rostest and the gtests: 3 red and 3 blue vehicles in a
# 1 km square with three obstacles. red_0 starts 20 m west of obstacles[0]
# heading east, so driving it straight on produces a collision.
name: test_six
description: Six-vehicle test world (rostest, gtests)
seed: 7
time_budget: 120.0
dt: 0.02
area: {x_min: 0.0, x_max: 1000.0, y_min: 0.0, y_max: 1000.0}
obstacles:
  - {x: 300.0, y: 200.0, radius: 10.0}
  - {x: 700.0, y: 700.0, radius: 25.0}
  - {x: 500.0, y: 850.0, radius: 15.0}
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
teams:
  red:
    vehicles:
      - {start: [270.0, 200.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [250.0, 450.0, 0.0], role: searcher, L: 1.0, speed: 1.0}
      - {start: [250.0, 650.0, 1.5707963], role: striker, L: 2.0, speed: 1.0}
  blue:
    vehicles:
      - {start: [750.0, 300.0, 3.1415927], role: defender, L: 1.0, speed: 1.0}
      - {start: [750.0, 450.0, 3.1415927], role: defender, L: 1.0, speed: 1.0}
      - {start: [600.0, 550.0, -1.5707963], role: target, L: 3.0, speed: 0.0}
