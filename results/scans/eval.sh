#!/usr/bin/env bash
# Regenerates results/scans/eval_*.csv, eval_table.md, eval_paired.md and eval_direction.md: zero-shot
# transfer to the scanned worlds.
# Every planner, point mass, random protocol (episode i = seed i), RUNS episodes per world and
# planner (issue #4 asks for 100; resumable, so a larger RUNS extends the same files). Needs
# SCAN_DATA_DIR for the first (converting) load of each scan. PLANNERS, WORLDS, JOBS override.
set -euo pipefail
cd "$(dirname "$0")/../.."
for w in ${WORLDS:-sun3d bundlefusion_apt0}; do
  for p in ${PLANNERS:-baseline ffn rnn sffn}; do
    python -m sim.evaluate --max-steps 1000 --world "$w" --planner "$p" --dynamics pointmass --protocol random \
      --runs "${RUNS:-100}" --seed 0 --jobs "${JOBS:-2}" --out "results/scans/eval_${w}_${p}_pointmass.csv"
  done
done
python -m sim.report table results/scans/eval_*_pointmass.csv --out results/scans/eval_table.md
python -m sim.report paired results/scans/eval_*_pointmass.csv --ref baseline --out results/scans/eval_paired.md
python -m sim.report direction results/scans/eval_*_pointmass.csv --axis y --out results/scans/eval_direction.md
