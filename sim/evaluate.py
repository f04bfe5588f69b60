"""``python -m sim.evaluate``: N episodes on the paper's protocols, in parallel, to a resumable CSV.

The library is ``sim.eval.runner``: one row per episode, appended as each finishes; a re-run skips
the episodes already there, and refuses a file of another config tree, naming the keys that differ.
An episode that fails for an expected reason (no start/goal pair, missing data, bad checkpoint)
stops the run with one line naming it; the rows written before stay.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from planner.checkpoint import CheckpointError
from sim.config import add_run_arguments, config_from_args
from sim.configtree import ConfigError
from sim.eval.flight import build_planner
from sim.eval.runner import EvaluationError, evaluate


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.evaluate", description=__doc__.splitlines()[0])
    add_run_arguments(ap, single=False)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, required=True, help="CSV file (appended, resumable)")
    args = ap.parse_args(argv)
    try:
        cfg = config_from_args(args)
        build_planner(cfg.planner)  # a bad checkpoint fails here, once, before any worker starts
        args.out.parent.mkdir(parents=True, exist_ok=True)
        summary = evaluate(cfg, args.runs, args.out, args.jobs)
    except (ConfigError, CheckpointError, EvaluationError, ValueError, KeyError, FileNotFoundError) as e:
        print(f"sim.evaluate: error: {str(e).strip().splitlines()[0]}", file=sys.stderr)
        return 2
    lo, hi = summary["success_ci95"]
    print(f"{cfg.planner.name}/{cfg.vehicle.dynamics} on {cfg.world.spec} ({cfg.world.protocol}): success "
          f"{summary['success_rate']:.3f} [{lo:.3f}, {hi:.3f}] over {summary['episodes']} episodes; "
          f"{summary['outcomes']}")
    print(json.dumps({"world": cfg.world.spec, "planner": cfg.planner.name, "dynamics": cfg.vehicle.dynamics,
                      "protocol": cfg.world.protocol, "seed": cfg.world.seed,
                      "config_hash": cfg.identity_hash(),
                      **summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
