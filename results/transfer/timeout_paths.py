"""Median path length (m) of the timed-out test-split episodes per planner and kind: whether a planner's
failures stall (short paths) or cycle (long ones).

    python results/transfer/timeout_paths.py > results/transfer/test/timeout_paths.md
"""

import csv
import statistics
from pathlib import Path

test = Path(__file__).parent / "test"
print("| kind | planner | timeouts | median path of a timeout (m) |\n|---|---|---|---|")
for kind in ("rooms", "corridors", "traps"):
    for planner in ("baseline", "ffn", "ffn_mix", "ffn_mix_modes", "ffn_trail", "ffn_mix_trail"):
        rows = list(csv.DictReader((test / f"{kind}_{planner}.csv").open()))
        paths = [float(r["path_length_m"]) for r in rows if r["outcome"] == "timeout"]
        med = f"{statistics.median(paths):.1f}" if paths else "–"
        print(f"| {kind} | {planner} | {len(paths)} | {med} |")
