#!/usr/bin/env bash
# The no-loss check of issue 12 on the paper's worlds: new weights against the shipped FFN and RNN on the
# same 100 episodes (results/closed_loop/run.sh flew them: WORLDS="sphere_box:120 planes:50" PLANNERS=ffn_mix).
set -euo pipefail
cd "$(dirname "$0")/../.."
for w in sb120 planes50; do
  python -m sim.report paired results/closed_loop/${w}_random_{ffn,ffn_mix,rnn,baseline}_pointmass.csv \
    --ref ffn --out "results/transfer/no_loss_$w.tmp"
done
cat results/transfer/no_loss_sb120.tmp <(tail -n +3 results/transfer/no_loss_planes50.tmp) > results/transfer/no_loss.md
rm results/transfer/no_loss_*.tmp
