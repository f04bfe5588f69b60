#!/usr/bin/env bash
# Regenerates results/scans/probe.jsonl: `training.probe` (label error without flying) of the shipped
# FFN and sFFN at the goals of the first 8 random-protocol episodes (seed 0), 256 labelled free
# positions each, in the two generated evaluation worlds and zero-shot in both scans. One JSON line
# per (world, planner). Needs SCAN_DATA_DIR for a first load of each scan.
set -euo pipefail
cd "$(dirname "$0")/../.."
out=results/scans/probe.jsonl
: > "$out.tmp"
for w in sb120 planes:50 sun3d bundlefusion_apt0; do
  for p in ffn sffn; do
    python -m training.probe --world "$w" --planner "$p" --episodes 8 --positions 256 --seed 0 >> "$out.tmp"
  done
done
mv "$out.tmp" "$out"
