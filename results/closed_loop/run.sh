#!/usr/bin/env bash
# Regenerates results/closed_loop/*.csv: baseline vs expert, point mass, random protocol (paper protocol b),
# 100 episodes on sphere_box:120 (episode i flies world seed i). Resumable: re-running skips done rows.
set -euo pipefail
cd "$(dirname "$0")/../.."
for p in baseline expert; do
  python -m sim.evaluate --world sphere_box:120 --planner "$p" --dynamics pointmass --protocol random \
    --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "results/closed_loop/sb120_random_${p}_pointmass.csv"
done
# Learned planners from the shipped weights (planner/weights/*.pt), same 100 episodes.
for p in ${LEARNED:-ffn rnn sffn}; do
  [ -f "planner/weights/$p.pt" ] || continue
  python -m sim.evaluate --world sphere_box:120 --planner "$p" --dynamics pointmass --protocol random \
    --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "results/closed_loop/sb120_random_${p}_pointmass.csv"
done
python -m sim.report table results/closed_loop/sb120_random_*_pointmass.csv --out results/closed_loop/table.md
