#!/usr/bin/env bash
# How much of the body's loss against the paper's bodiless point mass are episodes that point mass
# solved by passing within the body's radius of a surface (issue 14, thirty-second session;
# results/fidelity/grazes.py): on the three sb120 splits, the lever's own point mass (point+body...
# +near6) and full realism (+near6, the thirtieth session's choice) of the baseline and
# ffn_body64_hold, then the full-realism cells over their noise draws where there are any, at the
# body's radius (0.1 m), by MuJoCo's contacts (the radius rung: the paper's point mass with the
# body's collision sphere, flying the same path until it touches) and at half the radius. No
# flights: reads the committed CSVs (the radius cells: the thirty-second section's command).
#   usage: bash results/fidelity/grazes.sh   (-> results/fidelity/grazes.md)
set -euo pipefail
cd "$(dirname "$0")/../.."
F=results/fidelity; C=$F/sb120_confirm; W=$F/sb120_draws
B=full_plus_body_plus_predict_plus_near6; N=full_plus_body_plus_predict_plus_net_plus_turn2_plus_near6
PB=point_plus_body_plus_near6; PN=point_plus_body_plus_net_plus_turn2_plus_near6
args=()
for s in sb120 sb120_tune sb120_confirm; do
  args+=("$F/$s/paper/baseline.csv" "$F/$s/$PB/baseline.csv" "$F/$s/paper/baseline.csv" "$F/$s/$B/baseline.csv"
         "$F/$s/paper/ffn_body64_hold.csv" "$F/$s/$PN/ffn_body64_hold.csv"
         "$F/$s/paper/ffn_body64_hold.csv" "$F/$s/$N/ffn_body64_hold.csv")
done
draws() {  # the cell of planner $1 (rung dir $2) on each split's draws 0-4 (committed 3-4: thirty-third session)
  local c=$1.csv conf comm
  conf="$C/$2/$c"; for d in 1 2 3 4; do [ -f "$C/draw$d/$2/$c" ] && conf+=",$C/draw$d/$2/$c"; done
  comm="$F/sb120/$2/$c"; for d in 1 2 3 4; do [ -f "$W/draw$d/$2/$c" ] && comm+=",$W/draw$d/$2/$c"; done
  args+=("$C/paper/$c" "$conf" "$F/sb120/paper/$c" "$comm")
}
draws baseline $B
draws ffn_body64_hold $N
{ python $F/grazes.py "${args[@]}"; echo; python $F/grazes.py "${args[@]}" --contact; echo
  python $F/grazes.py "${args[@]}" --radius-m 0.05; } > $F/grazes.md
cat $F/grazes.md
