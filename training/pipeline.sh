#!/usr/bin/env bash
# The whole learning pipeline: dense dataset -> FFN and sFFN -> DAgger RNN, at a scale set by env vars.
#   STAGES  which stages to run (default "data ffn dagger")
#   OUT     output folder (default runs/train)       SEEDS  worlds per obstacle count (paper 200)
#   JOBS    worker processes (default: all cores)   EPOCHS, SAMPLES, BATCH  FFN training (paper 300, 512000, 64)
#   TRAIN_S wall-clock cap per network (s; the last finished epoch's checkpoint is kept)
#   NETS    networks of the ffn stage, trained side by side (default "ffn sffn")
#   KINDS   dataset world kinds (default "sphere_box planes"; structured: rooms rooms2 corridors traps)
#   STRUCTURED_SEEDS  worlds per structured-kind count (default SEEDS: with "rooms corridors traps"
#           the structured worlds are then 1/3 of all)
#   SAMPLES_PER_WORLD  dataset positions per world (default 1024)
#   CLEARANCE_SAT  clearance label's saturation clearance (m; default 0.5, scenes.fields.ClearanceFieldConfig)
#   LABELS  labels of the ffn stage, each net trained once per label side by side (default "geodesic";
#           "geodesic clearance" writes <net>_geodesic.pt and <net>_clearance.pt, a lone label <net>.pt)
#   ROUNDS, DAGGER_WORLDS, VAL_WORLDS  DAgger rounds, rollouts per round, validation rollouts
#   INIT_WORLDS  initial FFN rollouts of DAgger (default 2 * DAGGER_WORLDS)
#   DAGGER_S wall-clock cap on DAgger (s; the RNN checkpoint of the last finished round is kept)
#   DAGGER_LR  DAgger learning rate (paper 1e-3)
# Defaults are a CPU scale that finishes in well under an hour on 2 cores; the shipped weights'
# model cards give the values used for them.
set -euo pipefail
cd "$(dirname "$0")/.."
OUT="${OUT:-runs/train}"; SEEDS="${SEEDS:-2}"; JOBS="${JOBS:-$(nproc)}"
EPOCHS="${EPOCHS:-20}"; SAMPLES="${SAMPLES:-20000}"; BATCH="${BATCH:-256}"; TRAIN_S="${TRAIN_S:-0}"
ROUNDS="${ROUNDS:-3}"; DAGGER_WORLDS="${DAGGER_WORLDS:-8}"; VAL_WORLDS="${VAL_WORLDS:-8}"
INIT_WORLDS="${INIT_WORLDS:-$((2 * DAGGER_WORLDS))}"
DAGGER_S="${DAGGER_S:-0}"; DAGGER_LR="${DAGGER_LR:-1e-3}"; STAGES="${STAGES:-data ffn dagger}"
NETS="${NETS:-ffn sffn}"; KINDS="${KINDS:-sphere_box planes}"; LABELS="${LABELS:-geodesic}"
STRUCTURED_SEEDS="${STRUCTURED_SEEDS:-}"; SAMPLES_PER_WORLD="${SAMPLES_PER_WORLD:-}"; CLEARANCE_SAT="${CLEARANCE_SAT:-}"
name() {  # name NET LABEL: the checkpoint stem of NET trained on LABEL
  if [ "$(echo $LABELS)" = "$2" ]; then echo "$1"; else echo "$1_$2"; fi
}
mkdir -p "$OUT"
cap() {  # cap SECONDS CMD...: CMD stopped by SIGINT after SECONDS if > 0; a stop by the cap is not an error
  local s="$1"; shift
  if [ "$s" -le 0 ]; then "$@"; return; fi
  timeout --signal=INT "$s" "$@" || { rc=$?; [ "$rc" -eq 124 ] || [ "$rc" -eq 130 ]; }
}
for stage in $STAGES; do
  case "$stage" in
    data)
      python -m training.dataset --out "$OUT/data" --seeds "$SEEDS" --kinds "$KINDS" --jobs "$JOBS" \
        ${STRUCTURED_SEEDS:+--structured-seeds "$STRUCTURED_SEEDS"} \
        ${SAMPLES_PER_WORLD:+--samples-per-world "$SAMPLES_PER_WORLD"} \
        ${CLEARANCE_SAT:+--clearance-saturation "$CLEARANCE_SAT"} --no-progress ;;
    ffn)
      for net in $NETS; do for label in $LABELS; do
        n="$(name "$net" "$label")"
        cap "$TRAIN_S" python -m training.train --model "$net" --label "$label" --data "$OUT/data" \
          --out "$OUT/$n.pt" --epochs "$EPOCHS" --samples-per-epoch "$SAMPLES" --batch "$BATCH" \
          --no-progress > "$OUT/$n.log" 2>&1 &
      done; done
      wait; for net in $NETS; do for label in $LABELS; do tail -n 3 "$OUT/$(name "$net" "$label").log"; done; done ;;
    dagger)  # from the FFN of lowest validation loss (of the first label; DAgger labels are geodesic)
      set -- $LABELS; ffn="$(name ffn "$1")"
      init="$OUT/$ffn.best.pt"; [ -f "$init" ] || init="$OUT/$ffn.pt"
      cap "$DAGGER_S" python -m training.dagger --init "$init" --out "$OUT/rnn.pt" --rounds "$ROUNDS" \
        --initial-worlds "$INIT_WORLDS" --worlds-per-round "$DAGGER_WORLDS" \
        --val-worlds "$VAL_WORLDS" --lr "$DAGGER_LR" --jobs "$JOBS" 2>&1 | grep --line-buffered -v "rollout/s" | tee "$OUT/dagger.log" ;;
    *) echo "unknown stage $stage" >&2; exit 2 ;;
  esac
done
