#!/usr/bin/env bash
# The near-field body lever (issue 14 section 3, thirtieth session; planner.sweep.BodyConfig.near_field_m,
# the +near3 / +near6 rungs of sim.eval.rungs) on the sphere_box:120 splits: the baseline on its body
# rungs (point+body, full+body+predict) and the best planner on its own (point+body+net+turn2,
# full+body+predict+net+turn2), each with the body only in the obstacle policies' 0.3 or 0.6 m near
# field. The rule, written before any full-realism cell was flown: the value is the one whose two
# tuning-split full-realism cells (baseline and best planner) lose least in sum against their
# bodiless paper rungs, the smaller near field on a tie; the confirmatory and committed splits,
# flown with both values, only report it. The brakes (BRAKES=1: the +nearN+brakes rungs,
# BodyConfig.near_field_brakes), added after those cells showed full realism's collisions rising:
# adopted if the same sum on the tuning split, at the value the rule chose (near6), falls below
# the near field's alone (0.110 + 0.010); reported on the other two splits either way.
# The tracking margin in the near field (MARGIN=1: the +nearN+margin3 rungs), added when the
# brakes failed that rule: adopted by the same rule (its tuning-split sum below 0.120).
# GOAL=1 (with BASELINE=0): the best planner's rungs with the stiffer goal attractor as well
# (+goal15+nearN, twenty-eighth session's lever), read against its bodiless point+goal15 cell;
# one configuration, nothing chosen on it.
# LEVELS="point full" picks the point-mass and the full-realism cells (both by default).
#   usage: [SPLITS="tune confirm committed"] [NEARS="near3 near6"] [PLANNERS=ffn_body64_hold]
#          [BASELINE=1] [BRAKES=0] [MARGIN=0] [GOAL=0] [LEVELS="point full"] [RUNS=200] [JOBS=2] [OUT=results/fidelity]
#          bash results/fidelity/near_field.sh
# Each split's cells go to OUT/<split dir> beside its paper rung (sb120, sb120_tune, sb120_confirm).
set -euo pipefail
cd "$(dirname "$0")/../.."
source results/fidelity/splits.sh
for split in ${SPLITS:-tune}; do
  common=(--world "${WORLD[$split]}" --seed "${SEED[$split]}" --runs "${RUNS:-200}" --max-steps 1000
          --jobs "${JOBS:-2}" --out "${OUT:-results/fidelity}/${DIR[$split]}")
  for n in ${NEARS:-near3 near6}; do
    [ "${GOAL:-0}" = 1 ] && n="goal15+$n"
    [ "${BRAKES:-0}" = 1 ] && n="$n+brakes"
    [ "${MARGIN:-0}" = 1 ] && n="$n+margin3"
    base=() best=()
    for level in ${LEVELS:-point full}; do
      case $level in
        point) base+=("point+body+$n"); best+=("point+body+net+turn2+$n") ;;
        full) base+=("full+body+predict+$n"); best+=("full+body+predict+net+turn2+$n") ;;
      esac
    done
    if [ "${BASELINE:-1}" = 1 ]; then
      python -m sim.fidelity "${common[@]}" --planners baseline --rungs "$(IFS=,; echo "${base[*]}")"
    fi
    python -m sim.fidelity "${common[@]}" --planners "${PLANNERS:-ffn_body64_hold}" \
      --rungs "$(IFS=,; echo "${best[*]}")"
  done
done
