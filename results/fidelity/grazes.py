"""How many of a body cell's lost episodes the bodiless point mass solved only by grazing (issue 14,
thirty-second session): paths a sphere of the body's radius could not have flown.

    python results/fidelity/grazes.py REF.csv CELL.csv[,DRAW.csv...] [REF.csv CELL.csv ...] \
        [--radius-m 0.1] [--contact] [--out FILE.md]

REF is a bodiless point-mass cell (the paper rung), CELL a cell of the same planner and episodes
with the body. A REF success grazes when its path came within ``--radius-m`` of a surface (its
``min_clearance_m``, the scene's ESDF along the path: exact at the 0.1 m grid's nodes near the
primitives, trilinear between): the 0.1 m body on that path would have touched. Per pair: REF's
successes and how many graze; the cell's lost episodes (REF solved, the cell did not) and how many
of those REF solved by grazing; gained; the paired difference over all episodes and over the
episodes whose REF path does not graze, with its 95 % interval, episodes as units. CELL may list
the same cell under several noise draws, comma-separated: an episode is then lost (gained) if it
fails (is solved) in some draw, and the differences are draw-averaged per episode
(``draws.episode_deltas``).
``--contact`` reads grazing from MuJoCo's contacts instead: a REF success grazes when the
``radius`` rung beside it (``../radius/<planner>.csv``: the same point mass carrying the body's
0.1 m collision sphere, so the same commands and path until the sphere touches) collided.
The second is a decomposition of the first, not another target: a point mass that grazes might
have found a body-wide line through the same gap, and one kept off the surfaces is the lever's own
point-mass rung (``point+body...``).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from draws import episode_deltas, successes  # noqa: E402  (beside this script)
from pairs import emit  # noqa: E402  (results/fidelity/pairs.py, beside this script)

from sim.eval.fidelity import paired_files, read_rows  # noqa: E402
from sim.eval.stats import mean_interval  # noqa: E402

HEAD = ("| cell | vs | n | vs successes (grazing) | lost (grazing) | gained | Δ, all episodes [95 % CI] "
        "| Δ, episodes not grazing [95 % CI] (n) |\n|---|---|---|---|---|---|---|---|")


def _delta(d: np.ndarray) -> str:
    """The mean of per-episode differences ``d`` with its 95 % interval."""
    mean, half = mean_interval(d)
    return f"{mean:+.3f} [{mean - half:+.3f}, {mean + half:+.3f}]"


def _body_cell(ref: Path) -> dict[int, dict]:
    """The ``radius`` rung beside REF (module doc), by episode; it must hold REF's solved episodes."""
    body = ref.parent.parent / "radius" / ref.name
    paired_files(body, ref)
    rows = {int(r["episode"]): r for r in read_rows(body)}
    if missing := {e for e, ok in successes(ref).items() if ok} - rows.keys():
        raise ValueError(f"{body} lacks {len(missing)} of {ref}'s solved episodes")
    return rows


def grazing(ref: Path, radius_m: float, contact: bool) -> set[int]:
    """The episodes REF solved by grazing: its path within ``radius_m`` of a surface (the ESDF), or
    with ``contact`` those in which the sibling ``radius`` rung's sphere touched (module doc)."""
    rows = {int(r["episode"]): r for r in read_rows(ref)}
    solved = {e for e, r in rows.items() if r["outcome"] == "success"}
    if not contact:
        return {e for e in solved if float(rows[e]["min_clearance_m"]) < radius_m}
    return {e for e, r in _body_cell(ref).items() if e in solved and r["outcome"] == "collision"}


def same_path_line(ref: Path, radius_m: float) -> str:
    """How many of REF's untouched successes the ``radius`` rung flies to the same outcome and step
    count (the same path), and whether the ESDF's grazes lie within the contacts'."""
    rows, body = {int(r["episode"]): r for r in read_rows(ref)}, _body_cell(ref)
    touched = grazing(ref, radius_m, contact=True)
    free = [e for e, r in rows.items() if r["outcome"] == "success" and e not in touched]
    same = sum(body[e]["outcome"] == "success" and body[e]["steps"] == rows[e]["steps"] for e in free)
    esdf = grazing(ref, radius_m, contact=False)
    return (f"- {ref}: {same} of {len(free)} untouched successes the same outcome and steps on the radius "
            f"rung; ESDF grazes {len(esdf)}, {len(esdf - touched)} of them not touched")


def row(ref: Path, cells: list[Path], radius_m: float, contact: bool = False) -> str:
    """One reference's line of the table (module doc); ``cells``: one cell under its draws."""
    for cell in cells:
        paired_files(cell, ref)  # checks that both fly the same episodes
    base, draws = successes(ref), [successes(c) for c in cells]
    episodes = [e for e in base if all(e in c for c in draws)]
    grazed = grazing(ref, radius_m, contact) & set(episodes)
    lost = {e for e in episodes if base[e] and not all(c[e] for c in draws)}
    gained = sum(not base[e] and any(c[e] for c in draws) for e in episodes)
    every = episode_deltas({e: float(base[e]) for e in episodes}, draws)
    clear = episode_deltas({e: float(base[e]) for e in episodes if e not in grazed}, draws)
    name = f"{cells[0].parent.name}/{cells[0].stem}" + (f" ({len(cells)} draws)" if len(cells) > 1 else "")
    return (f"| {name} | {ref.parent.parent.name}/{ref.parent.name} | {len(episodes)} "
            f"| {sum(base[e] for e in episodes)} ({len(grazed)}) | {len(lost)} ({len(lost & grazed)}) "
            f"| {gained} | {_delta(every)} | {_delta(clear)} ({len(clear)}) |")


def table(pairs: list[tuple[Path, list[Path]]], radius_m: float, contact: bool = False) -> str:
    what = ("the radius rung's 0.1 m sphere touched on the reference's path (MuJoCo contact)" if contact
            else f"the reference's path within {radius_m:g} m of a surface (ESDF)")
    lines = [f"Grazing: {what}.\n", HEAD] + [row(ref, cell, radius_m, contact) for ref, cell in pairs]
    if contact:
        lines += ["", *dict.fromkeys(same_path_line(ref, radius_m) for ref, _ in pairs)]
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", type=Path, nargs="+", help="REF.csv CELL.csv pairs")
    ap.add_argument("--radius-m", type=float, default=0.1)
    ap.add_argument("--contact", action="store_true", help="grazing from the radius rung's contacts")
    ap.add_argument("--out", type=Path)
    args = ap.parse_args()
    if len(args.files) % 2:
        ap.error("give REF.csv CELL.csv pairs")
    pairs = [(ref, [Path(c) for c in str(cells).split(",")])
             for ref, cells in zip(args.files[::2], args.files[1::2], strict=True)]
    return emit(table(pairs, args.radius_m, args.contact), args.out)


if __name__ == "__main__":
    sys.exit(main())
