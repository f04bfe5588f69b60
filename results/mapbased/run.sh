#!/usr/bin/env bash
# Regenerates results/mapbased/*.csv and table.md: the map-based planners of the paper's comparison
# (rrt_star: OMPL RRT*; chomp: CHOMP; both plan once on the full ESDF, planner/mapbased.py) on the
# same 100 episodes per world (random protocol, point mass, episode i flies world seed i) as
# results/closed_loop/, and the comparison table beside the reactive planners' CSVs from there.
# Resumable: re-running skips done rows. WORLDS, PLANNERS and JOBS override the defaults.
set -euo pipefail
cd "$(dirname "$0")/../.."
for w in ${WORLDS:-sphere_box:120 planes:50}; do
  tag="${w/sphere_box:/sb}"; tag="${tag/planes:/planes}"
  for p in ${PLANNERS:-rrt_star chomp}; do
    python -m sim.evaluate --world "$w" --planner "$p" --dynamics pointmass --protocol random \
      --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "results/mapbased/${tag}_random_${p}_pointmass.csv"
  done
done
csvs=()
for tag in sb120 planes50; do
  for p in baseline expert ffn ffn_int8 rnn rnn_int8; do
    f="results/closed_loop/${tag}_random_${p}_pointmass.csv"; [ -f "$f" ] && csvs+=("$f")
  done
  for p in rrt_star chomp; do
    f="results/mapbased/${tag}_random_${p}_pointmass.csv"; [ -f "$f" ] && csvs+=("$f")
  done
done
python -m sim.report compare "${csvs[@]}" --out results/mapbased/table.md
python -m sim.report paired results/closed_loop/*_random_{baseline,ffn,rnn}_pointmass.csv \
  results/mapbased/*_random_*_pointmass.csv --ref rrt_star --out results/mapbased/paired_vs_rrt_star.md
