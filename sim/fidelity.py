"""``python -m sim.fidelity``: the fidelity ladder, rungs x planners on the same episodes (issue 14).

    python -m sim.fidelity --world sphere_box:120 --planners baseline,ffn,rnn --runs 100 \\
        --rungs dynamics --out results/fidelity/sb120

flies every (rung, planner) cell into ``<out>/<rung>/<planner>.csv`` (resumable; the rung's config
hash in every row), then prints the table of success, collisions, timeouts, path length, minimum
clearance and tracking error, each cell paired with its planner on the paper rung (exact
McNemar), and writes it to ``<out>/fidelity.md`` with the plot ``<out>/fidelity.png``: the table
keeps every row it already had, so flying a few rungs into a folder adds rows and drops none
(remove the file to start it afresh). The rungs are in ``sim.eval.rungs`` (``--list`` prints
them); ``--report-only`` tabulates what is there.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from planner.checkpoint import CheckpointError
from sim.configtree import ConfigError, parse_set
from sim.eval.fidelity import Study, cell_csv, merged_axes, plot, run_cells, summarise, table
from sim.eval.rungs import PAPER, RUNGS, select_rungs
from sim.eval.runner import EvaluationError


def _parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="python -m sim.fidelity", description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="sphere_box:120")
    ap.add_argument("--planners", default="baseline,ffn,rnn", help="comma-separated registry names")
    ap.add_argument("--rungs", default="all", help="all | dynamics | sensing | levers | scan | names")
    ap.add_argument("--runs", type=int, default=100, help="episodes per cell")
    ap.add_argument("--protocol", default="random")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--max-steps", type=int, default=2000)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="an override for every cell (see sim.run --help)")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, default=None, help="folder (default results/fidelity/<world>)")
    ap.add_argument("--report-only", action="store_true", help="tabulate the CSVs there, fly nothing")
    ap.add_argument("--against", default=PAPER.name,
                    help="the rung every cell is paired with (default paper); another writes "
                         "fidelity_vs_<rung>.md and no plot")
    ap.add_argument("--list", action="store_true", help="print the rungs and exit")
    return ap


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.list:
        for r in RUNGS.values():
            print(f"{r.name:22s} {r.ladder:9s} {r.text}")
        return 0
    planners = [p.strip() for p in args.planners.split(",") if p.strip()]
    out = args.out or Path("results/fidelity") / args.world.replace(":", "_")
    try:
        rungs = select_rungs(args.rungs)
        against = select_rungs(args.against)[0]
        if PAPER not in rungs:
            rungs = [PAPER] + rungs  # every cell pairs with the paper rung
        study = Study(args.world, args.protocol, args.seed, args.max_steps, tuple(parse_set(args.set)))
        if not args.report_only:
            run_cells(study, rungs, planners, args.runs, out, args.jobs)
    except (KeyError, ConfigError, CheckpointError, EvaluationError, ValueError, FileNotFoundError) as e:
        print(f"sim.fidelity: error: {str(e).strip(chr(39)).splitlines()[0]}", file=sys.stderr)
        return 2
    path = out / ("fidelity.md" if against is PAPER else
                  f"fidelity_vs_{cell_csv(out, against, '').parent.name}.md")
    all_rungs, all_planners = merged_axes(path, rungs, planners)  # the file keeps every row it had
    cells = summarise(out, all_rungs, all_planners, against)
    print(table(cells, rungs, planners, against))                 # this run's cells
    out.mkdir(parents=True, exist_ok=True)
    head = f"# Fidelity ladder on {args.world} ({args.protocol}, seed {args.seed})\n\n"
    path.write_text(head + table(cells, all_rungs, all_planners, against))
    if against is PAPER:
        plot(cells, all_rungs, all_planners, out / "fidelity.png", f"{args.world}: success by rung")
    return 0


if __name__ == "__main__":
    sys.exit(main())
