#!/usr/bin/env bash
# The near-field full-realism cells (+near6) over five noise draws on each of the two sb120 splits
# not used to choose (confirmatory and committed), pooled into one draw-averaged paired difference
# over their 400 episodes (thirty-third session, once the committed split's draws 3 and 4 were
# flown), against the bodiless paper rung and against each planner's own point mass with the
# lever: -> results/fidelity/draws_pooled.md. No flights: reads the committed CSVs.
set -euo pipefail
cd "$(dirname "$0")/../.."
F=results/fidelity; C=$F/sb120_confirm; D=$F/sb120; W=$F/sb120_draws
N=full_plus_body_plus_predict_plus_net_plus_turn2_plus_near6; B=full_plus_body_plus_predict_plus_near6
pooled() {  # planner, rung dir, reference rung dir
  local c=$1.csv
  python $F/draws.py $C/$3/$c $C/$2/$c $C/draw{1,2,3,4}/$2/$c --pool $D/$3/$c $D/$2/$c $W/draw{1,2,3,4}/$2/$c
}
{ for ref in paper point_plus_body_plus_net_plus_turn2_plus_near6; do
    echo "## ffn_body64_hold, $N against $ref"; echo; pooled ffn_body64_hold $N $ref; echo; done
  for ref in paper point_plus_body_plus_near6; do
    echo "## baseline, $B against $ref"; echo; pooled baseline $B $ref; echo; done; } > $F/draws_pooled.md
grep "pooled\|^##" $F/draws_pooled.md
