"""One fidelity cell flown under several noise draws (``--set world.noise_draw=K``): how much of its
loss is the episodes' and how much the draw's (issue 14, twenty-third session).

    python results/fidelity/draws.py REF.csv DRAW.csv [DRAW.csv ...] \
        [--pool REF.csv DRAW.csv [DRAW.csv ...]]... [--ref-draw REF_K.csv]... [--out FILE.md]

REF is the planner's point-mass cell on the same episodes (the paper rung: it has no noise to
draw). Prints each draw's success and its paired difference to REF (``sim.eval.fidelity
.paired_files``), the mean over the draws, and over the episodes REF solves how many fail in
every draw, in some, and in none: an episode that fails in every draw is the planner's and the
body's, one that fails in some is the draw's. The mean's 95 % interval takes each episode's success
averaged over the draws minus REF's as one paired sample (``episode_deltas``): the draws fly
the same episodes, so the episodes, not the flights, are the independent units. Each ``--pool``
adds another split (its own REF and draws, e.g. the tuning split): its table follows, and a last
line pools every split's episodes into one draw-averaged difference. Each ``--ref-draw`` is REF
flown under another draw (a perturbed point mass, ``results/fidelity/floor.sh``): the reference of
the draw-averaged line is then each episode's success averaged over REF and those files
(``mean_success``), on the first split only.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from pairs import emit  # noqa: E402  (results/fidelity/pairs.py, beside this script)

from sim.eval.fidelity import paired_files  # noqa: E402
from sim.eval.runner import read_rows  # noqa: E402
from sim.eval.stats import mean_interval  # noqa: E402


def successes(path: Path) -> dict[int, bool]:
    """Episode index -> solved, of one cell CSV."""
    return {int(r["episode"]): r["outcome"] == "success" for r in read_rows(path)}


def mean_success(cells: list[dict[int, bool]]) -> dict[int, float]:
    """Episode index -> success averaged over ``cells``, over the episodes they all share."""
    common = sorted(set(cells[0]).intersection(*cells[1:]))
    return {e: float(np.mean([c[e] for c in cells])) for e in common}


def episode_deltas(ref: dict[int, float], cells: list[dict[int, bool]]) -> np.ndarray:
    """d_i = mean over the draws of success_i - ref_i, over the episodes every cell and REF share."""
    mean = mean_success(cells)
    return np.array([m - ref[e] for e, m in mean.items() if e in ref], float)


def interval_line(d: np.ndarray, what: str) -> str:
    """The mean of ``d`` with its 95 % interval (``sim.eval.stats.mean_interval``, as
    ``sim.eval.fidelity.paired_delta``), one markdown line."""
    mean, half = mean_interval(d)
    return (f"{what} over {len(d)} episodes: {mean:+.4f} [{mean - half:+.3f}, {mean + half:+.3f}] "
            "(95 %, episodes as units)")


def report(ref: Path, draws: list[Path], ref_draws: tuple[Path, ...] = ()) -> tuple[str, np.ndarray]:
    """One split's markdown table and summary lines, and its per-episode ``episode_deltas``
    (against REF averaged with ``ref_draws`` where there are any)."""
    lines = ["| draw | n | success | vs REF [95 % CI] | lost / gained | McNemar p |",
             "|---|---|---|---|---|---|"]
    deltas = []
    for d in draws:
        p = paired_files(d, ref)
        deltas.append(p["delta"])
        lines.append(f"| {d} | {p['n']} | {p['rate'][0]:.3f} | {p['delta']:+.3f} "
                     f"[{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} "
                     f"| {p['p']:.2g} |")
    cells, base = [successes(d) for d in draws], successes(ref)
    solved = [e for e, ok in base.items() if ok and all(e in c for c in cells)]
    fails = [sum(not c[e] for c in cells) for e in solved]
    always = sum(f == len(cells) for f in fails)
    some = sum(0 < f < len(cells) for f in fails)
    lines += ["", f"REF: {ref}; mean difference over {len(draws)} draws: {sum(deltas) / len(deltas):+.4f}",
              f"of the {len(solved)} episodes REF solves: {always} fail in every draw, {some} in some, "
              f"{len(solved) - always - some} in none"]
    d = episode_deltas(base, cells)
    lines.append(interval_line(d, "draw-averaged paired difference"))
    if ref_draws:
        refs = mean_success([base] + [successes(r) for r in ref_draws])
        names = ", ".join(map(str, ref_draws))
        lines.append(f"REF averaged over itself and {len(ref_draws)} more draws ({names}): "
                     f"success {np.mean(list(refs.values())):.4f}")
        d = episode_deltas(refs, cells)
        lines.append(interval_line(d, "draw-averaged paired difference against the draw-averaged REF"))
    return "\n".join(lines) + "\n", d


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("ref", type=Path)
    ap.add_argument("cells", type=Path, nargs="+")
    ap.add_argument("--pool", type=Path, nargs="+", action="append", default=[],
                    help="another split: its REF.csv, then its DRAW.csv files")
    ap.add_argument("--ref-draw", type=Path, action="append", default=[],
                    help="REF under another draw; the first split's REF is averaged over them")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if any(len(g) < 2 for g in args.pool):
        ap.error("--pool takes a REF.csv and at least one DRAW.csv")
    parts = [report(args.ref, args.cells, tuple(args.ref_draw))] + [report(g[0], g[1:]) for g in args.pool]
    text = "\n".join(t for t, _ in parts)
    if args.pool:
        text += "\n" + interval_line(np.concatenate([d for _, d in parts]),
                                     f"pooled over {len(parts)} splits, draw-averaged") + "\n"
    return emit(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
