t_c: 0.01
conditions:
  - id: Near
    description: near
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
    conditions: [Near]
    actions: []
  - id: idle
    conditions: []
    actions: [Chase]
subtasks:
  - id: PT
    name: pursuing target
    groups: []
