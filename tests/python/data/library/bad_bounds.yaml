t_c: 0.01
conditions:
  - id: Near
    description: near
    judgment_time: 1.0
    ports:
      range: {type: double, default: 50.0, min: 100.0, max: 10.0, description: "radius, m"}
  - id: Far
    description: far
    judgment_time: 1.0
    ports:
      range: {type: double, default: 200.0, min: 10.0, max: 150.0, description: "radius, m"}
actions:
  - id: Chase
    description: chase
    execution_time: 10.0
    needs_safety: true
    code: 1
    ports:
      speed: {type: double, default: 2.0, min: slow, max: 2.5, description: "m/s"}
      label: {type: string, default: x, min: 1, description: "a label"}
      count: {type: int, default: 1.5, description: "how many"}
safety_conditions: []
groups:
  - id: chase
    conditions: [Near]
    actions: [Chase]
subtasks:
  - id: PT
    name: pursuing target
    groups: [chase]
