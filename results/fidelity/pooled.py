"""Cells flown on several splits, each paired with a reference cell of its split, and pooled over
all of them (issue 14, twenty-fourth session): a lever's difference on each split and on the
union of their episodes (``sim.eval.fidelity.paired_delta`` over the episodes of every split).

    python results/fidelity/pooled.py --splits DIR [DIR ...] --ref REL CELL_REL [CELL_REL ...] [--out FILE.md]

REL and each CELL_REL are CSV paths relative to every split folder DIR (e.g.
``paper/ffn_body64_hold.csv``). Prints one row per cell: its success and difference on each
split, then pooled, with the paired 95 % interval, lost / gained and the exact McNemar p.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pairs import emit  # noqa: E402  (results/fidelity/pairs.py, beside this script)

from sim.eval.fidelity import paired_delta, paired_files  # noqa: E402
from sim.eval.runner import read_rows  # noqa: E402


def rows_of(path: Path, split: int) -> dict[tuple[int, int], dict]:
    """A cell CSV's rows keyed by (split, episode)."""
    return {(split, int(r["episode"])): r for r in read_rows(path)}


def cell_row(splits: list[Path], ref: str, cell: str) -> str:
    parts, pooled_cell, pooled_ref = [], {}, {}
    for k, d in enumerate(splits):
        p = paired_files(d / cell, d / ref)  # also checks that the two fly the same episodes
        parts.append(f"{p['rate'][0]:.3f} ({p['delta']:+.3f})")
        pooled_cell |= rows_of(d / cell, k)
        pooled_ref |= rows_of(d / ref, k)
    q = paired_delta(pooled_cell, pooled_ref)
    return (f"| {cell} | " + " | ".join(parts) + f" | {q['n']} | {q['delta']:+.3f} "
            f"[{q['ci95'][0]:+.3f}, {q['ci95'][1]:+.3f}] | {q['lost']} / {q['gained']} | {q['p']:.2g} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--splits", type=Path, nargs="+", required=True)
    ap.add_argument("--ref", required=True)
    ap.add_argument("cells", nargs="+")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    head = " | ".join(f"{d} success (Δ)" for d in args.splits)
    lines = [f"| cell vs {args.ref} | {head} | pooled n | pooled Δ [95 % CI] | lost / gained | McNemar p |",
             "|---" * (len(args.splits) + 5) + "|"]
    lines += [cell_row(args.splits, args.ref, c) for c in args.cells]
    text = "\n".join(lines) + "\n"
    return emit(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
