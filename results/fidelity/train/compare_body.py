"""`ffn_body` (the body-aware fine-tune, `planner/weights/ffn_body.md`) against the shipped FFN on
the same sphere_box:120 episodes, each pair of cells episode by episode (same start and goal
checked), with the paired difference, its 95 % interval and exact McNemar
(`sim.eval.fidelity.paired_delta`).

    python results/fidelity/train/compare_body.py   # -> compare_body.md beside it

The ffn_body cells: `python -m sim.fidelity --world sphere_box:120 --planners ffn_body --rungs
paper,point+body+net,full+body+predict+net --runs 100 --max-steps 1000 --jobs 2 --out
results/fidelity/sb120`; the FFN's are the committed cells of that folder.
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SB120 = HERE.parent / "sb120"
sys.path.insert(0, str(HERE.parents[2]))

from sim.eval.fidelity import paired_delta  # noqa: E402

KEYS = ("start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z")
PAIRS = [  # (ffn_body's rung, the FFN's rung it is set against)
    ("paper", "paper"),
    ("point_plus_body_plus_net", "radius_plus_body"),
    ("point_plus_body_plus_net", "radius_plus_body_plus_net"),
    ("full_plus_body_plus_predict_plus_net", "full_plus_body_plus_predict"),
]


def rows(path: Path) -> dict[int, dict]:
    with path.open() as f:
        return {int(r["episode"]): r for r in csv.DictReader(f)}


def line(mine: str, theirs: str) -> str:
    a, b = rows(SB120 / mine / "ffn_body.csv"), rows(SB120 / theirs / "ffn.csv")
    common = sorted(set(a) & set(b))
    if any(abs(float(a[i][k]) - float(b[i][k])) > 1e-9 for i in common for k in KEYS):
        raise SystemExit(f"{mine} / {theirs}: the cells fly different episodes")
    p = paired_delta({i: a[i] for i in common}, {i: b[i] for i in common})
    rate = [sum(r[i]["outcome"] == "success" for i in common) / len(common) for r in (a, b)]
    return (f"| {mine} | {theirs} | {len(common)} | {rate[0]:.2f} | {rate[1]:.2f} | {p['delta']:+.2f} "
            f"[{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} | {p['p']:.2g} |")


def main() -> None:
    out = ["| ffn_body rung | FFN rung | paired episodes | ffn_body | FFN | Δ [95 % CI] | lost / gained | "
           "McNemar p |", "|---|---|---|---|---|---|---|---|"]
    out += [line(m, t) for m, t in PAIRS]
    (HERE / "compare_body.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main()
