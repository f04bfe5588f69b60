#!/usr/bin/env bash
# The scans at rmp_dl's evaluation length, 2000 steps (80 s), instead of the 1000 of eval.sh's committed
# figures: whether the learned planners' wandering timeouts (median path 13-18 m in 40 s in
# bundlefusion_apt0) turn into successes given the time the paper's evaluation gives. Same episodes
# (random protocol, seed 0); writes eval2000_*.csv, eval2000_table.md, eval2000_paired.md.
#   WORLDS (bundlefusion_apt0), PLANNERS (baseline ffn ffn_mix_trail), RUNS (100), JOBS (2)
set -euo pipefail
cd "$(dirname "$0")/../.."
for w in ${WORLDS:-bundlefusion_apt0}; do
  for p in ${PLANNERS:-baseline ffn ffn_mix_trail}; do
    python -m sim.evaluate --max-steps 2000 --world "$w" --planner "$p" --dynamics pointmass --protocol random \
      --runs "${RUNS:-100}" --seed 0 --jobs "${JOBS:-2}" --out "results/scans/eval2000_${w}_${p}_pointmass.csv"
  done
done
python -m sim.report table results/scans/eval2000_*_pointmass.csv --out results/scans/eval2000_table.md
python -m sim.report paired results/scans/eval2000_*_pointmass.csv --ref baseline --out results/scans/eval2000_paired.md
