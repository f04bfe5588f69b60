"""A cell's timeouts and how long its solved episodes take against a reference cell (issue 14,
twenty-fifth session): are full realism's remaining failures tracking, or the time budget?

    python results/fidelity/timeouts.py CELL.csv [CELL.csv ...] --ref REF.csv [--out FILE.md]

Per cell: the tracking RMS (m, the body against the planner's reference) of each timeout, sorted,
and the median ratio of the cell's step count to REF's over the episodes both solve.
"""

from __future__ import annotations

import argparse
import statistics
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pairs import emit  # noqa: E402  (results/fidelity/pairs.py, beside this script)

from sim.eval.runner import read_rows  # noqa: E402


def cell_line(cell: Path, ref: dict[str, dict]) -> str:
    rows = read_rows(cell)
    rms = sorted(float(r["tracking_rms_m"]) for r in rows if r["outcome"] == "timeout")
    solved = {e for e, r in ref.items() if r["outcome"] == "success"}
    both = [r for r in rows if r["outcome"] == "success" and r["episode"] in solved]
    steps = [int(r["steps"]) / int(ref[r["episode"]]["steps"]) for r in both]
    ratio = statistics.median(steps) if steps else float("nan")
    return (f"| {cell} | {len(rms)} | {' '.join(f'{x:.3f}' for x in rms) or '–'} "
            f"| {len(both)} | {ratio:.3f} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cells", type=Path, nargs="+")
    ap.add_argument("--ref", type=Path, required=True)
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    ref = {r["episode"]: r for r in read_rows(args.ref)}
    lines = [f"REF: {args.ref}", "",
             "| cell | timeouts | their tracking RMS m | both solved | median steps / REF's |",
             "|---|---|---|---|---|", *(cell_line(c, ref) for c in args.cells)]
    text = "\n".join(lines) + "\n"
    return emit(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
