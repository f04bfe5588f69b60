"""`ffn_body` (the body-aware fine-tune, `planner/weights/ffn_body.md`) against the shipped FFN on
the same sphere_box:120 episodes, each pair of cells episode by episode (same start and goal
checked), with the paired difference, its 95 % interval and exact McNemar
(`sim.eval.fidelity.paired_files`).

    python results/fidelity/train/compare_body.py   # -> compare_body.md beside it

The ffn_body cells: `python -m sim.fidelity --world sphere_box:120 --planners ffn_body --rungs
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


def line(mine: str, theirs: str) -> str:
    p = paired_files(SB120 / mine / "ffn_body.csv", SB120 / theirs / "ffn.csv")
    return (f"| {mine} | {theirs} | {p['n']} | {p['rate'][0]:.2f} | {p['rate'][1]:.2f} | {p['delta']:+.2f} "
            f"[{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} | {p['p']:.2g} |")


def main() -> None:
    out = ["| ffn_body rung | FFN rung | paired episodes | ffn_body | FFN | Δ [95 % CI] | lost / gained | "
           "McNemar p |", "|---|---|---|---|---|---|---|---|"]
    out += [line(m, t) for m, t in PAIRS]
    (HERE / "compare_body.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main()
