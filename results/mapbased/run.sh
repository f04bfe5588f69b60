#!/usr/bin/env bash
# Regenerates results/mapbased/*.csv, table.md and paired_vs_rrt_star.md: the map-based planners of
# the paper's comparison (rrt_star: OMPL RRT*; chomp: CHOMP; both plan once on the full ESDF,
# planner/mapbased.py) on the same 100 episodes per world (random protocol, point mass) as
# results/closed_loop/ (sphere_box:120, planes:50) and results/scans/ (sun3d, bundlefusion_apt0;
# set SCAN_DATA_DIR, see the README), and the comparison table beside those planners' CSVs.
# Resumable: re-running skips done rows. WORLDS, PLANNERS and JOBS override the defaults. CHOMP on the
# scans was not run (its failed plans time out at 1000 steps of the 14-20 ms scan sensor: an aborted
# sun3d run flew 24 episodes in 7 min); the scans ran WORLDS="sun3d bundlefusion_apt0" PLANNERS=rrt_star.
# Fourteenth session: WORLDS=sun3d PLANNERS=chomp JOBS=1 flew the first 27 episodes; fifteenth:
# the rest, and WORLDS=bundlefusion_apt0 PLANNERS=chomp JOBS=1 (sun3d 0.00, bf 0.10; the vehicle
# hovers to the timeout after a failed plan). Why: chomp_diagnosis.py (chomp_diagnosis_*.md):
# python results/mapbased/chomp_diagnosis.py WORLD results/mapbased/WORLD_random_chomp_pointmass.csv
#   --out results/mapbased/chomp_diagnosis_WORLD.md
set -euo pipefail
cd "$(dirname "$0")/../.."
tag_of() { local t="${1/sphere_box:/sb}"; echo "${t/planes:/planes}"; }
for w in ${WORLDS:-sphere_box:120 planes:50}; do
  for p in ${PLANNERS:-rrt_star chomp}; do
    python -m sim.evaluate --max-steps 1000 --world "$w" --planner "$p" --dynamics pointmass --protocol random \
      --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "results/mapbased/$(tag_of "$w")_random_${p}_pointmass.csv"
  done
done
csvs=()
for w in sphere_box:120 planes:50 sun3d bundlefusion_apt0; do
  t="$(tag_of "$w")"
  for p in baseline expert ffn ffn_int8 rnn rnn_int8; do
    for f in "results/closed_loop/${t}_random_${p}_pointmass.csv" "results/scans/eval_${w}_${p}_pointmass.csv"; do
      [ -f "$f" ] && csvs+=("$f")
    done
  done
  for p in rrt_star chomp; do
    f="results/mapbased/${t}_random_${p}_pointmass.csv"; [ -f "$f" ] && csvs+=("$f")
  done
done
python -m sim.report compare "${csvs[@]}" --out results/mapbased/table.md
python -m sim.report paired "${csvs[@]}" --ref rrt_star --out results/mapbased/paired_vs_rrt_star.md
