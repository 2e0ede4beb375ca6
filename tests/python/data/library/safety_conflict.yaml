t_c: 0.01
conditions:
  - id: Safe
    description: inside the security domain
    judgment_time: 0.5
    safety: true
  - id: Blocked
    description: an obstacle is ahead
    judgment_time: 0.25
actions:
  - id: Chase
    description: chase
    execution_time: 10.0
    needs_safety: true
    code: 1
safety_conditions:
  - {id: Safe, safe_when: failure}
  - {id: Blocked, safe_when: never}
  - Chase
groups:
  - id: chase
    conditions: [Safe]
    actions: [Chase]
subtasks:
  - id: PT
    name: pursuing target
    groups: [chase]
reference_trees:
  adversarial: no_such_tree.xml
