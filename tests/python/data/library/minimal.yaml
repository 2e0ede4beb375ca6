# A small library with round times for the analysis tests.
name: minimal
t_c: 0.01

conditions:
  - id: Near
    description: SUCCESS when the focus contact is within range.
    judgment_time: 1.0
    ports:
      range: {type: double, default: 50.0, min: 10.0, max: 100.0, description: "radius, m"}
  - id: Armed
    description: SUCCESS while capacity is left.
    judgment_time: 2.0
  - id: Hostile
    description: SUCCESS when the focus contact is hostile.
    judgment_time: 4.0
  - id: Safe
    description: SUCCESS inside the security domain.
    judgment_time: 0.5
    safety: true
  - id: Blocked
    description: SUCCESS when an obstacle is ahead.
    judgment_time: 0.25

actions:
  - id: Chase
    description: Chases the focus contact.
    execution_time: 10.0
    needs_safety: true
    code: 1
    ports:
      speed: {type: double, default: 2.0, min: 0.5, max: 2.5, description: "m/s"}
  - id: Flee
    description: Turns away from the focus contact.
    execution_time: 8.0
    needs_safety: false
    code: 2
  - id: Patrol
    description: Patrols the area.
    execution_time: 20.0
    needs_safety: true
    code: 3
  - id: Wait
    description: Stops.
    execution_time: 1.0
    needs_safety: false
    code: 4

safety_conditions:
  - Safe
  - {id: Blocked, safe_when: failure}

groups:
  - id: chase
    conditions: [Near, Armed, Safe]
    actions: [Chase]
  - id: flee
    description: a hostile contact -> flee
    conditions: [Hostile]
    actions: [Flee, Wait]

subtasks:
  - id: PT
    name: pursuing target
    groups: [chase]
  - id: ME
    name: maneuver evasion
    groups: [flee]
