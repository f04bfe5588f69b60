"""The default planner by the rule fixed before the eleventh session's runs (issue 12).

    python results/transfer/choose_default.py PLANNER [PLANNER ...] [--ref ffn] > results/transfer/default.md

Rule: a candidate is eligible when it has flown every real scan (fr079, bundlefusion_apt0, sun3d;
the files of ``results/scans/eval.sh``) and on none loses to the shipped ``--ref`` planner, paired,
with McNemar p < 0.05; of the eligible ones the default is the one with the most successes pooled
over the development split (``results/transfer/dev``, rooms / corridors / traps, the episodes every
candidate flew). The frozen test split is reported beside it and never used to choose. Prints a
markdown table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from sim.eval.runner import read_rows  # noqa: E402
from sim.eval.stats import mcnemar_exact  # noqa: E402

KINDS = ("rooms", "corridors", "traps")
SCANS = {"fr079": "scans/eval2000b100_fr079_{p}_pointmass.csv",            # 2000 steps, 100 per metre
         "bundlefusion_apt0": "scans/eval_bundlefusion_apt0_{p}_pointmass.csv",
         "sun3d": "scans/eval_sun3d_{p}_pointmass.csv"}


def outcomes(path: Path) -> dict[int, bool]:
    """Episode index -> success, of one evaluation CSV ({} when there is none)."""
    return {int(r["episode"]): r["outcome"] == "success" for r in read_rows(path)} if path.is_file() else {}


def split_success(split: str, planners: list[str]) -> dict[str, tuple[int, int]]:
    """(successes, episodes) per planner over the episodes of ``split`` that every planner flew."""
    out = {p: [0, 0] for p in planners}
    for kind in KINDS:
        runs = {p: outcomes(ROOT / "results/transfer" / split / f"{kind}_{p}.csv") for p in planners}
        common = set.intersection(*(set(r) for r in runs.values()))
        for p in planners:
            out[p][0] += sum(runs[p][i] for i in common)
            out[p][1] += len(common)
    return {p: (s, n) for p, (s, n) in out.items()}


def against(planner: str, ref: str, world: str) -> tuple[int, int, int, int] | None:
    """(successes, episodes, only planner, only ref) on the episodes both flew, or None."""
    a, b = (outcomes(ROOT / "results" / SCANS[world].format(p=p)) for p in (planner, ref))
    common = sorted(set(a) & set(b))
    if not common:
        return None
    return (sum(a[i] for i in common), len(common), sum(a[i] and not b[i] for i in common),
            sum(b[i] and not a[i] for i in common))


def _count(sn: tuple[int, int]) -> str:
    return f"{sn[0]}/{sn[1]}" if sn[1] else "not flown"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("planners", nargs="+")
    ap.add_argument("--ref", default="ffn")
    a = ap.parse_args()
    dev, test = split_success("dev", a.planners), split_success("test", a.planners)
    head = "| planner | dev split (pooled) | test split (pooled) | " + \
        " | ".join(f"{w} vs {a.ref}: success, +/−, p" for w in SCANS) + " | eligible |"
    lines, eligible = [head, "|" + "---|" * (4 + len(SCANS))], []
    for p in a.planners:
        cells, ok = [], True
        for w in SCANS:
            r = against(p, a.ref, w)
            if r is None:                  # every real scan must be flown to be eligible
                cells.append("not flown")
                ok = False
                continue
            s, n, b, c = r
            pv = mcnemar_exact(b, c)
            ok &= not (c > b and pv < 0.05)
            cells.append(f"{s}/{n}, +{b}/−{c}, p {pv:.2g}")
        if ok:
            eligible.append(p)
        lines.append(f"| {p} | {_count(dev[p])} | {_count(test[p])} | " + " | ".join(cells)
                     + f" | {'yes' if ok else 'no'} |")
    best = max(eligible, key=lambda p: dev[p][0], default=None)
    lines.append(f"\nDefault by the rule: **{best}** (eligible: {', '.join(eligible) or 'none'}).")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
