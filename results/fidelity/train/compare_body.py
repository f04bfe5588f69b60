"""A body-aware fine-tune (`ffn_body`, `planner/weights/ffn_body.md`; `ffn_body64`, its GPU-scale
retrain, `ffn_body64.md`) against the shipped FFN (and `ffn_body64` against `ffn_body`) on the
same sphere_box:120 episodes, each pair of cells episode by episode (same start and goal
checked), with the paired difference, its 95 % interval and exact McNemar
(`sim.eval.fidelity.paired_files`).

    python results/fidelity/train/compare_body.py              # -> compare_body.md beside it
    python results/fidelity/train/compare_body.py ffn_body64   # -> compare_body64.md

The ffn_body (ffn_body64) cells: `python -m sim.fidelity --world sphere_box:120 --planners ffn_body --rungs
paper,point+body+net,full+body+predict+net --runs 100 --max-steps 1000 --jobs 2 --out
results/fidelity/sb120`; the FFN's are the committed cells of that folder.
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SB120 = HERE.parent / "sb120"
sys.path.insert(0, str(HERE.parents[2]))

from sim.eval.fidelity import paired_files  # noqa: E402

PAIRS = [  # (ffn_body's rung, the FFN's rung it is set against)
    ("paper", "paper"),
    ("point_plus_body_plus_net", "radius_plus_body"),
    ("point_plus_body_plus_net", "radius_plus_body_plus_net"),
    ("full_plus_body_plus_predict_plus_net", "full_plus_body_plus_predict"),
]


def line(planner: str, mine: str, other: str, theirs: str) -> str:
    p = paired_files(SB120 / mine / f"{planner}.csv", SB120 / theirs / f"{other}.csv")
    return (f"| {mine} | {other} | {theirs} | {p['n']} | {p['rate'][0]:.2f} | {p['rate'][1]:.2f} | {p['delta']:+.2f} "
            f"[{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} | {p['p']:.2g} |")


def main(planner: str = "ffn_body") -> None:
    out = [f"| {planner} rung | against | its rung | paired episodes | {planner} | against | Δ [95 % CI] | "
           "lost / gained | McNemar p |", "|---|---|---|---|---|---|---|---|---|"]
    out += [line(planner, m, "ffn", t) for m, t in PAIRS]
    if planner != "ffn_body":
        out += [line(planner, m, "ffn_body", m) for m in dict(PAIRS)]
    (HERE / f"compare_{planner.removeprefix('ffn_')}.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main(*sys.argv[1:2])
