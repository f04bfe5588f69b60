#!/usr/bin/env bash
# The transfer study on the structured split (TEST_SPECS.md): every planner of PLANNERS on every kind,
# random protocol, 2000 steps, then the paired table against the baseline.
#   PLANNERS  default "baseline expert ffn ffn_modes"     RUNS  episodes per kind (test 100, dev 50)
#             (the eighth session's test split: PLANNERS="baseline ffn expert", then PLANNERS=ffn_mix)
#             (fourteenth session: DEV=1 RUNS=30 JOBS=1 PLANNERS=ffn_ens_hold, then the test split
#             with PLANNERS=ffn_ens_hold JOBS=1)
#   DEV=1     the development split (seeds 500+) instead of the frozen test split (seeds 1000+)
#   JOBS      worker processes (default: all cores)
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ "${DEV:-0}" = 1 ]; then base=500; runs="${RUNS:-50}"; split=dev; else base=1000; runs="${RUNS:-100}"; split=test; fi
out="results/transfer/$split"; mkdir -p "$out"
for spec in "rooms:12" "corridors:6" "traps:6"; do
  for p in ${PLANNERS:-baseline expert ffn ffn_modes}; do
    python -m sim.evaluate --world "$spec:$base" --planner "$p" --protocol random --seed 0 --max-steps 2000 \
      --runs "$runs" --jobs "${JOBS:-$(nproc)}" --out "$out/${spec%%:*}_${p}.csv" ${EXTRA:-}
  done
done
python -m sim.report table "$out"/*.csv --out "$out/table.md"
python -m sim.report paired "$out"/*.csv --ref baseline --out "$out/paired.md"
python -m sim.report paired "$out"/*.csv --ref ffn --out "$out/paired_vs_ffn.md"   # new weights vs shipped
python -m sim.report paired "$out"/*.csv --ref ffn_mix_modes --out "$out/paired_vs_modes.md"   # the trail vs its decoding without
