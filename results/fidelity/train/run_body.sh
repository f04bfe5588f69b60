#!/usr/bin/env bash
# The sixteenth session's body-aware FFN (issue 14 §3, "a planner that survives the body"): rmp_dl's
# inflated training (dense_inflated.yml, InflationCycler) at the one radius of the study's body.
# A dense set of the paper's kinds (SEEDS per count of sphere_box 50-200 and planes 25-100: 5, 160
# worlds, 256 positions each) whose geodesic field is computed with the obstacles grown by the
# 0.1 m body (`--inflation 0.1`: positions and labels where the body's centre fits) and whose rays
# are the ranges the body's sphere can travel (`--body-radius 0.1`, planner.sweep: the input a
# planner with `planner.body.for_network` hands its network); then one fine-tune of the shipped FFN
# with the geodesic label, capped at TRAIN_S seconds of wall clock on the shared 2-core machine.
# The lowest-validation checkpoint ships as planner/weights/ffn_body.pt; its per-epoch log is
# ffn_body_geodesic.jsonl here.
#   TRAIN_S  wall-clock cap of the fine-tune (default 900); JOBS  dataset processes (default 2)
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=runs/body
python -m training.dataset --out "$run/data" --seeds "${SEEDS:-5}" --kinds "sphere_box planes" \
  --samples-per-world 256 --inflation 0.1 --body-radius 0.1 --jobs "${JOBS:-2}" --no-progress
timeout --signal=INT "${TRAIN_S:-900}" python -m training.train --model ffn --data "$run/data" \
  --label geodesic --init planner/weights/ffn.pt --out "$run/ffn_body.pt" --epochs 200 \
  --samples-per-epoch 65536 --val-samples 16384 --batch 256 --lr 3e-4 --threads 2 --no-progress \
  > "$run/ffn_body.log" 2>&1 || true
python -m training.ship "$run/ffn_body.best.pt" --out planner/weights/ffn_body.pt
cp "$run/ffn_body.log.jsonl" results/fidelity/train/ffn_body_geodesic.jsonl
