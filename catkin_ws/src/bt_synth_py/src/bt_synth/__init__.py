"""bt_synth: automatic behavior-tree design for multi-AUV missions.

Data flows one way: library + scenario -> search -> XML -> executive -> bag ->
analysis. The modules follow that flow: `tree` and `nodes` (values and node
types), `groot` (XML), `library` (mission libraries), `engine` (batched
ticking), `analysis` (static τ / safety analysis), later `fitness`, `mcts`,
`qpso` and the CLI in `cli`. Nothing here needs a roscore.
"""
