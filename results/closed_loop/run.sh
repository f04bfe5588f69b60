#!/usr/bin/env bash
# Regenerates results/closed_loop/*.csv, table.md and paired.md (each planner against the baseline on
# the same episodes): every planner, point mass, random protocol
# (paper protocol b), 100 episodes per world (episode i flies world seed i), on sphere_box:120 and
# planes:50. Resumable: re-running skips done rows. WORLDS, PLANNERS, JOBS and DYNAMICS (pointmass or
# quadrotor; the quadrotor rows ran with DYNAMICS=quadrotor WORLDS=sphere_box:120 PLANNERS="baseline ffn rnn")
# override the defaults.
# Learned planners use the shipped weights (planner/weights/*.pt); missing ones are skipped. The
# ensemble ran with WORLDS="sphere_box:120 planes:50" PLANNERS=ffn_ens_trail (eleventh session), then
# PLANNERS=ffn_ens_stall (twelfth), then PLANNERS=ffn_ens_hold JOBS=1 (fourteenth). The int8
# query path of the same weights ran with WORLDS=sphere_box:120 PLANNERS="ffn_int8 rnn_int8 sffn_int8"
# and WORLDS=planes:50 PLANNERS="ffn_int8 rnn_int8";
# paired_int8.md pairs each with its float32 planner.
set -euo pipefail
cd "$(dirname "$0")/../.."
for w in ${WORLDS:-sphere_box:120 planes:50}; do
  tag="${w/sphere_box:/sb}"; tag="${tag/planes:/planes}"
  for p in ${PLANNERS:-baseline expert ffn sffn rnn}; do
    # skipped where its weights are missing (the registry's availability: ffn_ens_* needs ffn and ffn_mix)
    python -c "import sys; from planner.registry import is_available; sys.exit(not is_available('$p'))" || continue
    python -m sim.evaluate --max-steps 1000 --world "$w" --planner "$p" --dynamics "${DYNAMICS:-pointmass}" --protocol random \
      --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "results/closed_loop/${tag}_random_${p}_${DYNAMICS:-pointmass}.csv"
  done
done
python -m sim.report table results/closed_loop/*_random_*.csv --out results/closed_loop/table.md
python -m sim.report paired results/closed_loop/*_random_*.csv --ref baseline --out results/closed_loop/paired.md
for p in ffn sffn rnn; do  # the int8 query path against float32, same weights and episodes
  for f in results/closed_loop/*_random_"${p}"_int8_pointmass.csv; do
    [ -f "$f" ] && python -m sim.report paired "${f/_int8/}" "$f" --ref "$p" --out "$f.paired.tmp"
  done
done
for f in results/closed_loop/*_int8_pointmass.csv.paired.tmp; do [ -f "$f" ] && { cat "$f"; echo; }; done \
  > results/closed_loop/paired_int8.md
rm -f results/closed_loop/*.paired.tmp
