#!/usr/bin/env bash
# Regenerates results/closed_loop/rnn_sb120_s0.png: one episode of the shipped RNN in sphere_box:120
# (seed 0, point mass), drawn by `sim.inspect --plot` with the trajectory coloured by LSTM influence.
set -euo pipefail
cd "$(dirname "$0")/../.."
python -m sim.run --max-steps 1000 --world sb120 --planner rnn --seed 0 --log runs/rnn_sb120_s0.mcap --force
python -m sim.inspect runs/rnn_sb120_s0.mcap --plot results/closed_loop/rnn_sb120_s0.png
