#!/usr/bin/env bash
# The frame read from the planner's own state (issue 14 section 3, thirty-first session;
# planner.sweep.BodyConfig.reexpress with sim.loop.EpisodeConfig.frame_origin, the +reexpress and
# +reexpress_true rungs of sim.eval.rungs) on the near-field rungs the thirtieth session chose
# (full+body+predict+near6 for the baseline, full+body+predict+net+turn2+near6 for the best planner).
# +reexpress_true stamps each frame with the body's true pose: a diagnostic bound on what reading
# the rays from where the planner is can give, not a lever (no vehicle has its true pose).
# +reexpress stamps it with the estimator's measured pose (sigma 0.05 m): the lever. The rule,
# written before the tuning split's +reexpress cells were flown (60 episodes of the best planner's
# cell had been flown with a prototype, 52 / 60 against 56 / 60): adopted if the two tuning-split
# full-realism cells' losses against their bodiless paper rungs fall below the near field's alone
# in sum (0.110 + 0.010 = 0.120); then flown on the other two splits. The point-mass rungs need no
# re-flight: a point mass plans from where its sensor is, so the frame is already read from there.
#   usage: [SPLITS=tune] [POSES="reexpress_true reexpress"] [PLANNERS="ffn_body64_hold baseline"]
#          [RUNS=200] [JOBS=2] [OUT=results/fidelity] bash results/fidelity/reexpress.sh
# Each split's cells go to OUT/<split dir> beside its paper rung (sb120, sb120_tune, sb120_confirm).
set -euo pipefail
cd "$(dirname "$0")/../.."
declare -A WORLD=([committed]=sphere_box:120 [tune]=sphere_box:120:1000 [confirm]=sphere_box:120:2000)
declare -A SEED=([committed]=0 [tune]=1 [confirm]=2)
declare -A DIR=([committed]=sb120 [tune]=sb120_tune [confirm]=sb120_confirm)
declare -A RUNG=([ffn_body64_hold]=full+body+predict+net+turn2+near6 [baseline]=full+body+predict+near6)
for split in ${SPLITS:-tune}; do
  for pose in ${POSES:-reexpress_true reexpress}; do
    for planner in ${PLANNERS:-ffn_body64_hold baseline}; do
      python -m sim.fidelity --world "${WORLD[$split]}" --seed "${SEED[$split]}" --planners "$planner" \
        --rungs "${RUNG[$planner]}+$pose" --runs "${RUNS:-200}" --max-steps 1000 --jobs "${JOBS:-2}" \
        --out "${OUT:-results/fidelity}/${DIR[$split]}"
    done
  done
done
