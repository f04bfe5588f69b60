#!/usr/bin/env bash
# Issue 13's GPU throughput benchmarks, one file of figures: the networks on CUDA (float32 and
# bfloat16 up to B = 65,536), MJX rays on sb120 (B = 4096), the batch loop with CPU rays and the
# network on the GPU; with WARP=1 instead MuJoCo Warp rays (sb120, bundlefusion_apt0 if its world
# is cached, a synthetic mesh) and the batch loop on Warp rays up to B = 16,384, with the plan in
# NumPy and in torch on the GPU (--rmp torch). The per-episode
# loop is timed on 16 episodes only (`--loop-episodes`: its rate does not depend on B).
# Used by training/gpu_session.sh and training/gpu_bench.sh.   usage: [WARP=1] bash training/gpu_benchmarks.sh
set -uo pipefail
cd "$(dirname "$0")/.."
if [ "${WARP:-0}" = 1 ]; then
  python -m benchmarks.sensor --reads 5 --batch 4096 --world sb120 bundlefusion_apt0 --no-mjx --warp gpu
  python -m benchmarks.batch --planners baseline ffn --sizes 256 1024 4096 16384 --steps 30 \
    --loop-episodes 16 --ray-backend warp --device gpu
  python -m benchmarks.batch --planners baseline ffn --sizes 1024 4096 16384 --steps 30 \
    --loop-episodes 8 --ray-backend warp --device gpu --rmp torch
  exit 0
fi
nvidia-smi --query-gpu=name,memory.total --format=csv,noheader; nproc
python -m benchmarks.network --device cuda --nets ffn sffn rnn --sizes 1 256 4096 16384 65536 \
  --dtypes float32 bfloat16 --reps 20
XLA_PYTHON_CLIENT_PREALLOCATE=false python -m benchmarks.sensor --reads 20 --batch 4096 --world sb120
python -m benchmarks.batch --planners baseline ffn --sizes 256 1024 --steps 30 --loop-episodes 16 --device gpu
