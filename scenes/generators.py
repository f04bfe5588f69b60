"""Random worlds as in the paper's code (ethz-asl/rmp_dl ``probabilistic_worlds.yml``), and the
dispatch to the structured indoor worlds of ``scenes.structured`` (``STRUCTURED_KINDS``).

Both paper worlds live in ``[-0.2, 10.2]^3`` m (``world_limits`` in that file), closed by boundary
walls just outside those limits. Every draw comes from ``np.random.default_rng(seed)`` (PCG64),
so the same seed gives the same world on any machine.

``MAX_COUNT`` caps the obstacle count of each generated kind, so that an absurd count is refused
rather than left to run for hours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.geometry import closing_walls, sdf_primitive
from scenes.structured import (
    DEFAULT_STRUCTURED,
    STRUCTURED_KINDS,
    StructuredConfig,
    generate_structured,
)
from scenes.world import Box, Primitive, Sphere, World

__all__ = ["DEFAULT_GENERATOR", "DEFAULT_STRUCTURED", "FIXED_GOAL_M", "FIXED_START_M", "MAX_COUNT",
           "PAPER_KINDS", "STRUCTURED_KINDS", "GeneratorConfig", "StructuredConfig", "boundary_walls",
           "generate", "planes", "sphere_box"]


@dataclass(frozen=True)
class GeneratorConfig:
    """Distributions of rmp_dl ``probabilistic_worlds.yml``."""

    limits_min_m: float = -0.2          # world_limits [[-0.2]*3, [10.2]*3]
    limits_max_m: float = 10.2
    cube_edge_mean_m: float = 2.0       # Box: NORMAL(2.0, 0.2) edge
    cube_edge_std_m: float = 0.2
    sphere_radius_mean_m: float = 1.0   # Sphere: NORMAL(1.0, 0.2) radius
    sphere_radius_std_m: float = 0.2
    plane_thickness_m: float = 0.3      # general_params/plane_thickness
    plane_side_mean_m: float = 3.0      # plane_world_distribution NORMAL(3.0, 2.0)
    plane_side_std_m: float = 2.0
    keepout_m: float = 0.5              # obstacles this close to start/goal are skipped
    wall_thickness_m: float = 0.2


DEFAULT_GENERATOR = GeneratorConfig()
FIXED_START_M = (1.0, 1.0, 1.0)  # paper protocol (a): density sweeps
FIXED_GOAL_M = (9.0, 9.0, 9.0)
PAPER_KINDS = ("sphere_box", "planes")
# Largest obstacle count per kind: 2000 primitives already fill the 10 m cube several times over;
# a 10 x 10 m floor holds far fewer than 200 furniture items; the trap hall reaches its 30 m cap at 25.
MAX_COUNT = {"sphere_box": 2000, "planes": 2000, "rooms": 200, "rooms2": 200, "corridors": 200,
             "traps": 25}


def boundary_walls(lo: float, hi: float, thickness_m: float) -> tuple[Box, ...]:
    """Six slabs just outside the cube ``[lo, hi]^3`` that close the world."""
    return closing_walls((lo,) * 3, (hi,) * 3, thickness_m)


def _keep(p: Primitive, keepout: list[np.ndarray], margin_m: float) -> bool:
    return all(sdf_primitive(pt[None], p)[0] >= margin_m for pt in keepout)


def _positive_normal(rng: np.random.Generator, mean: float, std: float, size=None):
    return np.clip(rng.normal(mean, std, size), 0.05, None)  # "clipped positive"


def _sphere_or_cube(rng: np.random.Generator, center: np.ndarray, cfg: GeneratorConfig) -> Primitive:
    if rng.random() < 0.5:
        edge = float(_positive_normal(rng, cfg.cube_edge_mean_m, cfg.cube_edge_std_m))
        return Box(tuple(center), (edge, edge, edge))
    r = float(_positive_normal(rng, cfg.sphere_radius_mean_m, cfg.sphere_radius_std_m))
    return Sphere(tuple(center), r)


def _plane(rng: np.random.Generator, center: np.ndarray, cfg: GeneratorConfig) -> Primitive:
    sides = _positive_normal(rng, cfg.plane_side_mean_m, cfg.plane_side_std_m, 2)
    normal_axis = int(rng.integers(3))
    size = np.insert(sides, normal_axis, cfg.plane_thickness_m)
    return Box(tuple(center), tuple(float(s) for s in size))


_DRAW = {"sphere_box": _sphere_or_cube, "planes": _plane}


def generate(kind: str, n: int, seed: int, start_m=None, goal_m=None,
             cfg: GeneratorConfig | StructuredConfig | None = None) -> World:
    """``n`` obstacles of ``kind`` drawn with ``seed``: a paper world ('sphere_box', 'planes') or a
    structured one (``STRUCTURED_KINDS``, where ``n`` counts clutter items or traps).

    ``cfg`` defaults to ``DEFAULT_GENERATOR`` (paper kinds) or ``DEFAULT_STRUCTURED``. Paper kinds:
    obstacles within ``cfg.keepout_m`` of the given start/goal are skipped, not resampled, so the
    world may hold fewer than ``n``; every obstacle consumes the same draws whether kept or not.
    Structured kinds: clutter/traps in the keep-out are skipped, walls are never removed but drawn
    clear of the start/goal, which must lie in the building (``scenes.structured``).
    Raises ValueError for an unknown kind or a count outside ``0 .. MAX_COUNT[kind]``.
    """
    if kind not in _DRAW and kind not in STRUCTURED_KINDS:
        raise ValueError(f"unknown generator {kind!r}; expected one of {PAPER_KINDS + STRUCTURED_KINDS}")
    if not 0 <= n <= MAX_COUNT[kind]:
        raise ValueError(f"{kind} obstacle count must be in 0..{MAX_COUNT[kind]}, got {n}")
    if kind in STRUCTURED_KINDS:
        return generate_structured(kind, n, seed, start_m, goal_m, cfg or DEFAULT_STRUCTURED)
    cfg = cfg or DEFAULT_GENERATOR
    rng = np.random.default_rng(seed)
    keepout = [np.asarray(p, dtype=float) for p in (start_m, goal_m) if p is not None]
    prims = []
    for _ in range(n):
        center = rng.uniform(cfg.limits_min_m, cfg.limits_max_m, 3)
        p = _DRAW[kind](rng, center, cfg)
        if _keep(p, keepout, cfg.keepout_m):
            prims.append(p)
    walls = boundary_walls(cfg.limits_min_m, cfg.limits_max_m, cfg.wall_thickness_m)
    lo, hi = (cfg.limits_min_m,) * 3, (cfg.limits_max_m,) * 3
    return World(name=f"{kind}:{n}:{seed}", bounds_min_m=lo, bounds_max_m=hi,
                 primitives=tuple(prims) + walls,
                 meta={"kind": kind, "n_requested": n, "n_obstacles": len(prims), "seed": seed,
                       "n_walls": len(walls)})


def sphere_box(n: int, seed: int = 0, start_m=None, goal_m=None) -> World:
    """Sphere-box world: 50/50 cubes (edge ~ N(2.0, 0.2) m) and spheres (radius ~ N(1.0, 0.2) m)."""
    return generate("sphere_box", n, seed, start_m, goal_m)


def planes(n: int, seed: int = 0, start_m=None, goal_m=None) -> World:
    """Plane world: 0.3 m thick boxes, other sides ~ N(3.0, 2.0) m clipped at 0.05 m, normal to a
    uniformly random axis."""
    return generate("planes", n, seed, start_m, goal_m)
