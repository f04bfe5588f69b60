"""``python -m sim.run``: one closed-loop episode, a human line, a JSON line and an MCAP log.

Example: ``python -m sim.run --world sun3d`` picks a valid start/goal (random protocol, seed 0), the
best available planner and the point mass, and writes ``runs/<world>-<planner>-<dynamics>-s0.mcap``.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from planner.registry import best_available_planner, make_planner, planner_identity
from scenes.registry import WorldSpecError
from scenes.sampling import SamplingError
from scenes.scans.pipeline import ScanDataError
from sim.config import RunConfig, add_run_arguments, config_from_args
from sim.episodes import Episode, make_episode
from sim.logs.writer import EpisodeLogger, run_metadata
from sim.loop import EpisodeResult, run_episode
from sim.sensing.rays import RaySensor
from sim.vehicles import make_vehicle

RUNS_DIR = Path("runs")


def noise_rng(cfg: RunConfig) -> np.random.Generator:
    """The sensor-noise stream of an episode, independent of the start/goal stream."""
    return np.random.default_rng([cfg.seed, cfg.episode, 1])


def resolve_planner(cfg: RunConfig) -> RunConfig:
    return cfg if cfg.planner != "auto" else replace(cfg, planner=best_available_planner())


def fly(cfg: RunConfig, episode: Episode, log_path: Path | None = None, force: bool = False) -> EpisodeResult:
    """Run ``episode`` under ``cfg`` (planner already resolved), optionally logging to ``log_path``."""
    planner = make_planner(cfg.planner)
    vehicle = make_vehicle(cfg.dynamics, episode.scene)
    sensor = RaySensor(vehicle.model, cfg.sensor, exclude_body=vehicle.body_id)
    kwargs = dict(cfg=cfg.loop, rng=noise_rng(cfg), geodesic=episode.geodesic)
    if log_path is None:
        return run_episode(episode.scene, planner, vehicle, sensor, episode.start_m, episode.goal_m, **kwargs)
    meta = run_metadata(cfg.resolved(), cfg.seed, cfg.world, episode.scene.world.content_hash())
    meta["weights"] = planner_identity(cfg.planner)  # SHA-256 prefix of the planner's weights ("" if none)
    with EpisodeLogger(log_path, meta, force=force) as logger:
        logger.log_world(episode.scene.world)
        logger.log_start_goal(episode.start_m, episode.goal_m)
        return run_episode(episode.scene, planner, vehicle, sensor, episode.start_m, episode.goal_m,
                           logger=logger, **kwargs)


def result_record(cfg: RunConfig, episode: Episode, result: EpisodeResult) -> dict:
    """The JSON line of a run (also the columns of an evaluation CSV)."""
    return {"world": episode.scene.spec.name, "planner": cfg.planner,
            "weights": planner_identity(cfg.planner), "dynamics": cfg.dynamics,
            "protocol": cfg.protocol, "seed": cfg.seed, "noise_std": cfg.sensor.noise_std,
            "n_rays": cfg.sensor.n_rays, "max_steps": cfg.loop.max_steps, "episode": episode.index,
            "start": [round(float(v), 4) for v in episode.start_m],
            "goal": [round(float(v), 4) for v in episode.goal_m],
            "outcome": result.outcome.value, "steps": result.steps,
            "sim_time_s": round(result.sim_time_s, 4), "path_length_m": round(result.path_length_m, 4),
            "min_clearance_m": round(result.min_clearance_m, 4),
            "query_ms_mean": round(result.query_ms_mean, 4), "query_ms_p95": round(result.query_ms_p95, 4),
            "query_ms_max": round(result.query_ms_max, 4)}


def default_log_path(cfg: RunConfig, world_name: str) -> Path:
    """``runs/<world>-<planner>-<dynamics>-s<seed>[-e<episode>].mcap``, never an existing file."""
    stem = f"{world_name.replace(':', '_').replace('/', '_')[-40:]}-{cfg.planner}-{cfg.dynamics}-s{cfg.seed}"
    stem += f"-e{cfg.episode}" if cfg.episode else ""
    path, k = RUNS_DIR / f"{stem}.mcap", 1
    while path.exists():
        path, k = RUNS_DIR / f"{stem}-{k}.mcap", k + 1
    return path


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
        cfg = resolve_planner(config_from_args(args))
        if args.log is not None and args.log.exists() and not args.force:
            raise FileExistsError(f"{args.log} exists; pass --force to overwrite it")
        episode = make_episode(cfg.world, cfg.protocol, cfg.seed, cfg.episode, cfg.data_dir,
                               cfg.start_m, cfg.goal_m, progress=True)
        log_path = None if args.no_log else (args.log or default_log_path(cfg, episode.scene.spec.name))
        if log_path is not None:
            log_path.parent.mkdir(parents=True, exist_ok=True)
        result = fly(cfg, episode, log_path, force=args.force)
    except (WorldSpecError, ScanDataError, SamplingError, FileExistsError, KeyError, ValueError) as e:
        print(f"sim.run: error: {e}", file=sys.stderr)
        return 2
    rec = result_record(cfg, episode, result)
    print(f"{rec['outcome'].upper()}: {cfg.planner}/{cfg.dynamics} in {rec['world']} after "
          f"{rec['steps']} steps ({rec['sim_time_s']:.2f} s sim), path {rec['path_length_m']:.2f} m, "
          f"min clearance {rec['min_clearance_m']:.2f} m, query {rec['query_ms_mean']:.3f} ms mean / "
          f"{rec['query_ms_p95']:.3f} ms p95" + (f"; log {log_path}" if log_path else ""))
    print(json.dumps(rec | {"log": str(log_path) if log_path else None}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
