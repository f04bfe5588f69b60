#!/usr/bin/env bash
# The new default ffn_bmix_hold against the one it replaces, ffn_ens_hold, episode by episode
# (exact McNemar) on every point-mass world both flew outside the structured test split
# (test/paired_bmix_vs_ens_hold.md has that): the three real scans and the paper's sb120 / planes:50.
# None of these worlds is a training world (training.dataset hashes its world seeds away).
set -euo pipefail
cd "$(dirname "$0")/../.."
for p in ffn_ens_hold ffn_bmix_hold; do
  files+=(results/scans/eval2000b100_fr079_${p}_pointmass.csv results/scans/eval_bundlefusion_apt0_${p}_pointmass.csv
          results/scans/eval_sun3d_${p}_pointmass.csv results/closed_loop/sb120_random_${p}_pointmass.csv
          results/closed_loop/planes50_random_${p}_pointmass.csv)
done
python -m sim.report paired "${files[@]}" --ref ffn_ens_hold --out results/transfer/paired_bmix_vs_ens_hold.md
