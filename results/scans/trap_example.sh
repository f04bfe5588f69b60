#!/usr/bin/env bash
# Regenerates results/scans/bf_trap_ffn_e1.png: episode 1 of the random protocol (seed 0) in
# bundlefusion_apt0, one of the runs toward -y that every reactive planner loses (eval_direction.md):
# the shipped FFN, point mass, drawn by `sim.inspect --plot`. Needs SCAN_DATA_DIR for a first load.
set -euo pipefail
cd "$(dirname "$0")/../.."
python -m sim.run --world bundlefusion_apt0 --planner ffn --protocol random --seed 0 --episode 1 \
  --log runs/bf_trap_ffn_e1.mcap --force
python -m sim.inspect runs/bf_trap_ffn_e1.mcap --plot results/scans/bf_trap_ffn_e1.png
