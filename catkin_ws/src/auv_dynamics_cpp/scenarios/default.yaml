# Default world: 6 red and 6 blue REMUS 100 vehicles in a 2 km x 2 km area
# with five obstacles. Used by launch/sim.launch when no scenario is given and
# by the benchmarks (12 vehicles at 50 Hz).
name: default
description: Twelve-vehicle red/blue world, 2 km square, five obstacles
seed: 1
time_budget: 600.0
dt: 0.02
area: {x_min: 0.0, x_max: 2000.0, y_min: 0.0, y_max: 2000.0}
obstacles:
  - {x: 600.0, y: 700.0, radius: 30.0}
  - {x: 1000.0, y: 1000.0, radius: 50.0}
  - {x: 1400.0, y: 600.0, radius: 25.0}
  - {x: 700.0, y: 1500.0, radius: 40.0}
  - {x: 1500.0, y: 1400.0, radius: 35.0}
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
control:
  speed_gains: {kp: 15.0, ki: 1.5, kd: 1.2}
  heading_gains: {kp: 20.0, ki: 0.2, kd: 0.8}
  speed_period: 0.4
  heading_period: 0.04
  heading_rate_lead: 1.75
  command_timeout: 1.0
randomize:
  position_sigma: 10.0
  yaw_sigma: 0.1
teams:
  red:
    vehicles:
      - {start: [200.0, 300.0, 0.7853982], role: searcher, L: 1.0, speed: 1.5}
      - {start: [200.0, 600.0, 0.7853982], role: searcher, L: 1.0, speed: 1.5}
      - {start: [200.0, 900.0, 0.0], role: searcher, L: 1.0, speed: 1.5}
      - {start: [200.0, 1200.0, 0.0], role: striker, L: 2.0, speed: 1.5}
      - {start: [200.0, 1500.0, -0.7853982], role: striker, L: 2.0, speed: 1.5}
      - {start: [200.0, 1800.0, -0.7853982], role: striker, L: 2.0, speed: 1.5}
  blue:
    vehicles:
      - {start: [1800.0, 300.0, 2.3561945], role: defender, L: 1.0, speed: 1.5}
      - {start: [1800.0, 600.0, 2.3561945], role: defender, L: 1.0, speed: 1.5}
      - {start: [1800.0, 900.0, 3.1415927], role: defender, L: 1.0, speed: 1.5}
      - {start: [1800.0, 1200.0, 3.1415927], role: defender, L: 1.0, speed: 1.5}
      - {start: [1800.0, 1500.0, -2.3561945], role: target, L: 3.0, speed: 0.5}
      - {start: [1800.0, 1800.0, -2.3561945], role: target, L: 3.0, speed: 0.5}
