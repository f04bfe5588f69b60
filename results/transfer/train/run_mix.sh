#!/usr/bin/env bash
# The eighth session's CPU retrain for the transfer study (issue 12 §5; the GPU job,
# training/transfer_job.sh, again got no machine): a mixed dense set of 3,200 worlds at 256 positions
# each -- 320 of the paper's kinds (10 seeds per count of sphere_box and planes) and 2,880 structured
# (180 seeds per count of rooms, corridors and traps) -- then one fine-tune of the shipped FFN with the
# geodesic label (the label the sixth session's ablation kept), capped at TRAIN_S seconds of wall clock
# on the shared 2-core machine. The lowest-validation checkpoint ships as planner/weights/ffn_mix.pt;
# its per-epoch log is ffn_mix_geodesic.jsonl here.
#   TRAIN_S  wall-clock cap of the fine-tune (default 1500)
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=runs/cpu_big
python -m training.dataset --out "$run/data" --seeds 10 --structured-seeds 180 \
  --kinds "sphere_box planes rooms corridors traps" --samples-per-world 256 --jobs 2 --no-progress
timeout --signal=INT "${TRAIN_S:-1500}" python -m training.train --model ffn --data "$run/data" \
  --label geodesic --init planner/weights/ffn.pt --out "$run/ffn_mix.pt" --epochs 200 \
  --samples-per-epoch 65536 --val-samples 16384 --batch 256 --lr 3e-4 --threads 2 --no-progress \
  > "$run/ffn_mix.log" 2>&1 || true
python -m training.ship "$run/ffn_mix.best.pt" --out planner/weights/ffn_mix.pt
cp "$run/ffn_mix.log.jsonl" results/transfer/train/ffn_mix_geodesic.jsonl
