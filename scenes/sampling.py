"""Start/goal sampling for the paper's two evaluation protocols.

(a) ``fixed``: start (1, 1, 1) and goal (9, 9, 9) m, used for the density sweeps (the generated
    world skips obstacles within 0.5 m of both).
(b) ``random``: pairs at least 3 m apart, with no line of sight between them, both at least 0.4 m
    from any obstacle (ESDF), and the goal reachable from the start through free space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.constants import ESDF_MARGIN_M
from scenes.fields import Esdf, GeodesicField
from scenes.generators import FIXED_GOAL_M, FIXED_START_M


@dataclass(frozen=True)
class SamplingConfig:
    min_separation_m: float = 3.0   # paper: start/goal at least 3 m apart
    esdf_margin_m: float = ESDF_MARGIN_M  # paper: 0.4 m ESDF margin
    require_no_los: bool = True     # paper: no line of sight between start and goal
    max_tries: int = 2000
    los_step_m: float = 0.05


DEFAULT_SAMPLING = SamplingConfig()
PROTOCOLS = ("fixed", "random")


class SamplingError(RuntimeError):
    """No start/goal pair satisfying the protocol could be found."""


def episode_rng(seed: int, episode: int) -> np.random.Generator:
    """The generator of episode ``episode`` under base ``seed``: identical for every planner."""
    return np.random.default_rng([int(seed), int(episode)])


def line_of_sight(esdf: Esdf, a_m, b_m, step_m: float = 0.05) -> bool:
    """True if the segment a -> b stays in free space (ESDF > 0 at every ``step_m`` sample)."""
    a, b = np.asarray(a_m, float), np.asarray(b_m, float)
    n = max(int(np.ceil(np.linalg.norm(b - a) / step_m)), 1) + 1
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return bool((esdf(pts) > 0).all())


def _free_cells(esdf: Esdf, margin_m: float) -> np.ndarray:
    """Grid cells (K, 3) whose centre clears ``margin_m`` by half a voxel: where candidates are drawn."""
    free = np.argwhere(esdf.distance_m > margin_m + 0.5 * esdf.grid.voxel_m)
    if len(free) == 0:
        raise SamplingError(f"no free space with {margin_m} m ESDF margin")
    return free


def _candidate(esdf: Esdf, rng: np.random.Generator, margin_m: float, tries: int,
               free: np.ndarray) -> np.ndarray:
    """A point uniform over the free cells (jittered within its cell) with ESDF > ``margin_m``: the
    uniform draw in the map's bounds that rmp_dl rejects until valid, without the rejected draws."""
    for _ in range(tries):
        cell = free[rng.integers(len(free))]
        p = esdf.grid.origin_m + esdf.grid.voxel_m * (cell + rng.uniform(-0.5, 0.5, 3))
        if esdf(p[None])[0] > margin_m:
            return p
    raise SamplingError(f"no point with {margin_m} m ESDF margin after {tries} tries")


def sample_pair(esdf: Esdf, rng: np.random.Generator,
                cfg: SamplingConfig = DEFAULT_SAMPLING) -> tuple[np.ndarray, np.ndarray]:
    """A start/goal pair (each (3,) m) meeting every geometric condition of protocol (b).

    Reachability needs the goal's geodesic field and is checked by ``sample_random_episode``.
    """
    free = _free_cells(esdf, cfg.esdf_margin_m)
    for _ in range(cfg.max_tries):
        s = _candidate(esdf, rng, cfg.esdf_margin_m, cfg.max_tries, free)
        g = _candidate(esdf, rng, cfg.esdf_margin_m, cfg.max_tries, free)
        if np.linalg.norm(g - s) < cfg.min_separation_m:
            continue
        if cfg.require_no_los and line_of_sight(esdf, s, g, cfg.los_step_m):
            continue
        return s, g
    raise SamplingError(f"no start/goal pair after {cfg.max_tries} tries (separation "
                        f"{cfg.min_separation_m} m, margin {cfg.esdf_margin_m} m, no line of sight)")


def sample_random_episode(esdf: Esdf, geodesic_of, rng: np.random.Generator,
                          cfg: SamplingConfig = DEFAULT_SAMPLING):
    """Protocol (b): ``(start, goal, field)`` with the goal reachable from the start.

    ``geodesic_of(goal_m) -> GeodesicField`` computes the goal's field (e.g. ``Scene.geodesic``).
    """
    for _ in range(50):
        s, g = sample_pair(esdf, rng, cfg)
        geo: GeodesicField = geodesic_of(g)
        if np.isfinite(geo.distance(s[None])[0]):
            return s, g, geo
    raise SamplingError("50 sampled goals were all unreachable from their starts")


def fixed_episode() -> tuple[np.ndarray, np.ndarray]:
    """Protocol (a): the paper's fixed start and goal (m)."""
    return np.asarray(FIXED_START_M, float), np.asarray(FIXED_GOAL_M, float)
