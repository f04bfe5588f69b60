#!/usr/bin/env bash
# A confirmatory split for issue 14's Done-when (twenty-seventh session): sphere_box:120 worlds from
# seed 2000 with protocol seed 2, 200 episodes that no earlier cell flies (the committed sb120 cells
# fly worlds 0-199 at seed 0, the tuning split worlds 1000-1199 at seed 1, training worlds start at
# 2^20) and on which nothing is chosen: the best planner's final levered configuration and the
# baseline's, each with its paper rung and its own point mass, flown once and reported as they come.
#   ffn_body64_hold: paper, point+body+net+turn2, full+body+predict+net+turn2
#   baseline:        paper, point+body,           full+body+predict        (no guided direction to turn)
#   usage: [RUNS=200] [JOBS=2] [OUT=results/fidelity/sb120_confirm] [DRAW=0] bash results/fidelity/sb120_confirm/run.sh
# DRAW=K flies the quadrotor cells again under noise draw K (world.noise_draw) into $OUT/drawK.
set -euo pipefail
cd "$(dirname "$0")/../../.."
out="${OUT:-results/fidelity/sb120_confirm}"; draw="${DRAW:-0}"
common=(--world sphere_box:120:2000 --seed 2 --runs "${RUNS:-200}" --max-steps 1000 --jobs "${JOBS:-2}")
if [ "$draw" = 0 ]; then
  python -m sim.fidelity "${common[@]}" --planners ffn_body64_hold \
    --rungs point+body+net+turn2,full+body+predict+net+turn2 --out "$out"
  python -m sim.fidelity "${common[@]}" --planners baseline \
    --rungs point+body,full+body+predict --out "$out"
else
  python -m sim.fidelity "${common[@]}" --planners ffn_body64_hold --rungs full+body+predict+net+turn2 \
    --set world.noise_draw="$draw" --out "$out/draw$draw"
  python -m sim.fidelity "${common[@]}" --planners baseline --rungs full+body+predict \
    --set world.noise_draw="$draw" --out "$out/draw$draw"
fi
