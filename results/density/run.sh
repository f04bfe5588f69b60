#!/usr/bin/env bash
# Regenerates results/density/: success vs obstacle density on the paper's fixed protocol
# (start (1,1,1), goal (9,9,9), obstacles within 0.5 m of either skipped), point mass.
# Episode i flies world seed i. RUNS episodes per density (default 30). Resumable.
# KIND picks the world family: sphere_box (default, 50-200 obstacles) or planes (25-100, the
# range of rmp_dl dense.yml); COUNTS, PLANNERS and JOBS override. Writes
# results/density/<KIND>_<N>_fixed_<planner>.csv and <KIND>_success_vs_density.{png,md}. The map-based
# planners ran with PLANNERS="rrt_star chomp" (both KINDs). OUT_DIR (default results/density) moves
# the CSVs and figures; BACKEND=batch (BATCH_SIZE 16, RAY_BACKEND cpu, DEVICE cpu) flies the lockstep
# loop (sim.evaluate --backend batch); REPORT=0 skips the figures (results/paper_scale/fig9.sh).
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS="${RUNS:-30}"
KIND="${KIND:-sphere_box}"
case "$KIND" in
  sphere_box) default_counts="50 80 110 140 170 200" ;;
  planes) default_counts="25 40 55 70 85 100" ;;
  *) echo "KIND must be sphere_box or planes, got $KIND" >&2; exit 2 ;;
esac
PLANNERS="${PLANNERS:-baseline expert ffn rnn}"
out="${OUT_DIR:-results/density}"; mkdir -p "$out"
extra=()
[ "${BACKEND:-loop}" = batch ] && extra=(--backend batch --batch-size "${BATCH_SIZE:-16}"
                                         --ray-backend "${RAY_BACKEND:-cpu}" --device "${DEVICE:-cpu}")
for p in $PLANNERS; do
  case "$p" in baseline|expert|rrt_star|chomp) ;; *) [ -f "planner/weights/$p.pt" ] || continue ;; esac
  for n in ${COUNTS:-$default_counts}; do
    python -m sim.evaluate --max-steps 1000 --world "$KIND:$n" --planner "$p" --protocol fixed --runs "$RUNS" \
      --jobs "${JOBS:-2}" "${extra[@]}" --out "$out/${KIND}_${n}_fixed_${p}.csv"
  done
done
if [ "${REPORT:-1}" = 1 ]; then
  python -m sim.report density "$out/$KIND"_*_fixed_*.csv --out "$out/${KIND}_success_vs_density.png"
fi
