"""A body-aware fine-tune (`ffn_body`, `planner/weights/ffn_body.md`; `ffn_body64`, its GPU-scale
retrain, `ffn_body64.md`; `ffn_body64_hold`, it under the default's decoding) against the shipped
FFN (`ffn_body64` also against `ffn_body`; `ffn_body64_hold` against `ffn_hold`, the FFN under the
same decoding, and the default `ffn_ens_hold`) on the same sphere_box:120 episodes, each pair of
cells episode by episode (same start and goal checked), with the paired difference, its 95 %
interval and exact McNemar (`sim.eval.fidelity.paired_files`).

    python results/fidelity/train/compare_body.py              # -> compare_body.md beside it
    python results/fidelity/train/compare_body.py ffn_body64   # -> compare_body64.md
    python results/fidelity/train/compare_body.py ffn_body64_hold   # -> compare_body64_hold.md
    python results/fidelity/train/compare_body.py ffn_bodydag_hold  # -> compare_bodydag_hold.md

The ffn_body (ffn_body64) cells: `python -m sim.fidelity --world sphere_box:120 --planners ffn_body --rungs
paper,point+body+net,full+body+predict+net --runs 100 --max-steps 1000 --jobs 2 --out
results/fidelity/sb120`; the FFN's are the committed cells of that folder. ffn_body64_hold's
(nineteenth session): the same with `--planners ffn_body64_hold --runs 200 --jobs 1`, and
`ffn_hold`'s with `--planners ffn_hold --rungs paper,point+body,full+body+predict --runs 100`.
ffn_bodydag_hold's (twentieth/twenty-first session, DAgger on the quadrotor rungs): the same as
ffn_body64_hold's, by `run_dagger_body.sh` with EVAL=1 (its header gives the command).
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
FULL_NET = "full_plus_body_plus_predict_plus_net"
HOLD_PAIRS = [  # (a +net rung, the rung of a planner whose network reads the raw rays)
    ("paper", "paper"),
    ("point_plus_body_plus_net", "point_plus_body"),
    ("full_plus_body_plus_predict_plus_net", "full_plus_body_plus_predict"),
]
AGAINST = {  # planner -> (the planners it is set against, with their rung pairs)
    "ffn_body": [("ffn", PAIRS)],
    "ffn_body64": [("ffn", PAIRS), ("ffn_body", [(m, m) for m in dict(PAIRS)])],
    "ffn_body64_hold": [("ffn_hold", HOLD_PAIRS), ("ffn_ens_hold", HOLD_PAIRS),   # and against itself:
                        ("ffn_body64_hold", [(FULL_NET, "paper"), (FULL_NET, "point_plus_body_plus_net")])],
    "ffn_bodydag_hold": [("ffn_body64_hold", [(m, m) for m in dict(HOLD_PAIRS)]),   # the round's gain
                         ("ffn_bodydag_hold", [(FULL_NET, "paper"), (FULL_NET, "point_plus_body_plus_net")])],
}


def line(planner: str, mine: str, other: str, theirs: str) -> str:
    p = paired_files(SB120 / mine / f"{planner}.csv", SB120 / theirs / f"{other}.csv")
    return (f"| {mine} | {other} | {theirs} | {p['n']} | {p['rate'][0]:.2f} | {p['rate'][1]:.2f} "
            f"| {p['delta']:+.2f} [{p['ci95'][0]:+.2f}, {p['ci95'][1]:+.2f}] | {p['lost']} / {p['gained']} "
            f"| {p['p']:.2g} |")


def main(planner: str = "ffn_body") -> None:
    out = [f"| {planner} rung | against | its rung | paired episodes | {planner} | against | Δ [95 % CI] | "
           "lost / gained | McNemar p |", "|---|---|---|---|---|---|---|---|---|"]
    out += [line(planner, m, other, t) for other, pairs in AGAINST[planner] for m, t in pairs]
    (HERE / f"compare_{planner.removeprefix('ffn_')}.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main(*sys.argv[1:2])
