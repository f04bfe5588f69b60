#!/usr/bin/env bash
# Reference shaping (+shape8 / +shape15, results/fidelity/shape.sh, thirty-fourth session) paired
# episode by episode: on each sb120 split, each planner's shaped full-realism cell against its
# bodiless paper rung, its own point mass with the same levers and its near-field cell without the
# shaping -> <split>/pairs_shape.md; then the best planner's and the baseline's shaped cells over
# the draws flown (draw 0 and draws_near.sh's TAG=shape8 draws 1-4), pooled over the two splits not
# used to choose -> results/fidelity/draws_pooled_shape.md; and the held-out scans (below). No
# flights: reads the committed CSVs.
set -euo pipefail
cd "$(dirname "$0")/../.."
F=results/fidelity; P=$F/pairs.py
N=full_plus_body_plus_predict_plus_net_plus_turn2_plus_near6; Q=point_plus_body_plus_net_plus_turn2_plus_near6
B=full_plus_body_plus_predict_plus_near6; R=point_plus_body_plus_near6
for d in sb120_tune sb120_confirm sb120; do
  S=$F/$d; tags=shape8; [ $d = sb120_tune ] && tags="shape8 shape15"
  { for who in "ffn_body64_hold $N $Q" "baseline $B $R"; do set -- $who
      c=$1.csv
      for t in $tags; do
        python $P $S/paper/$c $S/$2_plus_$t/$c | { [ $t = shape8 ] && cat || tail -1; }
        python $P $S/$3/$c $S/$2_plus_$t/$c | tail -1
        python $P $S/$2/$c $S/$2_plus_$t/$c | tail -1
      done
    done; } > $S/pairs_shape.md
done
C=$F/sb120_confirm; D=$F/sb120; W=$F/sb120_draws
pooled() {  # planner, rung dir, reference rung dir
  local c=$1.csv d1="" d2=""
  for k in 1 2 3 4; do
    [ -f $C/draw$k/$2/$c ] && d1="$d1 $C/draw$k/$2/$c"; [ -f $W/draw$k/$2/$c ] && d2="$d2 $W/draw$k/$2/$c"
  done
  # shellcheck disable=SC2086
  python $F/draws.py $C/$3/$c $C/$2/$c $d1 --pool $D/$3/$c $D/$2/$c $d2
}
{ for ref in paper $Q; do
    echo "## ffn_body64_hold, ${N}_plus_shape8 against $ref"; echo; pooled ffn_body64_hold ${N}_plus_shape8 $ref; echo; done
  for ref in paper $R; do
    echo "## baseline, ${B}_plus_shape8 against $ref"; echo; pooled baseline ${B}_plus_shape8 $ref; echo; done; } > $F/draws_pooled_shape.md
grep "pooled\|^##" $F/draws_pooled_shape.md
# The held-out scans (100 paired): the default planner and the baseline on their scan rungs with the
# adopted value, against their paper rungs and the same rungs without it -> <world>/pairs_shape.md
SD=full_plus_body_plus_predict_plus_net_plus_turn2; SB=full_plus_body_plus_predict
for w in sun3d bundlefusion_apt0; do
  S=results/fidelity/$w
  { python $P $S/paper/ffn_bmix_hold.csv $S/${SD}_plus_shape8/ffn_bmix_hold.csv
    python $P $S/$SD/ffn_bmix_hold.csv $S/${SD}_plus_shape8/ffn_bmix_hold.csv | tail -1
    python $P $S/paper/baseline.csv $S/${SB}_plus_shape8/baseline.csv | tail -1
    python $P $S/$SB/baseline.csv $S/${SB}_plus_shape8/baseline.csv | tail -1; } > $S/pairs_shape.md
done
