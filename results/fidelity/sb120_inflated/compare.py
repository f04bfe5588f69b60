"""The privileged expert with the body: the point's geodesic field against the body's (inflated).

    python results/fidelity/sb120_inflated/compare.py   # -> compare.md beside it

Pairs, episode by episode (same start and goal, checked), the expert's `radius+body` cell flown
with the default geodesic field (results/fidelity/sb120/radius_plus_body/expert.csv) and with the
field's obstacles grown by the 0.1 m body (this folder, `--set world.field.inflation_m=0.1`), and
the same for the paper rung; paired difference, its 95 % interval and exact McNemar as
`python -m sim.fidelity` reports them (`sim.eval.fidelity.paired_delta`).
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from sim.eval.fidelity import paired_delta  # noqa: E402

KEYS = ("start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z")


def rows(path: Path) -> dict[int, dict]:
    with path.open() as f:
        return {int(r["episode"]): r for r in csv.DictReader(f)}


def line(rung: str) -> str:
    point, body = rows(HERE.parents[0] / "sb120" / rung / "expert.csv"), rows(HERE / rung / "expert.csv")
    common = sorted(set(point) & set(body))
    if any(abs(float(point[i][k]) - float(body[i][k])) > 1e-9 for i in common for k in KEYS):
        raise SystemExit(f"{rung}: the two cells fly different episodes")
    p = paired_delta({i: body[i] for i in common}, {i: point[i] for i in common})
    rate = [sum(r[i]["outcome"] == "success" for i in common) / len(common) for r in (point, body)]
    coll = [sum(r[i]["outcome"] == "collision" for i in common) for r in (point, body)]
    return (f"| {rung} | {len(common)} | {rate[0]:.2f} ({coll[0]} coll.) | {rate[1]:.2f} ({coll[1]} coll.) | "
            f"{p['delta']:+.3f} [{p['ci95'][0]:+.3f}, {p['ci95'][1]:+.3f}] | {p['lost']} / {p['gained']} | "
            f"{p['p']:.2g} |")


def main() -> None:
    out = ["| rung | paired episodes | expert, point's field | expert, body's field (inflated 0.1 m) | "
           "Δ [95 % CI] | lost / gained | McNemar p |", "|---|---|---|---|---|---|---|"]
    out += [line(r) for r in ("paper", "radius_plus_body")]
    (HERE / "compare.md").write_text("\n".join(out) + "\n")
    print("\n".join(out))


if __name__ == "__main__":
    main()
