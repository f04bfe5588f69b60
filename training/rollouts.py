"""Closed-loop rollouts labelled by the geodesic field (DAgger data), and their chunking.

A rollout flies the point mass (the paper's setting) with an RMP planner whose goal direction
comes from a ``DirectionSource`` (the current network), records the observation at every step,
and labels each visited state with the privileged geodesic direction at that position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from planner.base import Observation, PlanStep
from planner.reactive import RmpPlanner
from scenes.sampling import SamplingConfig, SamplingError, episode_rng, sample_random_episode
from scenes.scene import load_scene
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


def rollout_world(world: str, seed: int, direction_source,
                  cfg: RolloutConfig = RolloutConfig()) -> dict | None:
    """One labelled rollout in ``world``; None if no start/goal pair meets the protocol.

    Returns ``rays_m`` (T, n) float16, ``rel_goal_m`` (T, 3), ``label_dir`` (T, 3) unit,
    ``position_m`` (T, 3) world frame, ``valid`` (T,) bool (label defined), ``outcome`` and ``world``.
    """
    scene = load_scene(world)
    sampling = SamplingConfig(min_separation_m=cfg.min_separation_m, esdf_margin_m=cfg.esdf_margin_m,
                              require_no_los=False)
    try:
        start, goal, geo = sample_random_episode(scene.esdf, scene.geodesic, episode_rng(seed, 0), sampling)
    except SamplingError:
        return None
    planner = RecordingPlanner(RmpPlanner("rollout", direction_source))
    vehicle = make_vehicle("pointmass", scene)
    sensor = RaySensor(vehicle.model, cfg.sensor, exclude_body=vehicle.body_id)
    result = run_episode(scene, planner, vehicle, sensor, start, goal, EpisodeConfig(max_steps=cfg.max_steps),
                         geodesic=geo)
    pos = np.array([o.position_m for o in planner.observations])
    label = geo.direction_at(pos)
    valid = np.isfinite(geo.distance(pos)) & (np.linalg.norm(label, axis=1) > 0.5)
    return {"rays_m": np.array([o.ray_distance_m for o in planner.observations], np.float16),
            "rel_goal_m": (goal - pos).astype(np.float32), "label_dir": label.astype(np.float32),
            "position_m": pos.astype(np.float32),
            "valid": valid, "outcome": result.outcome.value, "world": world}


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
