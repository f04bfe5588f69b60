#!/usr/bin/env bash
# Issue 13 §1: the batch loop's outcomes against the per-episode loop's, episode by episode, where
# the batch cannot be bit-exact: MuJoCo Warp rays in float32 (`--ray-backend warp`, Warp's CPU
# backend here) and the plan in torch (`--rmp torch`, sim/eval/batch_torch.py, on the CPU). The
# episodes are results/closed_loop's: sphere_box:120, random protocol, seed 0, point mass, 1000
# steps, 100 episodes (episode i flies world seed i); its loop CSVs are the reference. Writes
# results/batch/sb120_<planner>_{warp,rmp_torch}_<device>.csv and sb120_<planner>_agree_<device>.md.
#   PLANNERS (baseline ffn), JOBS (1), DEVICE (cpu; gpu on a GPU machine: the files get a _gpu tag)
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/batch; dev="${DEVICE:-cpu}"; tag="$dev"
for p in ${PLANNERS:-baseline ffn}; do
  common=(--max-steps 1000 --world sphere_box:120 --planner "$p" --protocol random --runs 100 --seed 0
          --jobs "${JOBS:-1}" --backend batch --batch-size 25 --device "$dev")
  python -m sim.evaluate "${common[@]}" --ray-backend warp --out "$out/sb120_${p}_warp_${tag}.csv"
  python -m sim.evaluate "${common[@]}" --rmp torch --out "$out/sb120_${p}_rmp_torch_${tag}.csv"
  python -m sim.report agree "results/closed_loop/sb120_random_${p}_pointmass.csv" \
    "$out/sb120_${p}"_*_"${tag}".csv --out "$out/sb120_${p}_agree_${tag}.md"
done
