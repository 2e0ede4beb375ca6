t_c: fast
conditions:
  - id: Near
    description: near
    judgment_time: "1.0"
    safety: yes please
actions:
  - id: Chase
    description: chase
    execution_time: 10.0
    needs_safety: 1
    code: 1
    ports:
      speed: {type: float, description: "m/s"}
safety_conditions: Near
groups:
  - id: chase
    conditions: Near
    actions: [Chase]
subtasks:
  - PT
