#!/usr/bin/env bash
# Regenerates results/paper_scale/table2.md: the paper's Table II as the paper computes it
# (`python -m sim.report table2`, sim/eval/table2.py) from the committed 100-episode CSVs of the
# same episodes (random protocol, seed 0, point mass, 1000 steps): results/closed_loop/ (sphere_box:120),
# results/scans/ (sun3d, bundlefusion_apt0) and results/mapbased/ (CHOMP, RRT*). Needs SCAN_DATA_DIR
# (the scans' memory column loads their scenes). A world's row set is the planners with a CSV there.
# CHOMP solves no sun3d episode (results/mapbased/chomp_diagnosis_sun3d.md), so the paper's common
# subset is empty there; table2_sun3d_without_chomp.md computes sun3d's columns without it.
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
sun3d=()
for p in rrt_star baseline sffn ffn rnn; do
  for f in results/mapbased/sun3d_random_${p}_pointmass.csv results/scans/eval_sun3d_${p}_pointmass.csv; do
    [ -f "$f" ] && sun3d+=("$f")
  done
done
python -m sim.report table2 "${sun3d[@]}" --out results/paper_scale/table2_sun3d_without_chomp.md
