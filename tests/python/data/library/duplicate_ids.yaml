t_c: 0.01
conditions:
  - id: Near
    description: near
    judgment_time: 1.0
    ports:
      range: {type: double, default: 50.0, description: "radius, m"}
      range: {type: double, default: 80.0, description: "radius again, m"}
  - id: Chase
    description: a condition named like the action below
    judgment_time: 1.0
actions:
  - id: Chase
    description: chase
    execution_time: 10.0
    needs_safety: true
    code: 1
safety_conditions: []
groups:
  - id: chase
    conditions: [Near, Chase, Chase]
    actions: [Chase]
  - id: chase
    conditions: [Chase]
    actions: [Chase]
subtasks:
  - id: PT
    name: pursuing target
    groups: [chase]
  - id: PT
    name: pursuing target again
    groups: [chase]
