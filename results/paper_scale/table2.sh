#!/usr/bin/env bash
# Regenerates results/paper_scale/table2.md: the paper's Table II as the paper computes it
# (`python -m sim.report table2`, sim/eval/table2.py) from the committed 100-episode CSVs of the
# same episodes (random protocol, seed 0, point mass, 1000 steps): results/closed_loop/ (sphere_box:120),
# results/scans/ (sun3d, bundlefusion_apt0) and results/mapbased/ (CHOMP, RRT*). Needs SCAN_DATA_DIR
# (the scans' memory column loads their scenes). A world's row set is the planners with a CSV there:
# CHOMP has none on the scans (results/mapbased/run.sh says why).
set -euo pipefail
cd "$(dirname "$0")/../.."
csvs=()
for p in chomp rrt_star baseline sffn ffn rnn; do
  for f in results/mapbased/sb120_random_${p}_pointmass.csv results/closed_loop/sb120_random_${p}_pointmass.csv; do
    [ -f "$f" ] && csvs+=("$f")
  done
done
for w in sun3d bundlefusion_apt0; do
  for p in chomp rrt_star baseline sffn ffn rnn; do
    for f in results/mapbased/${w}_random_${p}_pointmass.csv results/scans/eval_${w}_${p}_pointmass.csv; do
      [ -f "$f" ] && csvs+=("$f")
    done
  done
done
python -m sim.report table2 "${csvs[@]}" --out results/paper_scale/table2.md
