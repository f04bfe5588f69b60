#!/usr/bin/env bash
# Lever cells on top of the near-field full-realism rungs the thirtieth session chose
# (full+body+predict+near6 for the baseline, full+body+predict+net+turn2+near6 for the best
# planner): for each split, tag and planner, the rung "<its near-field rung>+<tag>" at RUNS
# episodes. Shared by results/fidelity/reexpress.sh (thirty-first session) and lead.sh
# (thirty-second) and shape.sh (thirty-fourth); their headers hold each lever's rule.
#   usage: TAGS="..." [SPLITS=tune] [PLANNERS="ffn_body64_hold baseline"] [RUNS=200] [JOBS=2]
#          [OUT=results/fidelity] bash results/fidelity/near6_cells.sh
# Each split's cells go to OUT/<split dir> beside its paper rung (sb120, sb120_tune, sb120_confirm).
set -euo pipefail
cd "$(dirname "$0")/../.."
source results/fidelity/splits.sh
declare -A RUNG=([ffn_body64_hold]=full+body+predict+net+turn2+near6 [baseline]=full+body+predict+near6)
for split in ${SPLITS:-tune}; do
  for tag in $TAGS; do
    for planner in ${PLANNERS:-ffn_body64_hold baseline}; do
      python -m sim.fidelity --world "${WORLD[$split]}" --seed "${SEED[$split]}" --planners "$planner" \
        --rungs "${RUNG[$planner]}+$tag" --runs "${RUNS:-200}" --max-steps 1000 --jobs "${JOBS:-2}" \
        --out "${OUT:-results/fidelity}/${DIR[$split]}"
    done
  done
done
