"""Closed-loop rollouts labelled by the geodesic field (DAgger data), and their chunking.

A rollout flies the point mass (the paper's setting) with an RMP planner whose goal direction
comes from a ``DirectionSource`` (the current network), records the observation at every step,
and labels each visited state with the privileged geodesic direction at that position.
``rollout_rung`` flies a registry planner on a fidelity rung instead (``sim.eval.rungs``: the
quadrotor, its estimated state, latency, wind; issue 14's "DAgger on the quadrotor rungs"),
records exactly what its network was handed, and labels the body's true positions.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from planner.base import Observation, PlanStep
from planner.reactive import RmpPlanner
from scenes.fields import FieldConfig, compute_geodesic
from scenes.sampling import SamplingConfig, SamplingError, episode_rng, sample_random_episode
from scenes.scene import load_scene
from sim.episodes import Episode
from sim.eval.fidelity import Study, cell_config
from sim.eval.flight import build_planner, fly
from sim.eval.rungs import RUNGS
from sim.loop import EpisodeConfig, run_episode
from sim.sensing.rays import RaySensor, SensorConfig
from sim.vehicles import make_vehicle


@dataclass(frozen=True)
class RolloutConfig:
    min_separation_m: float = 7.0   # paper (DAgger): start and goal at least 7 m apart
    esdf_margin_m: float = 0.5      # paper (DAgger): 0.5 m margin
    max_steps: int = 1000           # rmp_dl episode length
    chunk_len: int = 128            # paper: sequences bucketed into chunks of 128 steps
    sensor: SensorConfig = SensorConfig()


class RecordingPlanner:
    """Wraps a planner and keeps every observation it was asked to act on."""

    def __init__(self, planner: RmpPlanner):
        self.planner, self.name, self.observations = planner, planner.name, []

    def reset(self, scene, goal_m, geodesic=None) -> None:
        self.observations.clear()
        self.planner.reset(scene, goal_m, geodesic=geodesic)

    def step(self, obs: Observation) -> PlanStep:
        self.observations.append(obs)
        return self.planner.step(obs)


class RecordingDirection:
    """Wraps a planner's ``DirectionSource`` and keeps the input of every query: the ranges (n,) m
    it was handed (the swept ones where the planner's body is ``for_network``) and x_g - x (3,) m
    from the planner's (estimated) position."""

    def __init__(self, source):
        self.source, self.rays_m, self.rel_goal_m = source, [], []
        self.needs_geodesic = source.needs_geodesic

    def reset(self, scene=None, goal_m=None, geodesic=None) -> None:
        self.rays_m.clear()
        self.rel_goal_m.clear()
        self.source.reset(scene, goal_m, geodesic)

    def direction(self, obs: Observation, goal_m: np.ndarray):
        self.rays_m.append(np.asarray(obs.ray_distance_m, np.float32).copy())
        self.rel_goal_m.append(np.asarray(goal_m, float) - obs.position_m)
        return self.source.direction(obs, goal_m)

    def memory_bytes(self) -> int:
        return self.source.memory_bytes()


def sample_rollout_episode(world: str, seed: int, cfg: RolloutConfig):
    """(scene, start (3,), goal (3,), point geodesic field) by the paper's DAgger rules; None if no
    start/goal pair meets them."""
    scene = load_scene(world)
    sampling = SamplingConfig(min_separation_m=cfg.min_separation_m, esdf_margin_m=cfg.esdf_margin_m,
                              require_no_los=False)
    try:
        return (scene, *sample_random_episode(scene.esdf, scene.geodesic, episode_rng(seed, 0), sampling))
    except SamplingError:
        return None


def labelled(rays_m, rel_goal_m, position_m, geo, outcome: str, world: str) -> dict:
    """The rollout record: inputs as given, the geodesic direction of ``geo`` at ``position_m``."""
    pos = np.asarray(position_m, float)
    label = geo.direction_at(pos)
    valid = np.isfinite(geo.distance(pos)) & (np.linalg.norm(label, axis=1) > 0.5)
    return {"rays_m": np.asarray(rays_m, np.float16), "rel_goal_m": np.asarray(rel_goal_m, np.float32),
            "label_dir": label.astype(np.float32), "position_m": pos.astype(np.float32),
            "valid": valid, "outcome": outcome, "world": world}


def rollout_rung(world: str, seed: int, planner: str, rung: str, label_inflation_m: float = 0.0,
                 cfg: RolloutConfig = RolloutConfig()) -> dict | None:
    """One flight of registry ``planner`` on fidelity ``rung`` in ``world`` (start/goal as
    ``rollout_world``), as ``rollout_world``'s record: ``rays_m`` and ``rel_goal_m`` what the
    network was handed at each query, ``position_m`` the body's true position then, ``label_dir``
    the geodesic direction there with the obstacles grown by ``label_inflation_m`` (the body's
    configuration space). The rung's sensor noise and disturbances draw from ``seed``."""
    drawn = sample_rollout_episode(world, seed, cfg)
    if drawn is None:
        return None
    scene, start, goal, geo = drawn
    run = dataclasses.replace(cell_config(Study(world, max_steps=cfg.max_steps), RUNGS[rung], planner),
                              episode=seed)
    built = build_planner(run.planner)
    recorder = RecordingDirection(built.direction_source)
    built.direction_source = recorder
    result = fly(run, Episode(scene, seed, start, goal, geo), planner=built)
    n = len(recorder.rays_m)
    field = compute_geodesic(scene.esdf, goal, FieldConfig(inflation_m=label_inflation_m)) \
        if label_inflation_m > 0 else geo
    return labelled(recorder.rays_m, recorder.rel_goal_m, result.positions_m[:n], field,
                    result.outcome.value, world)


def rollout_world(world: str, seed: int, direction_source,
                  cfg: RolloutConfig = RolloutConfig()) -> dict | None:
    """One labelled rollout in ``world``; None if no start/goal pair meets the protocol.

    Returns ``rays_m`` (T, n) float16, ``rel_goal_m`` (T, 3), ``label_dir`` (T, 3) unit,
    ``position_m`` (T, 3) world frame, ``valid`` (T,) bool (label defined), ``outcome`` and ``world``.
    """
    drawn = sample_rollout_episode(world, seed, cfg)
    if drawn is None:
        return None
    scene, start, goal, geo = drawn
    planner = RecordingPlanner(RmpPlanner("rollout", direction_source))
    vehicle = make_vehicle("pointmass", scene)
    sensor = RaySensor(vehicle.model, cfg.sensor, exclude_body=vehicle.body_id)
    result = run_episode(scene, planner, vehicle, sensor, start, goal, EpisodeConfig(max_steps=cfg.max_steps),
                         geodesic=geo)
    pos = np.array([o.position_m for o in planner.observations])
    return labelled([o.ray_distance_m for o in planner.observations], goal - pos, pos, geo,
                    result.outcome.value, world)


def chunk_rollouts(rollouts: list[dict], chunk_len: int) -> dict[str, np.ndarray]:
    """Split rollouts into (N, chunk_len, ...) chunks; the tail of each is padded with ``mask`` False."""
    keys = ("rays_m", "rel_goal_m", "label_dir")
    parts: dict[str, list] = {k: [] for k in keys + ("mask",)}
    for r in rollouts:
        T = len(r["valid"])
        for s in range(0, T, chunk_len):
            n = min(chunk_len, T - s)
            for k in keys:
                block = np.zeros((chunk_len,) + r[k].shape[1:], r[k].dtype)
                block[:n] = r[k][s:s + n]
                parts[k].append(block)
            m = np.zeros(chunk_len, bool)
            m[:n] = r["valid"][s:s + n]
            parts["mask"].append(m)
    if not parts["mask"]:
        raise ValueError("no rollout steps to chunk")
    return {k: np.stack(v) for k, v in parts.items()}
