#!/usr/bin/env bash
# Regenerates the two trap plots of results/scans (random protocol, seed 0, point mass, drawn by
# `sim.inspect --plot`), each an episode that eval_direction.md counts among the lost ones:
#   bf_trap_ffn_e1.png    bundlefusion_apt0 episode 1 (toward -y, lost by every reactive planner), shipped FFN
#   sun3d_rnn_e2.png      sun3d episode 2 (toward +y, lost by the RNN only), shipped RNN, coloured by
#                         LSTM influence
# Needs SCAN_DATA_DIR for a first load of each scan.
set -euo pipefail
cd "$(dirname "$0")/../.."
python -m sim.run --max-steps 1000 --world bundlefusion_apt0 --planner ffn --protocol random --seed 0 --episode 1 \
  --log runs/bf_trap_ffn_e1.mcap --force
python -m sim.inspect runs/bf_trap_ffn_e1.mcap --plot results/scans/bf_trap_ffn_e1.png
python -m sim.run --max-steps 1000 --world sun3d --planner rnn --protocol random --seed 0 --episode 2 \
  --log runs/sun3d_rnn_e2.mcap --force
python -m sim.inspect runs/sun3d_rnn_e2.mcap --plot results/scans/sun3d_rnn_e2.png
