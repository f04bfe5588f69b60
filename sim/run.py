"""``python -m sim.run``: one closed-loop episode, a human line, a JSON line and an MCAP log.

Example: ``python -m sim.run --world sun3d`` picks a valid start/goal (random protocol, seed 0), the
best available planner and the point mass, and writes ``runs/<world>-<planner>-<dynamics>-s0.mcap``.
Any config leaf can be set (``--set planner.obstacle.eta_rep=100``, ``--config FILE.toml``); the
whole resolved tree goes to the log's metadata and its hash to the JSON line.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.checkpoint import CheckpointError
from scenes.registry import WorldSpecError
from scenes.sampling import SamplingError
from scenes.scans.pipeline import ScanDataError
from sim.config import RunConfig, add_run_arguments, config_from_args
from sim.configtree import ConfigError
from sim.eval.flight import build_planner, episode_of, fly, result_record

RUNS_DIR = Path("runs")
EXPECTED = (WorldSpecError, ScanDataError, SamplingError, CheckpointError, ConfigError, FileExistsError,
            FileNotFoundError, KeyError, ValueError)


def default_log_path(cfg: RunConfig, world_name: str) -> Path:
    """``runs/<world>-<planner>-<dynamics>-s<seed>[-e<episode>].mcap``, never an existing file."""
    stem = (f"{world_name.replace(':', '_').replace('/', '_')[-40:]}-{cfg.planner.name}-"
            f"{cfg.vehicle.dynamics}-s{cfg.world.seed}")
    stem += f"-e{cfg.episode}" if cfg.episode else ""
    path, k = RUNS_DIR / f"{stem}.mcap", 1
    while path.exists():
        path, k = RUNS_DIR / f"{stem}-{k}.mcap", k + 1
    return path


def _human_line(cfg: RunConfig, rec: dict, log_path: Path | None) -> str:
    return (f"{rec['outcome'].upper()}: {cfg.planner.name}/{cfg.vehicle.dynamics} in {rec['world']} after "
            f"{rec['steps']} steps ({rec['sim_time_s']:.2f} s sim), path {rec['path_length_m']:.2f} m, "
            f"min clearance {rec['min_clearance_m']:.2f} m, query {rec['query_ms_mean']:.3f} ms mean / "
            f"{rec['query_ms_p95']:.3f} ms p95" + (f"; log {log_path}" if log_path else ""))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.run", description=__doc__.splitlines()[0])
    add_run_arguments(ap, single=True)
    ap.add_argument("--log", type=Path, default=None, help="MCAP log path (default under runs/)")
    ap.add_argument("--no-log", action="store_true", help="do not write a log")
    ap.add_argument("--force", action="store_true", help="overwrite an existing --log file")
    args = ap.parse_args(argv)
    if (args.start is None) != (args.goal is None):
        ap.error("--start and --goal go together")
    try:
        cfg = config_from_args(args)
        if args.log is not None and args.log.exists() and not args.force:
            raise FileExistsError(f"{args.log} exists; pass --force to overwrite it")
        planner = build_planner(cfg.planner)  # a bad checkpoint fails before the world is built
        episode = episode_of(cfg, progress=True)
        log_path = None if args.no_log else (args.log or default_log_path(cfg, episode.scene.spec.name))
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
        result = fly(cfg, episode, log_path, force=args.force, planner=planner)
    except EXPECTED as e:
        print(f"sim.run: error: {str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__}",
              file=sys.stderr)
        return 2
    rec = result_record(cfg, episode, result)
    print(_human_line(cfg, rec, log_path))
    print(json.dumps(rec | {"log": str(log_path) if log_path else None}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
