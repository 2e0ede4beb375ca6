t_c: 0.01
horizon: 60
conditions:
  - id: Near
    description: near
    judgement_time: 1.0
actions:
  - id: Chase
    description: chase
    execution_time: 10.0
    needs_safety: true
    code: 1
    ports:
      speed: {type: double, default: 2.0, minimum: 0.5, description: "m/s"}
safety_conditions: []
groups:
  - id: chase
    conditions: [Near]
    actions: [Chase]
subtasks:
  - id: PT
    name: pursuing target
    groups: [chase]
