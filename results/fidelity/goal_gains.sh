#!/usr/bin/env bash
# The goal-gain lever (issue 14 section 3, twenty-eighth session; the `+goal15`/`+goal20` rungs of
# sim.eval.rungs: the goal attractor's alpha and beta 1.5 or 2 times rmp_dl's, the terminal speed
# kept). Flies the cells (FLY=1) or only pairs them (default) into pairs_goal.md of each split:
#   tune:    sphere_box:120:1000, seed 1 (results/fidelity/sb120_tune; goal20 on the point masses too)
#   confirm: sphere_box:120:2000, seed 2 (results/fidelity/sb120_confirm)
#   committed: sphere_box:120, seed 0 (results/fidelity/sb120)
# Each planner's cells with the lever are paired against its paper rung (the default gains), its
# bodiless point mass with the lever (point+goalN, the reference the lever is read against) and
# the same rung without the lever.
#   usage: [FLY=1 JOBS=16 OUT=runs/dev] [SPLITS="tune confirm committed"] bash results/fidelity/goal_gains.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
declare -A WORLD=([tune]=sphere_box:120:1000 [confirm]=sphere_box:120:2000 [committed]=sphere_box:120)
declare -A SEED=([tune]=1 [confirm]=2 [committed]=0)
declare -A DIR=([tune]=results/fidelity/sb120_tune [confirm]=results/fidelity/sb120_confirm
                [committed]=results/fidelity/sb120)
# planner -> its levered point-mass and full-realism rungs (without the gain tag)
declare -A BODY=([ffn_body64_hold]=point+body+net+turn2 [baseline]=point+body [ffn_ens_hold]=point+body+turn2)
declare -A FULL=([ffn_body64_hold]=full+body+predict+net+turn2 [baseline]=full+body+predict
                 [ffn_ens_hold]=full+body+predict+turn2)
dir_of() { echo "${1//+/_plus_}"; }   # a rung's folder name (sim.fidelity)
P=results/fidelity/pairs.py
fly() {  # split planner: the lever's three cells and the default body rung (the tuning split
  # had none for the baseline), and on the tuning split the point masses at twice the gains
  local f=(python -m sim.fidelity --world "${WORLD[$1]}" --seed "${SEED[$1]}" --planners "$2" --runs "${RUNS:-200}"
           --max-steps 1000 --jobs "${JOBS:-2}" --out "${OUT:-runs/goal}/$1")
  "${f[@]}" --rungs "${BODY[$2]},point+goal15,${BODY[$2]}+goal15,${FULL[$2]}+goal15"
  if [ "$1" = tune ]; then "${f[@]}" --rungs "point+goal20,${BODY[$2]}+goal20"; fi
}
pair() {  # dir planner tag: the rows of one planner and gain
  local d=$1 c=$2.csv t=$3 body full; body=$(dir_of "${BODY[$2]}"); full=$(dir_of "${FULL[$2]}")
  local cells=("$d/point_plus_$t/$c" "$d/${body}_plus_$t/$c")
  [ -f "$d/${full}_plus_$t/$c" ] && cells+=("$d/${full}_plus_$t/$c")
  python $P "$d/paper/$c" "${cells[@]}" | tail -n +3
  python $P "$d/point_plus_$t/$c" "${cells[@]:1}" | tail -n +3
  python $P "$d/$body/$c" "$d/${body}_plus_$t/$c" | tail -n 1
  if [ -f "$d/${full}_plus_$t/$c" ] && [ -f "$d/$full/$c" ]; then python $P "$d/$full/$c" "$d/${full}_plus_$t/$c" | tail -n 1; fi
}
for split in ${SPLITS:-tune confirm committed}; do
  d=${DIR[$split]}
  if [ "${FLY:-0}" = 1 ]; then
    for p in ${PLANNERS:-ffn_body64_hold baseline}; do fly "$split" "$p"; done
    continue
  fi
  { python -c 'import sys; sys.path.insert(0, "results/fidelity"); from pairs import HEAD; print(HEAD)'
    for f in "$d"/point_plus_goal*/*.csv; do
      p=$(basename "$f" .csv); t=$(basename "$(dirname "$f")"); pair "$d" "$p" "${t#point_plus_}"
    done; } > "$d/pairs_goal.md.tmp"
  mv "$d/pairs_goal.md.tmp" "$d/pairs_goal.md"
done
