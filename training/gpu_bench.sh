#!/usr/bin/env bash
# One lent-GPU session for issue 13 as one detached job (start it with
# `bash training/device_launch.sh training/gpu_bench.sh`). It first waits for the file WARP_READY:
# MuJoCo Warp, warp-lang and mujoco-mjx are not in the machine's image and reach it as one tarball
# in parts over several calls (results/device/README.md says how), unpacked into /tmp/site after
# device_launch.sh has installed .whl/. Then the GPU throughput benchmarks into $OUT/bench.out
# (network on CUDA, MJX rays, the batch loop with CPU rays and the network on the GPU), the Warp
# rays (sb120, bundlefusion_apt0 if its world is cached, a synthetic mesh) and the batch loop on
# Warp rays into $OUT/bench_warp.out; then Fig. 9 at the paper's scale on the machine's cores
# (results/paper_scale/fig9.sh, FIG9_KINDS, default planes) until the job is stopped.
#   OUT (runs/dev), WARP_READY (/tmp/warp_ready), WARP_WAIT_S (300), FIG9_JOBS (nproc - 2)
set -uo pipefail
cd "$(dirname "$0")/.."
export OUT="${OUT:-runs/dev}"; ready="${WARP_READY:-/tmp/warp_ready}"
mkdir -p "$OUT"
t0=$(date +%s)
while [ ! -f "$ready" ] && [ $(( $(date +%s) - t0 )) -lt "${WARP_WAIT_S:-300}" ]; do sleep 5; done
[ -f "$ready" ] || echo "no $ready after ${WARP_WAIT_S:-300} s: MJX and Warp benchmarks will fail"
echo "stage bench $(date +%T)"
bash training/gpu_benchmarks.sh > "$OUT/bench.out" 2>&1
echo "stage warp $(date +%T)"
if python -c "import mujoco_warp" 2>/dev/null; then
  WARP=1 bash training/gpu_benchmarks.sh > "$OUT/bench_warp.out" 2>&1
else
  echo "no MuJoCo Warp here: its benchmarks skipped"
fi
echo "stage fig9 $(date +%T)"
KINDS="${FIG9_KINDS:-planes}" BACKEND=batch BATCH_SIZE=25 JOBS="${FIG9_JOBS:-$(( $(nproc) - 2 ))}" REPORT=0 \
  bash results/paper_scale/fig9.sh > "$OUT/fig9.log" 2>&1
echo "done $(date +%T)"
