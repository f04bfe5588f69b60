#!/usr/bin/env bash
# The ninth session's CPU DAgger for the transfer study (issue 12: the structured failures of
# ffn_mix are cycles, so memory is the next lever; the GPU job, training/dagger_job.sh, got no
# machine): the paper's RNN -- a residual LSTM inserted into the frozen ffn_mix -- trained by DAgger
# on rollouts in the paper's kinds and the structured kinds taken in turn (sphere_box, planes, rooms,
# corridors, traps; structured generator seeds hashed, never a dev/test world), capped at DAGGER_S
# seconds of wall clock on the shared 2-core machine. The round of lowest validation BCE ships as
# planner/weights/rnn_mix.pt; its per-round log is rnn_mix_dagger.jsonl here.
#   DAGGER_S  wall-clock cap (default 3900)
set -euo pipefail
cd "$(dirname "$0")/../../.."
run=runs/cpu_dagger
mkdir -p "$run"
timeout --signal=INT "${DAGGER_S:-3900}" python -m training.dagger --init planner/weights/ffn_mix.pt \
  --out "$run/rnn_mix.pt" --rounds 12 --initial-worlds 160 --worlds-per-round 64 --val-worlds 40 \
  --jobs 2 --lr 1e-4 --device cpu --kinds sphere_box planes rooms corridors traps \
  > "$run/dagger.log" 2>&1 || true
grep '^{' "$run/dagger.log" > results/transfer/train/rnn_mix_dagger.jsonl
python -m training.ship "$run/rnn_mix.best.pt" --out planner/weights/rnn_mix.pt --base planner/weights/ffn_mix.pt
