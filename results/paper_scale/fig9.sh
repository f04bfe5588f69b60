#!/usr/bin/env bash
# Fig. 9 at the paper's scale (issue 13 §3): success against obstacle density on the fixed protocol
# (start (1,1,1), goal (9,9,9)), point mass, 1000 steps, at rmp_dl's test densities
# (rmp_dl testing/random_world_tester.py `resolve_steps_for_world_type`: sphere_box range(0, 210, 10),
# planes range(0, 105, 5), 21 densities each) x RUNS worlds (default 100: N = 2,100 per world
# type and planner). Episode i flies world seed i. Resumable: rerun to continue; rows already in a
# CSV (same config hash) are kept. Writes results/paper_scale/fig9/<kind>_<n>_fixed_<planner>.csv,
# then the plot and table per kind (`python -m sim.report density`).
#   KINDS (sphere_box planes), PLANNERS (baseline expert ffn sffn rnn), RUNS (100), JOBS (2),
#   BACKEND (loop | batch), BATCH_SIZE (16), RAY_BACKEND (cpu | warp), DEVICE (cpu | gpu),
#   COUNTS (override the densities), REPORT (1: draw the figures at the end). The loop itself is
#   results/density/run.sh's, pointed at results/paper_scale/fig9.
set -euo pipefail
cd "$(dirname "$0")/../.."
for kind in ${KINDS:-sphere_box planes}; do
  case "$kind" in
    sphere_box) counts="$(seq -s ' ' 0 10 200)" ;;
    planes) counts="$(seq -s ' ' 0 5 100)" ;;
    *) echo "KINDS: sphere_box or planes, got $kind" >&2; exit 2 ;;
  esac
  KIND="$kind" COUNTS="${COUNTS:-$counts}" RUNS="${RUNS:-100}" OUT_DIR=results/paper_scale/fig9 \
    PLANNERS="${PLANNERS:-baseline expert ffn sffn rnn}" bash results/density/run.sh
done
