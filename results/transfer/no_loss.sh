#!/usr/bin/env bash
# The no-loss check of issue 12 on the paper's worlds: the new weights against the shipped FFN and RNN on
# the same 100 episodes (results/closed_loop/run.sh flew them: WORLDS="sphere_box:120 planes:50"
# PLANNERS=ffn_mix, then PLANNERS=ffn_mix_modes JOBS=1, then PLANNERS=ffn_mix_trail JOBS=2,
# then PLANNERS=ffn_ens_trail, then PLANNERS=ffn_ens_stall, then PLANNERS=ffn_ens_hold JOBS=1, then PLANNERS=ffn_bmix_hold JOBS=2). Writes no_loss.md: one table per reference.
set -euo pipefail
cd "$(dirname "$0")/../.."
: > results/transfer/no_loss.md
for ref in ffn rnn; do
  for w in sb120 planes50; do
    python -m sim.report paired results/closed_loop/${w}_random_{ffn,ffn_mix,ffn_mix_modes,ffn_mix_trail,ffn_ens_trail,ffn_ens_stall,ffn_ens_hold,ffn_bmix_hold,rnn,baseline}_pointmass.csv \
      --ref "$ref" --out "results/transfer/no_loss_$w.tmp"
  done
  { echo "Against the shipped $ref:"; echo; cat results/transfer/no_loss_sb120.tmp
    tail -n +3 results/transfer/no_loss_planes50.tmp; echo; } >> results/transfer/no_loss.md
  rm results/transfer/no_loss_*.tmp
done
