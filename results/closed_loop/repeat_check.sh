#!/usr/bin/env bash
# Re-flies the committed sb120 episodes of PLANNERS (default "baseline ffn_int8 rnn_int8") with the
# current code into runs/repeat_check/ and counts, per planner, the episodes whose outcome, step count
# and path length repeat exactly those of results/closed_loop/sb120_random_<planner>_pointmass.csv:
# the check that a change of the planner's arithmetic (e.g. the compiled step of the fifth session)
# leaves the committed results standing. Prints one line per planner and lists the episodes that differ.
set -euo pipefail
cd "$(dirname "$0")/../.."
mkdir -p runs/repeat_check
for p in ${PLANNERS:-baseline ffn_int8 rnn_int8}; do
  new="runs/repeat_check/sb120_random_${p}_pointmass.csv"
  python -m sim.evaluate --max-steps 1000 --world sphere_box:120 --planner "$p" --dynamics pointmass --protocol random \
    --runs 100 --seed 0 --jobs "${JOBS:-2}" --out "$new" > /dev/null
  python - "results/closed_loop/sb120_random_${p}_pointmass.csv" "$new" "$p" <<'PY'
import csv, sys
key = lambda r: (r["outcome"], r["steps"], r["path_length_m"])
old, new = ({r["episode"]: key(r) for r in csv.DictReader(open(f))} for f in sys.argv[1:3])
diff = [e for e in new if old[e] != new[e]]
print(f"{sys.argv[3]}: {len(new) - len(diff)} of {len(new)} episodes repeat step for step"
      + "".join(f"\n  episode {e}: {old[e]} -> {new[e]}" for e in diff))
PY
done
