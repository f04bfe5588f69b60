#!/usr/bin/env bash
# A lead over the vehicle's acceleration lag in the obstacle policies (issue 14 section 3,
# thirty-second session; planner.sweep.BodyConfig.lead_s, the +lead8 / +lead15 rungs of
# sim.eval.rungs) on the near-field rungs the thirtieth session chose (full+body+predict+near6 for
# the baseline, full+body+predict+net+turn2+near6 for the best planner). The policies read the
# frame 0.075 s or 0.15 s ahead along the planner's velocity (0.15 s: the attitude loop's 0.13 s and
# the rotors' 0.02 s). The rule, written before any cell was flown (five collided tuning-split
# episodes of the best planner had been re-flown with each value: 3 and 2 of 5 passed): the value
# whose two tuning-split full-realism cells lose least against their bodiless paper rungs in sum is
# adopted if that sum falls below the near field's alone (0.110 + 0.010 = 0.120); the other two
# splits then read it (their cells of both values are flown in the same job and reported, the
# choice is the tuning split's). The point-mass rungs need no re-flight: a point mass answers at
# once, so its lead is 0.
#   usage: [SPLITS=tune] [LEADS="lead8 lead15"] [PLANNERS="ffn_body64_hold baseline"]
#          [RUNS=200] [JOBS=2] [OUT=results/fidelity] bash results/fidelity/lead.sh
# Each split's cells go to OUT/<split dir> beside its paper rung (results/fidelity/near6_cells.sh).
set -euo pipefail
TAGS="${LEADS:-lead8 lead15}" exec bash "$(dirname "$0")/near6_cells.sh"
