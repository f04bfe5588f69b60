"""Why CHOMP's plans fail on a world: per episode, the straight line's and CHOMP's last iterate's
smallest ESDF value against the required clearance, and whether the start and goal are connected
in the free space with that clearance (so a plan exists, which RRT* finds) at all.

    python results/mapbased/chomp_diagnosis.py sun3d results/mapbased/sun3d_random_chomp_pointmass.csv \
        --out results/mapbased/chomp_diagnosis_sun3d.md

Reads the episodes' starts and goals from an evaluation CSV; needs SCAN_DATA_DIR for a scan's first
load. CHOMP runs as ``planner.mapbased.plan_chomp`` does (``chomp_iterates``: the same updates).
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import numpy as np
from scipy import ndimage

from planner.mapbased import DEFAULT_MAP_PLAN, chomp_iterates, clearance_for, densify
from scenes.scene import load_scene


def _connected(esdf, start_m, goal_m, clearance_m) -> bool:
    """Whether start and goal cells share a 6-connected component of ESDF >= clearance."""
    labels, _ = ndimage.label(esdf.distance_m >= clearance_m)
    cell = lambda p: tuple(np.round((p - esdf.grid.origin_m) / esdf.grid.voxel_m).astype(int))  # noqa: E731
    a, b = labels[cell(start_m)], labels[cell(goal_m)]
    return bool(a and a == b)


def diagnose(world: str, rows: list[dict]) -> list[tuple]:
    esdf, cfg = load_scene(world).esdf, DEFAULT_MAP_PLAN
    out = []
    for r in rows:
        s = np.array([float(r[f"start_{k}"]) for k in "xyz"])
        g = np.array([float(r[f"goal_{k}"]) for k in "xyz"])
        clear = clearance_for(esdf, s, g, cfg)
        line = float(esdf(densify(np.stack([s, g]), cfg.check_step_m)).min())
        final, its = -np.inf, cfg.chomp_iterations if clear > 0 else 0  # no clearance: no iterate
        iterates = chomp_iterates(esdf, s, g, clear, cfg) if clear > 0 else ()  # as plan_chomp
        for k, path in enumerate(iterates):
            final = float(esdf(densify(path, cfg.check_step_m)).min())
            if final >= clear:  # plan_chomp's stop: this iterate is the plan
                its = k
                break
        out.append((r["episode"], clear, line, final, its, final >= clear, _connected(esdf, s, g, clear)))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world")
    ap.add_argument("csv", type=Path, help="an evaluation CSV of the world (its starts and goals)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    if not args.csv.is_file():
        print(f"error: no such CSV {args.csv}", file=sys.stderr)
        return 2
    rows = diagnose(args.world, list(csv.DictReader(args.csv.open())))
    lines = [f"# CHOMP on {args.world}: why plans fail ({len(rows)} episodes)", "",
             f"Command: `python results/mapbased/chomp_diagnosis.py {args.world} {args.csv} "
             f"--out {args.out}`", "",
             "| episode | clearance (m) | straight line min ESDF (m) | last iterate min ESDF (m) | updates "
             "| plan found | start-goal connected at the clearance |", "|---|---|---|---|---|---|---|"]
    yes = lambda b: "yes" if b else "no"  # noqa: E731
    lines += [f"| {e} | {c:.3f} | {ln:.3f} | {f:.3f} | {i} | {yes(ok)} | {yes(con)} |"
              for e, c, ln, f, i, ok, con in rows]
    found, conn = sum(r[5] for r in rows), sum(r[6] for r in rows)
    lines += ["", f"Plans found: {found} of {len(rows)}; start and goal connected at the clearance: "
              f"{conn} of {len(rows)}; median last-iterate clearance "
              f"{np.median([r[3] for r in rows]):.3f} m.", ""]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines[-2:]))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
