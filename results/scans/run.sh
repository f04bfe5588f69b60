#!/usr/bin/env bash
# Regenerates results/scans/runs.jsonl: one sim.run episode (random protocol, seed 0..2) per
# planner x dynamics in both scanned worlds, logs under runs/scans/, JSON lines collected here, and
# each log summarised by sim.inspect (results/scans/inspect.txt). Needs SCAN_DATA_DIR for the first
# (converting) run.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/scans/runs.jsonl; : > "$out"; : > results/scans/inspect.jsonl
for w in sun3d bundlefusion_apt0; do
  for p in ${PLANNERS:-baseline expert}; do
    for d in pointmass quadrotor; do
      for s in ${SEEDS:-0 1 2}; do
        log="runs/scans/$w-$p-$d-s$s.mcap"
        python -m sim.run --max-steps 1000 --world "$w" --planner "$p" --dynamics "$d" --seed "$s" --log "$log" --force \
          | tail -n 1 >> "$out"
        python -m sim.inspect "$log" --json >> results/scans/inspect.jsonl
      done
    done
  done
done
