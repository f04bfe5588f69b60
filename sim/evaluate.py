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
from scenes.registry import parse_world_spec
from sim.config import add_run_arguments, config_from_args
from sim.configtree import ConfigError
from sim.eval.batch_torch import RMP_BACKENDS, check_torch_plan
from sim.eval.flight import build_planner
from sim.eval.runner import EvaluationError, evaluate
from sim.sensing.backends import RAY_BACKENDS, TORCH_DEVICES


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.evaluate", description=__doc__.splitlines()[0])
    add_run_arguments(ap, single=False)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, required=True, help="CSV file (appended, resumable)")
    # ---- backends (issue 13): sim.eval.batch (lockstep batches), sim.eval.cluster (Ray)
    ap.add_argument("--backend", choices=("loop", "batch"), default="loop",
                    help="loop: one episode per process (sim.loop); batch: --batch-size episodes in "
                         "lockstep per process (sim.eval.batch; point mass, RMP planners)")
    ap.add_argument("--batch-size", type=int, default=8, help="episodes per batch (--backend batch)")
    ap.add_argument("--ray-backend", choices=RAY_BACKENDS, default="cpu",
                    help="ray backend of --backend batch: cpu (mj_multiRay) or warp (MuJoCo Warp, BVH)")
    ap.add_argument("--device", choices=tuple(TORCH_DEVICES), default="cpu",
                    help="where --backend batch casts warp rays and runs the networks")
    ap.add_argument("--rmp", choices=RMP_BACKENDS, default="numpy",
                    help="the batch loop's plan: numpy (exact against sim.loop on the CPU) or torch "
                         "on --device (sim.eval.batch_torch; baseline and top-k networks)")
    ap.add_argument("--ray", nargs="?", const="", default=None, metavar="ADDRESS",
                    help="spread the episodes over a Ray cluster: auto, ray://HOST:10001, local; "
                         "no value = Ray's discovery (RAY_ADDRESS, else a local cluster)")
    # ---- end of backends
    args = ap.parse_args(argv)
    try:
        cfg = config_from_args(args)
        parse_world_spec(cfg.world.spec)  # an unknown world fails here, before the CSV is opened
        planner = build_planner(cfg.planner)  # a bad checkpoint fails here, once, before any worker starts
        if args.backend == "batch":  # backends (issue 13): what the batch loop cannot fly fails here
            from sim.eval.batch import check_supported

            check_supported(cfg, planner)
            if args.rmp == "torch":
                check_torch_plan(planner)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        if args.backend != "batch" and (args.ray_backend, args.device, args.rmp) != ("cpu", "cpu", "numpy"):
            raise ValueError("--ray-backend, --device and --rmp choose the batch loop's backends; "
                             "add --backend batch")
        if args.batch_size < 1:
            raise ValueError(f"--batch-size must be >= 1, got {args.batch_size}")
        summary = evaluate(cfg, args.runs, args.out, args.jobs, backend=args.backend,
                           batch_size=args.batch_size, ray_address=args.ray, rays=args.ray_backend,
                           device=args.device, rmp=args.rmp)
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
