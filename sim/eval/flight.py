"""One run of a resolved ``RunConfig``: its episode, planner, vehicle and sensor, flown and recorded.

This is the library behind ``sim.run`` (one episode) and ``sim.evaluate`` (many): the config tree
becomes the parts of the closed loop (world -> scene -> sensor -> planner -> vehicle -> log), and
the result becomes a record that carries the config's hash.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from planner.base import Planner
from planner.registry import make_planner
from sim.config import PlannerConfig, RunConfig
from sim.episodes import Episode, make_episode
from sim.logs.writer import EpisodeLogger, run_metadata
from sim.loop import EpisodeResult, run_episode
from sim.sensing.rays import RaySensor
from sim.vehicles import Vehicle, make_vehicle


def noise_rng(cfg: RunConfig) -> np.random.Generator:
    """The episode's noise stream (the sensor's draws; state noise and wind from its children),
    independent of the start/goal stream; ``world.noise_draw`` > 0 draws it anew."""
    draw = [cfg.world.noise_draw] if cfg.world.noise_draw else []
    return np.random.default_rng([cfg.world.seed, cfg.episode, 1, *draw])


def episode_of(cfg: RunConfig, progress: bool = False) -> Episode:
    """Episode ``cfg.episode`` of the config's world and protocol (or its explicit start/goal)."""
    w = cfg.world
    return make_episode(w.spec, w.protocol, w.seed, cfg.episode, cfg.data_dir, cfg.start_m, cfg.goal_m,
                        progress=progress, field_cfg=w.field, sampling=w.sampling)


def build_planner(p: PlannerConfig) -> Planner:
    """The planner of a resolved planner config: its sections as factory arguments, its weights."""
    kwargs = p.sections() | ({"checkpoint": p.weights} if p.weights else {})
    return make_planner(p.name, **kwargs)


def fly(cfg: RunConfig, episode: Episode, log_path: Path | None = None, force: bool = False,
        planner: Planner | None = None, vehicle: Vehicle | None = None) -> EpisodeResult:
    """Run ``episode`` under the resolved ``cfg``, optionally logging to ``log_path`` (MCAP).

    ``planner``/``vehicle``: built from ``cfg`` unless given (a caller that reads the vehicle
    afterwards, e.g. its first contact, passes its own, made for ``episode.scene``)."""
    planner = planner or build_planner(cfg.planner)
    vehicle = vehicle or make_vehicle(cfg.vehicle.dynamics, episode.scene, cfg.vehicle.params)
    sensor = RaySensor(vehicle.model, cfg.sensor, exclude_body=vehicle.body_id)
    kwargs = dict(cfg=cfg.loop, rng=noise_rng(cfg), geodesic=episode.geodesic)
    if log_path is None:
        return run_episode(episode.scene, planner, vehicle, sensor, episode.start_m, episode.goal_m, **kwargs)
    meta = run_metadata(cfg.resolved(), cfg.world.seed, cfg.world.spec, episode.scene.world.content_hash())
    meta |= {"config_hash": cfg.identity_hash(), "weights": cfg.planner.weights_sha256}
    with EpisodeLogger(log_path, meta, force=force) as logger:
        logger.log_world(episode.scene.world)
        logger.log_start_goal(episode.start_m, episode.goal_m)
        return run_episode(episode.scene, planner, vehicle, sensor, episode.start_m, episode.goal_m,
                           logger=logger, **kwargs)


def _r(v: float) -> float:
    return round(float(v), 4)


def result_record(cfg: RunConfig, episode: Episode, result: EpisodeResult) -> dict:
    """The JSON line of a run (also the columns of an evaluation CSV); ``config_hash`` names the tree."""
    return {"world": episode.scene.spec.name, "planner": cfg.planner.name,
            "weights": cfg.planner.weights_sha256, "dynamics": cfg.vehicle.dynamics,
            "protocol": cfg.world.protocol, "seed": cfg.world.seed, "noise_std": cfg.sensor.noise_std,
            "n_rays": cfg.sensor.n_rays, "max_steps": cfg.loop.max_steps, "config_hash": cfg.identity_hash(),
            "episode": episode.index, "start": [_r(v) for v in episode.start_m],
            "goal": [_r(v) for v in episode.goal_m], "outcome": result.outcome.value, "steps": result.steps,
            "sim_time_s": _r(result.sim_time_s), "path_length_m": _r(result.path_length_m),
            "min_clearance_m": _r(result.min_clearance_m), "query_ms_mean": _r(result.query_ms_mean),
            "query_ms_p95": _r(result.query_ms_p95), "query_ms_max": _r(result.query_ms_max),
            "tracking_rms_m": _r(result.tracking_rms_m)}
