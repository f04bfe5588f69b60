#!/usr/bin/env bash
# Regenerates results/scans/eval_*.csv, eval_table.md, eval_paired.md and eval_direction.md: zero-shot
# transfer to the scanned worlds.
# Every planner, point mass, random protocol (episode i = seed i), RUNS episodes per world and
# planner (issue #4 asks for 100; resumable, so a larger RUNS extends the same files). Needs
# SCAN_DATA_DIR for the first (converting) load of each scan. PLANNERS, WORLDS, JOBS override: the
# transfer planners' rows ran with WORLDS=bundlefusion_apt0 PLANNERS=ffn_mix_modes JOBS=1 (eighth
# session's weights, ninth session), then PLANNERS=ffn_mix_trail JOBS=2 with WORLDS=bundlefusion_apt0
# and WORLDS=sun3d.
# STEPS (default 1000, the committed eval_* figures) sets the episode length; any other value writes
# its own files, eval<STEPS>_*: STEPS=2000 (rmp_dl's evaluation length) ran with
# WORLDS=bundlefusion_apt0 PLANNERS="ffn_mix_trail baseline ffn", whether the learned planners'
# wandering timeouts (median path 13-18 m in 40 s) turn into successes given the paper's 80 s.
# PER_M (steps per metre of the start-goal geodesic route, loop.steps_per_geodesic_m; default 0:
# none) scales the budget to max(STEPS, PER_M x route) and tags the files eval<STEPS>b<PER_M>_*:
# fr079 (routes up to 40 m) ran with WORLDS=fr079 STEPS=2000 PER_M=100 (results/transfer/README.md,
# "Episode length": 4 s per metre of route, twice what the planners need at their 0.5 m/s),
# RUNS=50 and PLANNERS="expert ffn_mix_trail baseline", then PLANNERS=ffn, then PLANNERS=ffn_trail
# JOBS=1 (tenth session); eleventh session: RUNS=100 with PLANNERS="ffn_trail ffn baseline",
# then PLANNERS=ffn_ens_trail, then PLANNERS=expert; and WORLDS=bundlefusion_apt0 / WORLDS=sun3d
# with PLANNERS="ffn_ens_trail ffn_trail" at the default 1000 steps. Twelfth session:
# WORLDS=bundlefusion_apt0 PLANNERS=ffn_ens_stall, then WORLDS=fr079 STEPS=2000 PER_M=100 RUNS=100
# PLANNERS=ffn_ens_stall, then WORLDS=sun3d PLANNERS=ffn_ens_stall. Fourteenth session:
# WORLDS=bundlefusion_apt0 PLANNERS=ffn_ens_hold JOBS=1, then WORLDS=sun3d (fr079 not flown).
# Fifteenth session: WORLDS=fr079 STEPS=2000 PER_M=100 RUNS=100 PLANNERS=ffn_ens_hold (lazy hulls),
# then PLANNERS=rrt_star JOBS=2; STEPS=2000 WORLDS=bundlefusion_apt0 PLANNERS=ffn_ens_hold JOBS=2,
# then PLANNERS=expert. Twenty-ninth session: WORLDS=sun3d PLANNERS=ffn_bmix_hold JOBS=2, then
# WORLDS=bundlefusion_apt0, then WORLDS=fr079 STEPS=2000 PER_M=100 RUNS=100.
set -euo pipefail
cd "$(dirname "$0")/../.."
steps="${STEPS:-1000}"; tag=$([ "$steps" = 1000 ] && echo eval || echo "eval$steps")
per_m="${PER_M:-0}"; budget=()
if [ "$per_m" != 0 ]; then tag="eval${steps}b${per_m}"; budget=(--set "loop.steps_per_geodesic_m=$per_m"); fi
for w in ${WORLDS:-sun3d bundlefusion_apt0}; do
  for p in ${PLANNERS:-baseline ffn rnn sffn}; do
    python -m sim.evaluate --max-steps "$steps" --world "$w" --planner "$p" --dynamics pointmass --protocol random \
      --runs "${RUNS:-100}" --seed 0 --jobs "${JOBS:-2}" "${budget[@]}" --out "results/scans/${tag}_${w}_${p}_pointmass.csv"
  done
done
python -m sim.report table results/scans/${tag}_*_pointmass.csv --out "results/scans/${tag}_table.md"
python -m sim.report paired results/scans/${tag}_*_pointmass.csv --ref baseline --out "results/scans/${tag}_paired.md"
python -m sim.report paired results/scans/${tag}_*_pointmass.csv --ref ffn --out "results/scans/${tag}_paired_vs_ffn.md"
python -m sim.report direction results/scans/${tag}_*_pointmass.csv --axis y --out "results/scans/${tag}_direction.md"
