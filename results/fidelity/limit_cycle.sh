#!/usr/bin/env bash
# Full realism's collisions for the best planner with the near field (thirty-first session):
# two collided episodes of the committed split (18 and 83 of sphere_box:120) re-flown with
# results/fidelity/trace_episode.py, each piece of realism taken away in turn, then the last 45
# steps of episode 83 (the lateral cycle in a gap). Writes OUT (results/fidelity/sb120/limit_cycle.md).
#   usage: [OUT=results/fidelity/sb120/limit_cycle.md] bash results/fidelity/limit_cycle.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
out="${OUT:-results/fidelity/sb120/limit_cycle.md}"
T=results/fidelity/trace_episode.py; R=full+body+predict+net+turn2+near6; P=point+body+net+turn2+near6
declare -A CASES=(
  ["1 full realism"]="$R"
  ["2 no wind"]="$R vehicle.params.wind.mean_speed_mps=0 vehicle.params.wind.gust_std_mps=0"
  ["3 no state noise"]="$R loop.state_noise.position_std_m=0 loop.state_noise.velocity_std_mps=0"
  ["4 no latency"]="$R loop.latency_steps=0"
  ["5 no rotor lag"]="$R vehicle.params.motor_tau_s=0"
  ["6 plans from the reference"]="$R vehicle.params.plan_from=reference"
  ["7 quadrotor, ideal motors, nothing else"]="$P vehicle.dynamics=quadrotor vehicle.params.motor_tau_s=0"
  ["8 point mass, 0.13 s acceleration lag"]="$P vehicle.params.accel_tau_s=0.13"
)
{
  echo "# Full realism's collisions with the near field: two episodes, one piece of realism removed at a time"
  echo; echo "Made by \`bash results/fidelity/limit_cycle.sh\` (ffn_body64_hold, sphere_box:120, committed split)."
  echo; echo '```'
  for ep in 18 83; do
    for name in $(printf '%s\n' "${!CASES[@]}" | sort | tr ' ' '~'); do
      label="${name//\~/ }"
      # shellcheck disable=SC2086
      echo "episode $ep, ${label#* }: $(python $T sphere_box:120 "$ep" ffn_body64_hold ${CASES[$label]} --tail 0)"
    done
  done
  echo; echo "episode 83, full realism, the last 45 steps:"
  python $T sphere_box:120 83 ffn_body64_hold "$R" --tail 45
  echo '```'
} > "$out"
echo "wrote $out"
