#!/usr/bin/env bash
# A second DAgger round on the quadrotor (thirty-third session; issue 14 section 3). Round 1
# (twenty-first session, ffn_bodydag) flew ffn_body64_hold on full+body+predict+net; the best
# planner has since been flown on full+body+predict+net+turn2+near6 (the turn limit, 24th session,
# and the near-field body, 30th). DAgger's next round flies the previous round's policy where it
# is used: ffn_bodydag_hold on that rung, in new training worlds (OFFSET 5,010,000: seeds from
# 5,110,000, none of round 1's), with a fresh uniform body set (SEEDS per count), and fine-tunes
# round 1's weights on both (round 1's on-policy shards stayed on the lent machine, so its states
# enter through the initial weights only). Shipped as planner/weights/ffn_bodydag2.pt if an epoch
# beats round 1's weights (thirty-third session: none did, the script stopped at exit 3, nothing flew).
#
# Then ffn_bodydag2_hold is flown, 200 episodes a cell, on the three sb120 splits (tuning first):
# its paper rung and full+body+predict+net+turn2+near6, then point+body+net+turn2+near6.
#
# The rule, written before it flew: ffn_bodydag2_hold replaces ffn_body64_hold as issue 14's best
# planner only if on the tuning split (sb120_tune) its full-realism cell both succeeds at least as
# often as ffn_body64_hold's (0.960) and loses no more against its own paper rung (ffn_body64_hold:
# 0.970 -> 0.960, -0.010). The confirmatory and committed splits are then the test.
#
# On the lent machine (16 cores), through training/device_launch.sh:
#   OUT=runs/dev/dag2 SEEDS=8 FLIGHTS=480 JOBS=16 TRAIN_S=60 LR=3e-5 BATCH=1024 SAMPLES_PER_EPOCH=512000 THREADS=8
# On the 2-core box at a small scale (a smoke run): OUT=runs/dag2 SEEDS=1 FLIGHTS=4 TRAIN_S=30
#   SAMPLES_PER_EPOCH=4096 RUNS=2 SPLITS=tune
set -euo pipefail
cd "$(dirname "$0")/../../.."
export NAME=ffn_bodydag2 PLANNER=ffn_bodydag_hold RUNG=full+body+predict+net+turn2+near6
export INIT=planner/weights/ffn_bodydag.pt OFFSET=5010000 EVAL=0
bash results/fidelity/train/run_dagger_body.sh
source results/fidelity/splits.sh
fly() {  # split rungs
  OMP_NUM_THREADS=1 python -m sim.fidelity --world "${WORLD[$1]}" --seed "${SEED[$1]}" \
    --planners ffn_bodydag2_hold --rungs "$2" --runs "${RUNS:-200}" --max-steps 1000 \
    --jobs "${JOBS:-2}" --out "${EVAL_OUT:-results/fidelity}/${DIR[$1]}"
}
for split in ${SPLITS:-tune confirm committed}; do fly "$split" paper,full+body+predict+net+turn2+near6; done
for split in ${SPLITS:-tune confirm committed}; do fly "$split" point+body+net+turn2+near6; done
