#!/usr/bin/env bash
# One lent-GPU session as one detached job (issues 12 and 13): the GPU throughput benchmarks
# (network on CUDA, MJX rays, the batch loop; into $OUT/bench.out), then the transfer retrain on a
# structured-heavy dense set: FFNs from scratch with both labels (geodesic, clearance) and one
# geodesic fine-tune of ffn_mix, the three side by side on the one GPU. Start it with
# `bash training/device_launch.sh training/gpu_session.sh`; follow it with training/device_wait.sh.
#   OUT (runs/dev), SEEDS (15 worlds per count of the paper's kinds), STRUCTURED_SEEDS (240 per
#   structured count), SAMPLES_PER_WORLD (256), TRAIN_S (360 per net), BATCH (1024), BENCH (1)
set -uo pipefail
cd "$(dirname "$0")/.."
export OUT="${OUT:-runs/dev}" SEEDS="${SEEDS:-15}" STRUCTURED_SEEDS="${STRUCTURED_SEEDS:-240}"
export SAMPLES_PER_WORLD="${SAMPLES_PER_WORLD:-256}" KINDS="sphere_box planes rooms corridors traps"
export TRAIN_S="${TRAIN_S:-360}" BATCH="${BATCH:-1024}" EPOCHS=300 SAMPLES=512000
mkdir -p "$OUT"
if [ "${BENCH:-1}" = 1 ]; then
  echo "stage bench $(date +%T)"
  bash training/gpu_benchmarks.sh > "$OUT/bench.out" 2>&1
fi
echo "stage data $(date +%T)"
STAGES=data bash training/pipeline.sh || exit 1
echo "stage ffn $(date +%T)"
for label in geodesic clearance; do
  timeout --signal=INT "$TRAIN_S" python -m training.train --label "$label" --data "$OUT/data" \
    --out "$OUT/ffn_$label.pt" --epochs "$EPOCHS" --samples-per-epoch "$SAMPLES" --batch "$BATCH" \
    --no-progress > "$OUT/ffn_$label.log" 2>&1 &
done
timeout --signal=INT "$TRAIN_S" python -m training.train --label geodesic --data "$OUT/data" \
  --init planner/weights/ffn_mix.pt --lr 3e-4 --out "$OUT/ffn_mixft.pt" --epochs "$EPOCHS" \
  --samples-per-epoch "$SAMPLES" --batch "$BATCH" --no-progress > "$OUT/ffn_mixft.log" 2>&1 &
wait
for n in ffn_geodesic ffn_clearance ffn_mixft; do  # ship the checkpoint of lowest validation loss
  src="$OUT/$n.best.pt"; [ -f "$src" ] || src="$OUT/$n.pt"
  [ -f "$src" ] && python -m training.ship "$src" --out "$OUT/ship_$n.pt" | tail -n 2
done
echo "done $(date +%T)"
