"""One fidelity cell flown under several noise draws (``--set world.noise_draw=K``): how much of its
loss is the episodes' and how much the draw's (issue 14, twenty-third session).

    python results/fidelity/draws.py REF.csv DRAW.csv [DRAW.csv ...] [--out FILE.md]

REF is the planner's point-mass cell on the same episodes (the paper rung: it has no noise to
draw). Prints each draw's success and its paired difference to REF (``sim.eval.fidelity
.paired_files``), the mean over the draws, and over the episodes REF solves how many fail in
every draw, in some, and in none: an episode that fails in every draw is the planner's and the
body's, one that fails in some is the draw's.
"""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pairs import cli  # noqa: E402  (results/fidelity/pairs.py, beside this script)

from sim.eval.fidelity import paired_files  # noqa: E402
from sim.eval.runner import read_rows  # noqa: E402


def successes(path: Path) -> dict[int, bool]:
    """Episode index -> solved, of one cell CSV."""
    return {int(r["episode"]): r["outcome"] == "success" for r in read_rows(path)}


def report(ref: Path, draws: list[Path]) -> str:
    lines = ["| draw | n | success | vs REF [95 % CI] | lost / gained | McNemar p |",
             "|---|---|---|---|---|---|"]
    deltas = []
    for d in draws:
        p = paired_files(d, ref)
        deltas.append(p["delta"])
        lines.append(f"| {d} | {p['n']} | {p['rate'][0]:.3f} | {p['delta']:+.3f} "
                     f"[{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} "
                     f"| {p['p']:.2g} |")
    cells = [successes(d) for d in draws]
    solved = [e for e, ok in successes(ref).items() if ok and all(e in c for c in cells)]
    fails = [sum(not c[e] for c in cells) for e in solved]
    always = sum(f == len(cells) for f in fails)
    some = sum(0 < f < len(cells) for f in fails)
    lines += ["", f"REF: {ref}; mean difference over {len(draws)} draws: {sum(deltas) / len(deltas):+.4f}",
              f"of the {len(solved)} episodes REF solves: {always} fail in every draw, {some} in some, "
              f"{len(solved) - always - some} in none"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    sys.exit(cli(__doc__, report))
