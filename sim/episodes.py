"""Episode set-up shared by ``sim.run``, ``sim.evaluate`` and training rollouts.

Episode ``i`` of a (world, protocol, seed) triple is the same world and start/goal for every planner:

- generated worlds (``sphere_box:N:S0``) fly world seed ``S0 + i`` so that N episodes cover N worlds;
  the ``fixed`` protocol builds it with the paper's 0.5 m keep-out around (1,1,1) and (9,9,9);
- scanned and file worlds keep their one world; only the start/goal pair changes with ``i``;
- the ``random`` protocol draws its pair from ``episode_rng(seed, i)``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from scenes.fields import DEFAULT_FIELD, FieldConfig, GeodesicField
from scenes.registry import WorldSpec, parse_world_spec
from scenes.sampling import (
    DEFAULT_SAMPLING,
    PROTOCOLS,
    SamplingConfig,
    episode_rng,
    fixed_episode,
    sample_random_episode,
)
from scenes.scene import Scene, load_scene


@dataclass(frozen=True, eq=False)
class Episode:
    """A ready episode: ``start_m``/``goal_m`` (3,) world frame; ``geodesic`` if it was computed."""

    scene: Scene
    index: int
    start_m: np.ndarray
    goal_m: np.ndarray
    geodesic: GeodesicField | None


def episode_world(spec: WorldSpec, index: int) -> WorldSpec:
    """The world of episode ``index``: generated worlds advance their seed, others stay."""
    if not spec.is_generated:
        return spec
    seed = spec.seed + index
    return replace(spec, seed=seed, name=f"{spec.kind}:{spec.n_obstacles}:{seed}")


def make_episode(world: str | WorldSpec, protocol: str, seed: int, index: int,
                 data_dir: str | None = None, start_m=None, goal_m=None, progress: bool = False,
                 field_cfg: FieldConfig = DEFAULT_FIELD,
                 sampling: SamplingConfig = DEFAULT_SAMPLING) -> Episode:
    """Build episode ``index``; an explicit ``start_m``/``goal_m`` overrides the protocol.

    ``field_cfg`` sets the scene's ESDF/geodesic grid, ``sampling`` the random protocol's rules."""
    if protocol not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; expected one of {PROTOCOLS}")
    spec = world if isinstance(world, WorldSpec) else parse_world_spec(world)
    if start_m is not None and goal_m is not None:
        scene = load_scene(spec, data_dir, field_cfg=field_cfg, progress=progress)
        return Episode(scene, index, np.asarray(start_m, float), np.asarray(goal_m, float), None)
    spec = episode_world(spec, index)
    if protocol == "fixed":
        start, goal = fixed_episode()
        keepout = (start, goal) if spec.is_generated else None
        scene = load_scene(spec, data_dir, keepout=keepout, field_cfg=field_cfg, progress=progress)
        return Episode(scene, index, start, goal, None)
    scene = load_scene(spec, data_dir, field_cfg=field_cfg, progress=progress)
    start, goal, geo = sample_random_episode(scene.esdf, scene.geodesic, episode_rng(seed, index), sampling)
    return Episode(scene, index, start, goal, geo)
