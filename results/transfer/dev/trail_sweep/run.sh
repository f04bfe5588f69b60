#!/usr/bin/env bash
# Development-split sweep of the breadcrumb trail's geometry (planner.decoding.TrailConfig), 30
# episodes per kind, after the test split had been flown with the default (weight 1, probe 1.5 m,
# radius 1 m): each variant is ffn_mix_trail with --set overrides; one CSV per kind and variant here.
set -euo pipefail
cd "$(dirname "$0")/../../../.."
declare -A VARIANTS=(
  [w3]="planner.trail.weight=3"
  [p3r15]="planner.trail.probe_m=3 planner.trail.radius_m=1.5"
  [p3r15w3]="planner.trail.probe_m=3 planner.trail.radius_m=1.5 planner.trail.weight=3"
)
for v in ${SWEEP:-w3 p3r15 p3r15w3}; do
  sets=(); for s in ${VARIANTS[$v]}; do sets+=(--set "$s"); done
  for spec in rooms:12 corridors:6 traps:6; do
    python -m sim.evaluate --world "$spec:500" --planner ffn_mix_trail "${sets[@]}" --protocol random --seed 0 \
      --max-steps 2000 --runs 30 --jobs "${JOBS:-2}" --out "results/transfer/dev/trail_sweep/${spec%%:*}_$v.csv"
  done
done
