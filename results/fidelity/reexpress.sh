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
# Each split's cells go to OUT/<split dir> beside its paper rung (results/fidelity/near6_cells.sh).
set -euo pipefail
TAGS="${POSES:-reexpress_true reexpress}" exec bash "$(dirname "$0")/near6_cells.sh"
