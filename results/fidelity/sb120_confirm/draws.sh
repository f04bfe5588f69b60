#!/usr/bin/env bash
# The confirmatory split's quadrotor cells under noise draws DRAWS (default 1-4; draw 0 is run.sh's),
# so that the split is read over five draws as the committed one is (results/fidelity/draws.py).
#   usage: [DRAWS="1 2 3 4"] [RUNS=200] [JOBS=2] [OUT=results/fidelity/sb120_confirm] bash results/fidelity/sb120_confirm/draws.sh
set -euo pipefail
cd "$(dirname "$0")"
for d in ${DRAWS:-1 2 3 4}; do DRAW="$d" bash run.sh; done
