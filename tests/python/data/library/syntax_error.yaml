t_c: 0.01
conditions:
  - id: Near
    description: near
    judgment_time: [1.0
actions: []
