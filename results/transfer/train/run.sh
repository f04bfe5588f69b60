#!/usr/bin/env bash
# The CPU fine-tunes of the shipped FFN on the mixed set (the sixth session's fallback for the GPU
# retrain that got no machine; results/device/README.md): 160 worlds, 64 of the paper's kinds
# (2 seeds per count) and 96 structured (6 seeds per count), 256 positions each, both labels; then
# one fine-tune per label from planner/weights/ffn.pt, capped at 1000 s of wall clock each on the
# shared 2-core machine. The best validation checkpoints ship as planner/weights/ffn_ft.pt
# (geodesic label) and ffn_ftc.pt (clearance label); their per-epoch logs are the .jsonl files here.
set -euo pipefail
cd "$(dirname "$0")/../../.."
python -m training.dataset --out runs/cpu_ft/data --seeds 2 --structured-seeds 6 \
  --kinds "sphere_box planes rooms corridors traps" --samples-per-world 256 --jobs 2 --no-progress
for label in geodesic clearance; do
  timeout --signal=INT 1000 python -m training.train --model ffn --data runs/cpu_ft/data --label "$label" \
    --init planner/weights/ffn.pt --out "runs/cpu_ft/ffn_ft_$label.pt" --epochs 40 --samples-per-epoch 16384 \
    --batch 256 --lr 3e-4 --threads 1 --no-progress > "runs/cpu_ft/ffn_ft_$label.log" 2>&1 &
done
wait || true
python -m training.ship runs/cpu_ft/ffn_ft_geodesic.best.pt --out planner/weights/ffn_ft.pt
python -m training.ship runs/cpu_ft/ffn_ft_clearance.best.pt --out planner/weights/ffn_ftc.pt
cp runs/cpu_ft/ffn_ft_geodesic.log.jsonl results/transfer/train/ffn_ft_geodesic.jsonl
cp runs/cpu_ft/ffn_ft_clearance.log.jsonl results/transfer/train/ffn_ft_clearance.jsonl
