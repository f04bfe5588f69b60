#!/usr/bin/env bash
# Pairs the near-field lever's cells (results/fidelity/near_field.sh, thirtieth session): per split
# pairs_near.md (each cell against its planner's paper rung, the full-realism cells against the
# same planner's point mass with the same lever, and the lever against the full body lever), and
# pooled_near.md over the three sb120 splits (results/fidelity/pooled.py); on the two scans the
# default planner's full realism with near6 against its paper rung and its cell without the lever.
#   usage: bash results/fidelity/pairs_near.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
P=results/fidelity/pairs.py
B=point_plus_body_plus_net_plus_turn2; F=full_plus_body_plus_predict_plus_net_plus_turn2
b=point_plus_body; f=full_plus_body_plus_predict
for d in sb120_tune sb120_confirm sb120; do
  R=results/fidelity/$d
  cells() { for c in "$@"; do if [ -f "$c" ]; then echo "$c"; fi; done; }   # those this split flew
  {
    python $P $R/paper/baseline.csv $(cells $R/$b/baseline.csv $R/$f/baseline.csv $R/${b}_plus_near3/baseline.csv \
      $R/${f}_plus_near3/baseline.csv $R/${b}_plus_near6/baseline.csv $R/${f}_plus_near6/baseline.csv \
      $R/${f}_plus_near6_plus_brakes/baseline.csv $R/${f}_plus_near6_plus_margin3/baseline.csv)
    for n in near3 near6; do python $P $R/${b}_plus_$n/baseline.csv $R/${f}_plus_$n/baseline.csv | tail -1; done
    echo
    python $P $R/paper/ffn_body64_hold.csv $(cells $R/$B/ffn_body64_hold.csv $R/$F/ffn_body64_hold.csv \
      $R/${B}_plus_near3/ffn_body64_hold.csv $R/${F}_plus_near3/ffn_body64_hold.csv \
      $R/${B}_plus_near6/ffn_body64_hold.csv $R/${F}_plus_near6/ffn_body64_hold.csv \
      $R/${F}_plus_near6_plus_brakes/ffn_body64_hold.csv $R/${F}_plus_near6_plus_margin3/ffn_body64_hold.csv)
    for n in near3 near6; do python $P $R/${B}_plus_$n/ffn_body64_hold.csv $R/${F}_plus_$n/ffn_body64_hold.csv | tail -1; done
    for n in near3 near6; do python $P $R/$F/ffn_body64_hold.csv $R/${F}_plus_$n/ffn_body64_hold.csv | tail -1; done
    G=${F}_plus_goal15_plus_near6/ffn_body64_hold.csv   # with the stiffer goal attractor (GOAL=1)
    if [ -f $R/$G ]; then
      echo; python $P $R/point_plus_goal15/ffn_body64_hold.csv $R/${F}_plus_goal15/ffn_body64_hold.csv $R/$G
      python $P $R/paper/ffn_body64_hold.csv $R/$G | tail -1
      python $P $R/${F}_plus_goal15/ffn_body64_hold.csv $R/$G | tail -1
    fi
  } > $R/pairs_near.md.tmp
  mv $R/pairs_near.md.tmp $R/pairs_near.md
done
S="--splits results/fidelity/sb120_tune results/fidelity/sb120_confirm results/fidelity/sb120"
c=ffn_body64_hold.csv
{
  python results/fidelity/pooled.py $S --ref paper/$c $B/$c $F/$c ${B}_plus_near3/$c ${F}_plus_near3/$c \
    ${B}_plus_near6/$c ${F}_plus_near6/$c; echo
  python results/fidelity/pooled.py $S --ref paper/baseline.csv $b/baseline.csv ${b}_plus_near3/baseline.csv \
    ${f}_plus_near3/baseline.csv ${b}_plus_near6/baseline.csv ${f}_plus_near6/baseline.csv; echo
  if [ -f results/fidelity/sb120_tune/${F}_plus_goal15_plus_near6/$c ]; then
    python results/fidelity/pooled.py $S --ref point_plus_goal15/$c ${F}_plus_goal15/$c ${F}_plus_goal15_plus_near6/$c; echo
    python results/fidelity/pooled.py $S --ref paper/$c ${F}_plus_goal15_plus_near6/$c; echo
  fi
  python results/fidelity/pooled.py --splits results/fidelity/sb120_confirm results/fidelity/sb120 \
    --ref paper/baseline.csv $f/baseline.csv ${f}_plus_near3/baseline.csv ${f}_plus_near6/baseline.csv
} > results/fidelity/pooled_near.md.tmp
mv results/fidelity/pooled_near.md.tmp results/fidelity/pooled_near.md
for w in sun3d bundlefusion_apt0; do   # the default planner on the held-out scans
  R=results/fidelity/$w; c=ffn_bmix_hold.csv
  { python $P $R/paper/$c $R/$F/$c $R/${F}_plus_near6/$c; python $P $R/$F/$c $R/${F}_plus_near6/$c | tail -1; } \
    > $R/pairs_near.md.tmp
  mv $R/pairs_near.md.tmp $R/pairs_near.md
done
