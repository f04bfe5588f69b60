#!/usr/bin/env bash
# One lent-GPU session for issue 13 as one detached job (start it with
# `bash training/device_launch.sh training/gpu_bench.sh`). MuJoCo Warp, warp-lang and mujoco-mjx
# are not in the machine's image: mujoco-mjx comes in the carried .warp0/part.lite (unpacked here
# into /tmp/site), MuJoCo Warp as one tarball in parts over later calls (results/device/README.md
# says how), unpacked into /tmp/site by the call that brings the last part, which then touches
# WARP_READY. Stages: the GPU throughput benchmarks into $OUT/bench.out (network on CUDA, MJX rays,
# the batch loop with CPU rays and the network on the GPU); then Fig. 9 at the paper's scale on
# the machine's cores (results/paper_scale/fig9.sh, FIG9_KINDS, default planes) in the background;
# when WARP_READY appears (within WARP_WAIT_S) Fig. 9 is paused (SIGSTOP) while the Warp rays
# (sb120, bundlefusion_apt0 if its world is cached, a synthetic mesh) and the batch loop on Warp
# rays are timed into $OUT/bench_warp.out, so no timing shares the cores; then Fig. 9 goes on.
#   OUT (runs/dev), WARP_READY (/tmp/warp_ready), WARP_WAIT_S (1200), FIG9_JOBS (nproc - 2)
set -uo pipefail
cd "$(dirname "$0")/.."
export OUT="${OUT:-runs/dev}"; ready="${WARP_READY:-/tmp/warp_ready}"
mkdir -p "$OUT"
if [ -f .warp0/part.lite ]; then
  python3 -c "import sys, tarfile; tarfile.open(sys.argv[1], 'r:xz').extractall('/tmp/site')" .warp0/part.lite
fi
echo "stage bench $(date +%T)"
bash training/gpu_benchmarks.sh > "$OUT/bench.out" 2>&1
echo "stage fig9 $(date +%T)"
KINDS="${FIG9_KINDS:-planes}" BACKEND=batch BATCH_SIZE=25 JOBS="${FIG9_JOBS:-$(( $(nproc) - 2 ))}" REPORT=0 \
  setsid bash results/paper_scale/fig9.sh > "$OUT/fig9.log" 2>&1 &
fig9=$!
t0=$(date +%s)
while [ ! -f "$ready" ] && [ $(( $(date +%s) - t0 )) -lt "${WARP_WAIT_S:-1200}" ]; do sleep 5; done
if [ -f "$ready" ] && python -c "import mujoco_warp" 2>/dev/null; then
  echo "stage warp $(date +%T) (Fig. 9 paused)"
  kill -STOP -- -"$fig9" 2>/dev/null
  WARP=1 bash training/gpu_benchmarks.sh > "$OUT/bench_warp.out" 2>&1
  kill -CONT -- -"$fig9" 2>/dev/null
else
  echo "no MuJoCo Warp here: its benchmarks skipped"
fi
echo "stage fig9 goes on $(date +%T)"
wait "$fig9"
echo "done $(date +%T)"
