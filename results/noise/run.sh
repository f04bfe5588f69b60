#!/usr/bin/env bash
# Regenerates results/noise/: robustness to ray noise (Meijer et al.: "up to 30% sensor noise without
# degeneration of performance"; Table III: SUN3D, sigma 0-0.4). Random protocol, point mass, RUNS
# episodes (default 100), every ray hit read as d * (1 + N(0, sigma^2)) with a per-episode seeded
# stream, for each sigma in NOISES. The noiseless point of each planner is the committed run of the
# same episodes (results/closed_loop/ for sphere_box:120, results/scans/ for a scan), so every noisy
# run is paired with it (success_vs_noise*.md) and with the baseline at the same noise (paired*.md).
#   WORLD     sphere_box:120 (default; files sb120_*) or sun3d (files sun3d_*; needs SCAN_DATA_DIR)
#   PLANNERS, NOISES, JOBS override. Resumable. Runs: NOISES="0.3 0.1 0.2" (sb120, 2026-12-13), then
#   NOISES=0.4 (sb120) and WORLD=sun3d PLANNERS="ffn rnn" NOISES=0.4 (twelfth session, 2026-12-21).
set -euo pipefail
cd "$(dirname "$0")/../.."
world="${WORLD:-sphere_box:120}"
case "$world" in
  sphere_box:120) tag=sb120; clean_of() { echo "results/closed_loop/sb120_random_$1_pointmass.csv"; }
                  suffix="" ;;
  sun3d) tag=sun3d; clean_of() { echo "results/scans/eval_sun3d_$1_pointmass.csv"; }; suffix=_sun3d ;;
  *) echo "results/noise/run.sh: WORLD must be sphere_box:120 or sun3d, got $world" >&2; exit 2 ;;
esac
PLANNERS="${PLANNERS:-baseline ffn rnn}"
for s in ${NOISES:-0.3 0.1 0.2}; do
  for p in $PLANNERS; do
    case "$p" in baseline|expert) ;; *) [ -f "planner/weights/$p.pt" ] || continue ;; esac
    python -m sim.evaluate --max-steps 1000 --world "$world" --planner "$p" --dynamics pointmass --protocol random \
      --noise "$s" --runs "${RUNS:-100}" --seed 0 --jobs "${JOBS:-2}" --out "results/noise/${tag}_random_${p}_noise${s}.csv"
  done
done
clean=(); noisy=(results/noise/${tag}_random_*_noise*.csv)
for f in "${noisy[@]}"; do  # each planner that has a noisy run, with its noiseless one
  p="${f#results/noise/${tag}_random_}"; p="${p%_noise*}"; c="$(clean_of "$p")"
  [[ -f "$c" && " ${clean[*]} " != *" $c "* ]] && clean+=("$c")
done
python -m sim.report noise "${clean[@]}" "${noisy[@]}" --out "results/noise/success_vs_noise${suffix}.png"
if ls results/noise/${tag}_random_baseline_noise*.csv > /dev/null 2>&1; then  # a reference to pair with
  python -m sim.report paired "${noisy[@]}" --ref baseline --out "results/noise/paired${suffix}.md"
fi
