#!/usr/bin/env bash
# Regenerates results/density/: success vs obstacle density on the paper's fixed protocol
# (start (1,1,1), goal (9,9,9), obstacles within 0.5 m of either skipped), point mass.
# Episode i flies world seed i. RUNS episodes per density (default 30). Resumable.
set -euo pipefail
cd "$(dirname "$0")/../.."
RUNS="${RUNS:-30}"
PLANNERS="${PLANNERS:-baseline expert}"
for p in $PLANNERS; do
  for n in 50 80 110 140 170 200; do
    python -m sim.evaluate --world "sphere_box:$n" --planner "$p" --protocol fixed --runs "$RUNS" \
      --jobs "${JOBS:-2}" --out "results/density/sphere_box_${n}_fixed_${p}.csv"
  done
done
python -m sim.report density results/density/sphere_box_*_fixed_*.csv --out results/density/success_vs_density.png
