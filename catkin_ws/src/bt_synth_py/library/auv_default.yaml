# The default mission library for a REMUS-100-class AUV fleet: target search,
# threat estimation, maneuver evasion and pursuit (paper Table 2 and Fig. 8).
# Format: library/FORMAT.md. Units: m, m/s, rad, s.
#
# Vehicle facts the bounds come from: sonar detection range 150 m, a contact is
# classified after a 5 s dwell, strike range 30 m, top speed about 2.7 m/s,
# search swath 2 x 50 m, acoustic comms 500 m.
#
# Leaves act on the vehicle's focus contact: the nearest contact the sonar
# holds (TargetDetected selects it). Times: a condition's judgment time T_i is
# how long it takes to answer from the sensor or shared data it reads; an
# action's execution time t_i is the time it needs to take effect (one leg, one
# manoeuvre); t_c is the cost of passing a tick through one control node.

name: auv_default
description: >-
  Conditions and actions of an AUV team that searches an area, classifies the
  contacts it finds, evades obstacles and threats it cannot engage, and
  pursues and strikes enemies while it has capacity left.

t_c: 0.005

conditions:
  - id: TargetDetected
    description: >-
      SUCCESS when the sonar holds a contact (of any type, classified or not)
      within range; the nearest one becomes the focus contact. FAILURE otherwise.
    judgment_time: 0.4
    ports:
      range: {type: double, default: 150.0, min: 20.0, max: 150.0,
              description: "detection radius considered, m (sonar limit 150 m)"}

  - id: JudgeTargetType
    description: >-
      Judges the focus contact's type from the own sonar classification and
      the reports of teammates within acoustic range. SUCCESS when it is judged
      to be of the given type; FAILURE while it is still unknown or of another type.
    judgment_time: 1.0
    ports:
      type: {type: string, default: enemy, choices: [enemy, friend, obstacle],
             description: "the type the focus contact must have"}

  - id: IsObstacle
    description: SUCCESS when the own sonar has classified the focus contact as an obstacle.
    judgment_time: 0.1

  - id: IsEnemy
    description: SUCCESS when the own sonar has classified the focus contact as an enemy vehicle.
    judgment_time: 0.1

  - id: IsFriend
    description: SUCCESS when the own sonar has classified the focus contact as a friendly vehicle.
    judgment_time: 0.1

  - id: ThreatInRange
    description: SUCCESS when any contact classified as an enemy is within range.
    judgment_time: 0.3
    ports:
      range: {type: double, default: 100.0, min: 30.0, max: 150.0,
              description: "threat radius, m"}

  - id: InPursueRange
    description: SUCCESS when the focus contact is within range, close enough to start a pursuit.
    judgment_time: 0.3
    ports:
      range: {type: double, default: 120.0, min: 20.0, max: 150.0,
              description: "pursue radius, m"}

  - id: InStrikeRange
    description: SUCCESS when the focus contact is within range (at most the 30 m strike range).
    judgment_time: 0.3
    ports:
      range: {type: double, default: 30.0, min: 5.0, max: 30.0,
              description: "strike radius, m"}

  - id: HeadingSatisfied
    description: >-
      SUCCESS when the heading error to the bearing of the focus contact (or of
      the current waypoint when there is no contact) is within tolerance.
    judgment_time: 0.1
    ports:
      tolerance: {type: double, default: 0.1, min: 0.02, max: 0.5,
                  description: "largest accepted heading error, rad"}

  - id: BelowMaxVelocity
    description: SUCCESS when the surge speed is below max_speed, so the vehicle can still accelerate.
    judgment_time: 0.1
    ports:
      max_speed: {type: double, default: 2.5, min: 1.0, max: 2.7,
                  description: "speed regarded as maximum, m/s"}

  - id: CapacityLeft
    description: SUCCESS when at least min_strikes strikes remain (paper Fig. 8, "check the capacity").
    judgment_time: 0.2
    ports:
      min_strikes: {type: int, default: 1, min: 1, max: 10, tunable: false,
                    description: "strikes that must remain"}

  - id: AreaCovered
    description: SUCCESS when the team's shared coverage map shows at least fraction of the area covered.
    judgment_time: 0.5
    ports:
      fraction: {type: double, default: 0.95, min: 0.5, max: 1.0,
                 description: "covered fraction of the search area regarded as done"}

  - id: ObstacleAhead
    description: >-
      SUCCESS when an obstacle lies within range inside plus or minus half_angle
      of the heading. Its FAILURE means the way ahead is clear: under an
      Inverter it guards motion (see safety_conditions).
    judgment_time: 0.2
    ports:
      range: {type: double, default: 40.0, min: 10.0, max: 150.0,
              description: "look-ahead distance, m"}
      half_angle: {type: double, default: 0.6, min: 0.1, max: 1.57,
                   description: "half width of the look-ahead sector, rad"}

  - id: EnergyLow
    description: SUCCESS when the remaining energy is below threshold (a fraction of a full battery).
    judgment_time: 0.1
    ports:
      threshold: {type: double, default: 0.2, min: 0.05, max: 0.5,
                  description: "energy fraction regarded as low"}

  - id: InSafeDomain
    description: >-
      SUCCESS when the vehicle is inside the operating area with at least
      boundary_margin to its edge and at least clearance to every known
      obstacle: the security domain of paper Def. 4.
    judgment_time: 0.3
    safety: true
    ports:
      boundary_margin: {type: double, default: 20.0, min: 5.0, max: 100.0,
                        description: "distance kept from the edge of the operating area, m"}
      clearance: {type: double, default: 15.0, min: 5.0, max: 50.0,
                  description: "distance kept from every known obstacle, m"}

actions:
  - id: Search
    description: >-
      Cooperative search: steers toward the nearest uncovered cell of the
      team's shared coverage map within lookahead, keeping separation from the
      teammates' tracks. RUNNING while uncovered cells remain; SUCCESS when none does.
    execution_time: 10.0
    needs_safety: true
    code: 1
    ports:
      speed: {type: double, default: 1.5, min: 0.5, max: 2.5, description: "search speed, m/s"}
      separation: {type: double, default: 100.0, min: 50.0, max: 300.0,
                   description: "distance kept from teammates' tracks, m (swath 2 x 50 m)"}
      lookahead: {type: double, default: 100.0, min: 20.0, max: 200.0,
                  description: "radius in which the next uncovered cell is chosen, m"}

  - id: ZSearch
    description: >-
      Lawnmower ("Z") search of the vehicle's own sector: parallel legs
      lane_spacing apart. RUNNING while legs remain; SUCCESS after the last one.
    execution_time: 10.0
    needs_safety: true
    code: 2
    ports:
      speed: {type: double, default: 1.5, min: 0.5, max: 2.5, description: "search speed, m/s"}
      lane_spacing: {type: double, default: 100.0, min: 50.0, max: 200.0,
                     description: "distance between legs, m (100 m leaves no gap with a 2 x 50 m swath)"}

  - id: PartitionSearch
    description: >-
      Cooperative search by partition: the team's uncovered area (shared
      coverage map) is split into one share per live vehicle, balanced so
      the shares take about as long, and each vehicle sweeps its own share;
      the split is made again every replan_period, when a teammate is lost,
      or when a vehicle has finished its share. RUNNING while uncovered cells
      remain; SUCCESS when none does.
    execution_time: 10.0
    needs_safety: true
    code: 13
    ports:
      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "search speed, m/s"}
      replan_period: {type: double, default: 30.0, min: 5.0, max: 120.0,
                      description: "time between two splits of the uncovered area, s"}
      strip_bias: {type: double, default: 2.0, min: 1.0, max: 4.0,
                   description: "stretch of the shares along the search lanes (1: round shares)"}

  - id: GoTo
    description: >-
      Drives to the waypoint (x, y) at speed. RUNNING on the way; SUCCESS within
      acceptance_radius.
    execution_time: 20.0
    needs_safety: true
    code: 3
    ports:
      x: {type: double, description: "waypoint east coordinate, m (ENU)"}
      y: {type: double, description: "waypoint north coordinate, m (ENU)"}
      speed: {type: double, default: 1.5, min: 0.5, max: 2.5, description: "transit speed, m/s"}
      acceptance_radius: {type: double, default: 10.0, min: 2.0, max: 50.0,
                          description: "distance at which the waypoint counts as reached, m"}

  - id: Pursue
    description: >-
      Closes on the focus contact at speed: pure pursuit aiming lead_time ahead
      of it (guidance pure), or proportional navigation turning nav_gain times
      the line-of-sight rate (guidance pn). RUNNING while farther than standoff;
      SUCCESS within standoff; FAILURE when the contact is lost.
    execution_time: 15.0
    needs_safety: true
    code: 4
    reacts: true
    ports:
      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "pursuit speed, m/s"}
      standoff: {type: double, default: 25.0, min: 5.0, max: 30.0,
                 description: "distance at which the pursuit ends, m (inside the 30 m strike range)"}
      lead_time: {type: double, default: 5.0, min: 0.0, max: 30.0,
                  description: "how far ahead along the contact's track to aim (pure guidance), s"}
      guidance: {type: string, default: pure, choices: [pure, pn],
                 description: "pure: pure/lead pursuit of the aim point; pn: proportional navigation"}
      nav_gain: {type: double, default: 3.0, min: 2.0, max: 5.0,
                 description: "navigation constant N of pn guidance (turn rate = N x LOS rate), dimensionless"}

  - id: Strike
    description: >-
      Fires one strike at the focus contact. SUCCESS on a hit; FAILURE on a
      miss, with the contact beyond strike range (30 m) or with no capacity left.
    execution_time: 2.0
    needs_safety: false
    code: 5
    reacts: true

  - id: EvadeThreat
    description: >-
      Mobile evasion (paper Table 2): turns away from the focus contact at speed
      until it is clearance away. RUNNING while closer; SUCCESS on reaching
      clearance; FAILURE when started with the contact already beyond clearance
      or with no focus contact. It is the manoeuvre that restores safety, so it
      needs no guard.
    execution_time: 8.0
    needs_safety: false
    code: 6
    reacts: true
    ports:
      speed: {type: double, default: 2.5, min: 0.5, max: 2.7, description: "evasion speed, m/s"}
      clearance: {type: double, default: 80.0, min: 20.0, max: 150.0,
                  description: "distance to open from the contact, m"}

  - id: AvoidObstacle
    description: >-
      Steers around the obstacle ahead, turning at least turn_angle toward the
      clearer side at speed. RUNNING while an obstacle is within clearance ahead;
      SUCCESS when clear; FAILURE when nothing is ahead. Restores safety, so it
      needs no guard.
    execution_time: 5.0
    needs_safety: false
    code: 7
    ports:
      speed: {type: double, default: 1.0, min: 0.3, max: 2.0, description: "avoidance speed, m/s"}
      turn_angle: {type: double, default: 0.8, min: 0.2, max: 1.57,
                   description: "smallest heading change, rad"}
      clearance: {type: double, default: 40.0, min: 10.0, max: 100.0,
                  description: "distance ahead that must be clear, m"}

  - id: Accelerate
    description: >-
      Raises the commanded speed by step per tick up to max_speed. RUNNING
      while below it; SUCCESS when the commanded speed reaches it.
    execution_time: 2.0
    needs_safety: true
    code: 8
    ports:
      step: {type: double, default: 0.5, min: 0.1, max: 1.0, description: "speed increment per tick, m/s"}
      max_speed: {type: double, default: 2.5, min: 1.0, max: 2.7, description: "target speed, m/s"}

  - id: AdjustHeading
    description: >-
      Turns toward the bearing of the focus contact (or of the current
      waypoint) at speed. RUNNING until within tolerance; then SUCCESS.
    execution_time: 3.0
    needs_safety: true
    code: 9
    ports:
      tolerance: {type: double, default: 0.1, min: 0.02, max: 0.5, description: "heading error accepted, rad"}
      speed: {type: double, default: 1.0, min: 0.3, max: 2.0, description: "speed while turning, m/s"}

  - id: Track
    description: >-
      Shadows the focus contact at distance, matching its course. RUNNING while
      the contact is held; FAILURE when it is lost.
    execution_time: 10.0
    needs_safety: true
    code: 10
    reacts: true
    ports:
      distance: {type: double, default: 60.0, min: 20.0, max: 150.0,
                 description: "distance kept from the contact, m"}
      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "largest tracking speed, m/s"}

  - id: ReturnHome
    description: >-
      Drives to the vehicle's home point at speed. RUNNING on the way; SUCCESS
      within acceptance_radius.
    execution_time: 30.0
    needs_safety: true
    code: 11
    ports:
      speed: {type: double, default: 1.5, min: 0.5, max: 2.5, description: "transit speed, m/s"}
      acceptance_radius: {type: double, default: 10.0, min: 5.0, max: 50.0,
                          description: "distance at which home counts as reached, m"}

  - id: Hold
    description: Commands zero speed, keeping heading and depth. Always SUCCESS; needs no guard.
    execution_time: 1.0
    needs_safety: false
    code: 12

# The security domain (paper Def. 4): a needs_safety action must be reached
# only after one of these has returned the status given. InSafeDomain (marked
# `safety: true` above) guards when it succeeds; ObstacleAhead guards when it
# fails, i.e. as Inverter(ObstacleAhead) before the action in a sequence.
safety_conditions:
  - InSafeDomain
  - {id: ObstacleAhead, safe_when: failure}

# Pre-groups g = [a_g, c_g]: a branch of a subtask's subtree takes one action
# of a group and conditions (or their Inverter) of the same group.
groups:
  - id: evade_obstacle
    description: "Table 2: the target is an obstacle -> mobile evasion"
    conditions: [IsObstacle, ObstacleAhead]
    actions: [EvadeThreat, AvoidObstacle]

  - id: accelerate
    description: "Table 2: non-maximum velocity -> accelerate"
    conditions: [BelowMaxVelocity, InSafeDomain]
    actions: [Accelerate]

  - id: adjust_heading
    description: "Table 2: heading not satisfied (Inverter(HeadingSatisfied)) -> adjust heading"
    conditions: [HeadingSatisfied, InSafeDomain]
    actions: [AdjustHeading]

  - id: pursue
    description: "Table 2: in pursue range -> pursue; with the capacity check of Fig. 8"
    conditions: [InPursueRange, CapacityLeft, InSafeDomain]
    actions: [Pursue]

  - id: strike
    description: "Fig. 8: strike an enemy in strike range while capacity is left"
    conditions: [InStrikeRange, CapacityLeft, IsEnemy]
    actions: [Strike]

  - id: judge_threat
    description: "Fig. 8: judge the target type; evade an enemy one cannot engage"
    conditions: [JudgeTargetType, IsEnemy, ThreatInRange, CapacityLeft]
    actions: [EvadeThreat]

  - id: track_contact
    description: "Keep a detected contact under observation while its type is judged"
    conditions: [TargetDetected, JudgeTargetType, IsEnemy, IsFriend, InSafeDomain]
    actions: [Track, AdjustHeading]

  - id: search_area
    description: "Search the area until it is covered or a target is found"
    conditions: [AreaCovered, TargetDetected, InSafeDomain]
    actions: [Search, ZSearch, PartitionSearch]

  - id: avoid_collision
    description: "An obstacle ahead -> steer around it or stop"
    conditions: [ObstacleAhead, InSafeDomain]
    actions: [AvoidObstacle, Hold]

  - id: return_home
    description: "Low energy or the area covered -> return home, else hold"
    conditions: [EnergyLow, AreaCovered, InSafeDomain, ObstacleAhead]
    actions: [ReturnHome, Hold]

  - id: transit
    description: "Move to a waypoint when the way is clear"
    conditions: [InSafeDomain, ObstacleAhead]
    actions: [GoTo]

# The four subtrees of the paper's Fig. 5.
subtasks:
  - id: TS
    name: target search
    description: Cover the area and find contacts.
    groups: [search_area, accelerate, return_home, transit]

  - id: TE
    name: threat estimation
    description: Judge what a detected contact is and whether it threatens the vehicle.
    groups: [judge_threat, track_contact, adjust_heading]

  - id: ME
    name: maneuver evasion
    description: Keep clear of obstacles and of threats the vehicle cannot engage.
    groups: [evade_obstacle, avoid_collision]

  - id: PT
    name: pursuing target
    description: Close on an enemy and strike it.
    groups: [pursue, strike, adjust_heading, accelerate]

reference_trees:
  adversarial: ../trees/reference_fig8.xml
