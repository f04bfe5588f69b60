#!/usr/bin/env bash
# The real office floor fr079 (OctoMap, routes up to 40 m) in full realism (thirty-third session):
# the default planner ffn_bmix_hold on its paper rung, its own point mass with the body levers
# (point+body+net+turn2) and full realism with them (full+body+predict+net+turn2, the rung its
# sun3d / bundlefusion_apt0 cells flew, twenty-ninth session); the baseline on its paper rung and
# in full realism with its levers (full+body+predict). 50 episodes a cell, 2,000 steps or 100 per
# geodesic metre (the scans' fr079 protocol, results/scans/eval.sh), so the paper cells are the
# episodes of results/scans/eval2000b100_fr079_*_pointmass.csv (the same config hash).
# FLY=1 flies (the 2-core box: about 60 s a quadrotor episode with 2 processes, 2 h in all; the
# cached fr079 scene: `SCAN_DATA_DIR=../shared/data python -m scenes.build fr079`), then the
# table (fr079/fidelity.md, fidelity.png) and the pairings (fr079/pairs.md).
#   usage: [FLY=1] [OUT=results/fidelity/fr079] [JOBS=2] bash results/fidelity/fr079.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${OUT:-results/fidelity/fr079}"
A=(--world fr079 --runs 50 --max-steps 2000 --set loop.steps_per_geodesic_m=100 --out "$out")
if [ "${FLY:-0}" = 1 ]; then
  python -m sim.fidelity "${A[@]}" --jobs "${JOBS:-2}" --planners ffn_bmix_hold --rungs paper,full+body+predict+net+turn2,point+body+net+turn2
  python -m sim.fidelity "${A[@]}" --jobs "${JOBS:-2}" --planners baseline --rungs paper,full+body+predict
fi
python -m sim.fidelity "${A[@]}" --planners ffn_bmix_hold,baseline \
  --rungs paper,point+body+net+turn2,full+body+predict,full+body+predict+net+turn2 --report-only > /dev/null
P=results/fidelity/pairs.py; F=full_plus_body_plus_predict_plus_net_plus_turn2; Q=point_plus_body_plus_net_plus_turn2
{ python $P "$out/paper/ffn_bmix_hold.csv" "$out/$Q/ffn_bmix_hold.csv" "$out/$F/ffn_bmix_hold.csv"
  python $P "$out/$Q/ffn_bmix_hold.csv" "$out/$F/ffn_bmix_hold.csv" | tail -1
  python $P "$out/paper/baseline.csv" "$out/full_plus_body_plus_predict/baseline.csv" | tail -1
  python $P "$out/full_plus_body_plus_predict/baseline.csv" "$out/$F/ffn_bmix_hold.csv" | tail -1; } > "$out/pairs.md"
cat "$out/pairs.md"
