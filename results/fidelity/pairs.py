"""Pair fidelity cells episode by episode against one reference cell (issue 14's ablation tables).

    python results/fidelity/pairs.py REF.csv CELL.csv [CELL.csv ...] [--out FILE.md]

Each row: the cell against REF over their common episodes (``sim.eval.fidelity.paired_files``:
the paired difference in success, its 95 % interval, lost / gained, exact McNemar p), the cell's
outcome counts, the median path length (m) of its solved and of its failed episodes, and in how
many episodes its step count equals REF's (the same trajectory length, not only the same outcome).
"""

from __future__ import annotations

import argparse
import statistics
import sys
from collections import Counter
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from sim.eval.fidelity import paired_files, read_rows  # noqa: E402

HEAD = ("| cell | vs | n | success | vs success | Δ [95 % CI] | lost / gained | McNemar p | outcomes "
        "| median path m (solved / failed) | same steps |\n|---|---|---|---|---|---|---|---|---|---|---|")


def _median(rows: list[dict], solved: bool) -> str:
    paths = [float(r["path_length_m"]) for r in rows if (r["outcome"] == "success") == solved]
    return f"{statistics.median(paths):.1f}" if paths else "–"


def row(ref: Path, cell: Path) -> str:
    p = paired_files(cell, ref)
    mine = {r["episode"]: r for r in read_rows(cell)}
    theirs = {r["episode"]: r for r in read_rows(ref)}
    common = [mine[e] for e in mine if e in theirs]
    same = sum(r["steps"] == theirs[r["episode"]]["steps"] for r in common)
    outcomes = ", ".join(f"{k} {v}" for k, v in sorted(Counter(r["outcome"] for r in common).items()))
    return (f"| {cell.parent.name}/{cell.stem} | {ref.parent.name}/{ref.stem} | {p['n']} "
            f"| {p['rate'][0]:.3f} | {p['rate'][1]:.3f} "
            f"| {p['delta']:+.3f} [{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] "
            f"| {p['lost']} / {p['gained']} | {p['p']:.2g} | {outcomes} "
            f"| {_median(common, True)} / {_median(common, False)} | {same} |")


def table(ref: Path, cells: list[Path]) -> str:
    return "\n".join([HEAD, *(row(ref, c) for c in cells)]) + "\n"


def emit(text: str, out: Path | None) -> int:
    """Print ``text`` (markdown) and write it to ``out`` where given; the exit status 0."""
    if out:
        out.write_text(text)
    print(text, end="")
    return 0


def cli(doc: str, build) -> int:
    """``REF CELL... [--out FILE]``: print ``build(REF, CELLS)`` (markdown) and write it to FILE."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("ref", type=Path)
    ap.add_argument("cells", type=Path, nargs="+")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    return emit(build(args.ref, args.cells), args.out)


if __name__ == "__main__":
    sys.exit(cli(__doc__, table))
