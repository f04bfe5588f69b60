#!/usr/bin/env bash
# Reference shaping for the vehicle's lag (issue 14 section 3, "reference shaping for the motor
# lag"; thirty-fourth session; QuadrotorConfig.ff_lead_s, the +shape8 / +shape15 rungs of
# sim.eval.rungs) on the near-field rungs the thirtieth session chose (full+body+predict+near6 for
# the baseline, full+body+predict+net+turn2+near6 for the best planner). The quadrotor's
# feed-forward acceleration leads the planner's command by 0.075 s or 0.15 s (the lead lever's
# values: the attitude loop's 0.13 s and the rotors' 0.02 s, and half); the reference the planner
# integrates is unchanged.
# Before the rule: a prototype re-flew the committed split's six collided episodes of the best
# planner (18, 73, 83, 86, 95, 139) with leads of 0.05 s and 0.1 s: at both, five passed and 73
# (a timeout of its own point mass) timed out. That is why the lever was flown; its value is not
# chosen there.
# The rule, written before any cell was flown: the value whose two tuning-split full-realism cells
# lose least against their bodiless paper rungs in sum is adopted if that sum falls below the near
# field's alone (0.110 + 0.010 = 0.120); the confirmatory and committed splits then read the adopted
# value only. The point-mass rungs need no re-flight: a point mass has no feed-forward.
#   usage: [SPLITS=tune] [SHAPES="shape8 shape15"] [PLANNERS="ffn_body64_hold baseline"]
#          [RUNS=200] [JOBS=2] [OUT=results/fidelity] bash results/fidelity/shape.sh
# Each split's cells go to OUT/<split dir> beside its paper rung (results/fidelity/near6_cells.sh).
set -euo pipefail
TAGS="${SHAPES:-shape8 shape15}" exec bash "$(dirname "$0")/near6_cells.sh"
