"""The privileged expert with the body: the point's geodesic field against the body's (inflated).

    python results/fidelity/sb120_inflated/compare.py   # -> compare.md beside it

Pairs, episode by episode (same start and goal, checked), the expert's `radius+body` cell flown
with the default geodesic field (results/fidelity/sb120/radius_plus_body/expert.csv) and with the
field's obstacles grown by the 0.1 m body (this folder, `--set world.field.inflation_m=0.1`), and
the same for the paper rung; paired difference, its 95 % interval and exact McNemar as
`python -m sim.fidelity` reports them (`sim.eval.fidelity.paired_files`).
"""

from __future__ import annotations

import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2]))

from sim.eval.fidelity import paired_files  # noqa: E402


def line(rung: str) -> str:
    p = paired_files(HERE / rung / "expert.csv", HERE.parents[0] / "sb120" / rung / "expert.csv")
    (rate_b, rate_p), (coll_b, coll_p) = p["rate"], p["collisions"]
    return (f"| {rung} | {p['n']} | {rate_p:.2f} ({coll_p} coll.) | {rate_b:.2f} ({coll_b} coll.) | "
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
