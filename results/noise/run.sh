#!/usr/bin/env bash
# Regenerates results/noise/: robustness to ray noise (Meijer et al.: "up to 30% sensor noise without
# degeneration of performance"). sphere_box:120, random protocol, point mass, RUNS episodes (default
# 100), every ray hit read as d * (1 + N(0, sigma^2)) with a per-episode seeded stream, for each sigma
# in NOISES. The noiseless point of each planner is results/closed_loop's run of the same episodes,
# so every noisy run is paired with it (success_vs_noise.md) and with the baseline at the same
# noise (paired.md). PLANNERS, NOISES, JOBS override. Resumable.
set -euo pipefail
cd "$(dirname "$0")/../.."
PLANNERS="${PLANNERS:-baseline ffn rnn}"
for s in ${NOISES:-0.3 0.1 0.2}; do
  for p in $PLANNERS; do
    case "$p" in baseline|expert) ;; *) [ -f "planner/weights/$p.pt" ] || continue ;; esac
    python -m sim.evaluate --max-steps 1000 --world sphere_box:120 --planner "$p" --dynamics pointmass --protocol random \
      --noise "$s" --runs "${RUNS:-100}" --seed 0 --jobs "${JOBS:-2}" --out "results/noise/sb120_random_${p}_noise${s}.csv"
  done
done
clean=()
for p in $PLANNERS; do clean+=("results/closed_loop/sb120_random_${p}_pointmass.csv"); done
python -m sim.report noise "${clean[@]}" results/noise/sb120_random_*_noise*.csv --out results/noise/success_vs_noise.png
python -m sim.report paired results/noise/sb120_random_*_noise*.csv --ref baseline --out results/noise/paired.md
