#!/usr/bin/env bash
# The main job on the shipped default scenario. The synthesis search and the
# closed-loop run arrive with later issues; until then this runs every stage
# that exists, in the order data flows: library -> tree -> analysis.
set -eo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
source env.sh
lib=catkin_ws/src/bt_synth_py/library/auv_default.yaml
tree=catkin_ws/src/bt_synth_py/trees/reference_fig8.xml

cat <<MSG
auv-bt demo
  The full job designs a tree with MCTS-QPSO for the default scenario, writes it
  as Groot XML and runs it in closed loop on the simulated fleet. The search and
  the closed loop are not built yet; this run does the stages that exist:
    1. validate the default mission library and the shipped trees and scenarios
    2. analyse the hand-designed reference tree (paper Fig. 8): τ per action,
       safety verdict, node counts, condition checks
MSG

echo; echo "== 1. validate"
shopt -s nullglob
bt-synth validate "$lib" catkin_ws/src/bt_synth_py/trees/*.xml catkin_ws/src/auv_dynamics_cpp/scenarios/*.yaml

echo; echo "== 2. analyse $tree"
bt-synth analyze "$tree" --library "$lib"
