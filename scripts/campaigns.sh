#!/usr/bin/env bash
# The paper's comparison (Fig. 9-12) as bt-synth compare campaigns: every
# algorithm on a decision problem with a known optimum, on coop_search and
# on adversarial; prints each campaign's results.md. Campaigns resume: run
# it again (or with more SEEDS) and only the missing runs are made.
#
#   scripts/campaigns.sh                          all three, defaults below
#   SEEDS=3 JOBS=2 scripts/campaigns.sh scenarios  only the two scenarios
#   PROBLEM=decision:4:5x10 scripts/campaigns.sh decision
#
# Costs (2 free cores): the decision problem takes minutes; a scenario run
# of BUDGET evaluations x RUNS runs takes minutes per algorithm and seed.
set -eo pipefail
top=$(cd "$(dirname "$0")/.." && pwd)
cd "$top"
source env.sh

what=${1:-all}
out=${OUT:-results/campaigns}
jobs=${JOBS:-2}
algorithms=${ALGORITHMS:-all}
problem=${PROBLEM:-decision:3}
problem_seeds=${PROBLEM_SEEDS:-10}
problem_budget=${PROBLEM_BUDGET:-2000}
seeds=${SEEDS:-10}
budget=${BUDGET:-200}
runs=${RUNS:-4}
mkdir -p "$out"

if [ "$what" = all ] || [ "$what" = decision ]; then
  dir="$out/${problem//:/_}"
  echo "== $problem: $algorithms, $problem_seeds seeds, budget $problem_budget -> $dir"
  nice -n 10 bt-synth compare --problem "$problem" --algorithms "$algorithms" --seeds "$problem_seeds" \
    --budget "$problem_budget" --out "$dir" --jobs "$jobs"
fi
if [ "$what" = all ] || [ "$what" = scenarios ]; then
  for scenario in coop_search adversarial; do
    dir="$out/$scenario"
    echo "== $scenario: $algorithms, $seeds seeds, budget $budget x $runs runs, 16 unseen runs -> $dir"
    nice -n 10 bt-synth compare --scenario "$scenario" --algorithms "$algorithms" --seeds "$seeds" \
      --budget "$budget" --runs "$runs" --unseen-runs 16 --out "$dir" --jobs "$jobs"
  done
fi
