#!/usr/bin/env bash
# The main job on the shipped default mission scenario (coop_search_random,
# the paper's six-AUV cooperative search from a randomly generated initial
# context: starts, headings and obstacles drawn from each run's seed; its
# hand-designed tree searches with PartitionSearch): design a tree with MCTS-QPSO, write it
# as Groot XML, score it against the hand-designed tree on unseen seeds and
# analyse it statically. Data flows one way: library + scenario -> search ->
# XML -> evaluation -> analysis.
#
#   make demo                                   default settings below
#   make demo SCENARIO=hunting BUDGET=200       any shipped scenario, larger budget
#   make demo SCENARIO=coop_search START=manual  improve the hand-designed tree instead of
#                                                designing from nothing (bt-synth synth --start)
#
# The search's result depends strongly on its seed and budget. Measured on
# 2026-12-25 (make demo defaults: coop_search_random, seed 2, 200 evaluations
# x 4 runs): the designed tree scored 0.981 of the manual tree's fitness on
# its own 4 runs and 0.989 on the 16 unseen runs (coverage 93.5 % against
# 95.1 %), 0 of 16 unsafe; the whole demo took 1 min 9 s on a quiet 2-core
# machine, the search 40 s of it. (The day before, without the local
# climb's revivals, the same seed's tree scored 0.990 and 1.003.) Earlier,
# before reflexes were committed manoeuvres, the same seed handed back a
# tree that collided in 2 of the 16 unseen runs: 4 runs per evaluation do
# not show every hazard of a random start. The report's validation block
# says why it has no income there: the hand-designed tree itself is unsafe
# in 1 of the 16 validation runs.
# On coop_search (vehicles at the mouths of their lawnmower strips, a 5 m
# safety margin), SCENARIO=coop_search SEED=0 START=manual improves the
# hand-designed tree: 1.047 on its runs, 1.036 on the 16 unseen runs, safe in
# all of them (docs/SEARCH.md, scenario targets).
set -eo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
source env.sh

scenario=${SCENARIO:-coop_search_random}
budget=${BUDGET:-200}
runs=${RUNS:-4}
seed=${SEED:-2}
start=${START:-}
out=${OUT:-results/demo}
lib=catkin_ws/src/bt_synth_py/library/auv_default.yaml
mkdir -p "$out"
tree="$out/${scenario}_mcts_qpso_seed${seed}.xml"

cat <<MSG
auv-bt demo: scenario $scenario, MCTS-QPSO, $budget fitness evaluations of $runs runs each, seed $seed
  1. validate the default library, the shipped trees and scenarios
  2. design a tree with MCTS-QPSO and write it as Groot (BT.CPP v4) XML: $tree
  3. evaluate it and the scenario's hand-designed tree on 16 unseen runs (seed 1000)
  4. analyse the designed tree: τ per action, safety verdict, node counts, condition checks
  5. run it in closed loop on the simulated fleet over ROS (fleet_sim + bt_executive, ${MISSION_SECONDS:-120} s
     of sim time at 10x), record a bag and .btlogs, and analyse the bag: $out/mission/
MSG

echo; echo "== 1. validate"
bt-synth validate "$lib" catkin_ws/src/bt_synth_py/trees/*.xml catkin_ws/src/auv_dynamics_cpp/scenarios/*.yaml

echo; echo "== 2. synthesize"
bt-synth synth --scenario "$scenario" --algorithm mcts-qpso --budget "$budget" --runs "$runs" \
  --seed "$seed" ${start:+--start "$start"} -o "$tree"

echo; echo "== 3. evaluate on unseen runs"
manual=$(.venv/bin/python -c "
from bt_synth.scenario import resolve_scenario, load_scenario
print(load_scenario(resolve_scenario('$scenario')).mission.manual_tree)")
echo "-- designed tree ($tree)"
bt-synth evaluate "$tree" --scenario "$scenario" --runs 16 --seed 1000
echo "-- hand-designed tree ($manual)"
bt-synth evaluate "$manual" --scenario "$scenario" --runs 16 --seed 1000

echo; echo "== 4. analyse the designed tree"
bt-synth analyze "$tree" --library "$lib"

echo; echo "== 5. closed loop over ROS"
bash scripts/run_mission.sh -s "$scenario" -t "${MISSION_SECONDS:-120}" -r 10 -o "$out/mission" --red-tree "$top/$tree"

echo; echo "Open $tree in Groot2 to inspect the designed tree; replay $out/mission/btlogs/*.btlog in Groot2."
