"""What a built scene holds: statistics, the representative goal, and one-line errors.

Representative goal (``representative_goal``), from which reachability is measured: for generated
worlds the paper's fixed goal (9, 9, 9) m if the ESDF there is positive; otherwise, and for every
other world, the centre of a grid cell drawn with ``RepresentativeGoalConfig.seed`` from the largest
6-connected component of the space with ESDF > ``RepresentativeGoalConfig.margin_m``, so the goal is
never in a sealed pocket. Used by the ``scenes.build`` and ``scenes.show`` CLIs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from scenes.constants import ESDF_MARGIN_M
from scenes.fields import Esdf, reachable_fraction
from scenes.generators import FIXED_GOAL_M
from scenes.scene import Scene


@dataclass(frozen=True)
class RepresentativeGoalConfig:
    """How the representative goal is drawn when the fixed goal cannot be used."""

    margin_m: float = ESDF_MARGIN_M  # ESDF margin of a sampled goal (the random protocol's margin)
    seed: int = 0           # seed of np.random.default_rng for the draw


DEFAULT_REPRESENTATIVE_GOAL = RepresentativeGoalConfig()


@dataclass(frozen=True)
class SceneStats:
    """What ``scenes.build`` reports. Fractions are of grid cells (= volume) over the world bounds."""

    world: str
    n_primitives: int
    n_hulls: int
    n_mesh_triangles: int
    n_hull_triangles: int
    bounds_min_m: tuple[float, float, float]
    bounds_max_m: tuple[float, float, float]
    free_fraction: float            # cells with ESDF > 0 / all cells
    reachable_fraction: float       # scenes.fields.reachable_fraction (free beyond the surface layer)
    goal_m: tuple[float, float, float]
    build_s: float                  # build, or cache load when from_cache
    geodesic_s: float               # one geodesic field to goal_m
    from_cache: bool
    cache_path: str | None


def largest_free_component(esdf: Esdf, margin_m: float) -> np.ndarray:
    """Boolean mask (nx, ny, nz) of the largest 6-connected component of ESDF > ``margin_m``."""
    labels, n = ndimage.label(esdf.distance_m > margin_m)
    if n == 0:
        raise ValueError(f"no free space with an ESDF margin of {margin_m} m: the world is fully occupied")
    sizes = np.bincount(labels.ravel())[1:]
    return labels == 1 + int(np.argmax(sizes))


def representative_goal(scene: Scene,
                        cfg: RepresentativeGoalConfig = DEFAULT_REPRESENTATIVE_GOAL) -> np.ndarray:
    """The goal (3,) m that reachability is measured from (see the module docstring)."""
    fixed = np.asarray(FIXED_GOAL_M, float)
    if scene.spec.is_generated and scene.esdf(fixed[None])[0] > 0:
        return fixed
    cells = np.argwhere(largest_free_component(scene.esdf, cfg.margin_m))
    cell = cells[np.random.default_rng(cfg.seed).integers(len(cells))]
    return scene.esdf.grid.origin_m + scene.esdf.grid.voxel_m * cell


def scene_stats(scene: Scene, goal_m: np.ndarray) -> SceneStats:
    """Statistics of a built scene, with reachability measured from ``goal_m`` (3,) m."""
    t0 = time.perf_counter()
    geo = scene.geodesic(goal_m)
    geodesic_s = time.perf_counter() - t0
    w = scene.world
    return SceneStats(
        world=scene.spec.name, n_primitives=len(w.primitives), n_hulls=len(scene.hulls),
        n_mesh_triangles=sum(len(m.faces) for m in w.meshes),
        n_hull_triangles=sum(len(h.faces) for h in scene.hulls),
        bounds_min_m=tuple(float(x) for x in w.bounds_min_m),
        bounds_max_m=tuple(float(x) for x in w.bounds_max_m),
        free_fraction=float((scene.esdf.distance_m > 0).mean()),
        reachable_fraction=reachable_fraction(scene.esdf, geo),
        goal_m=tuple(float(x) for x in goal_m), build_s=scene.build_s, geodesic_s=geodesic_s,
        from_cache=scene.from_cache, cache_path=None if scene.cache_path is None else str(scene.cache_path))


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:.2f}" for x in v) + ")"


def format_stats(s: SceneStats) -> str:
    """Human-readable multi-line report of ``s``."""
    return "\n".join([
        f"world       {s.world}",
        f"geometry    {s.n_primitives} primitives, {s.n_hulls} hulls ({s.n_hull_triangles} triangles), "
        f"{s.n_mesh_triangles} ray-mesh triangles",
        f"bounds      {_vec(s.bounds_min_m)} .. {_vec(s.bounds_max_m)} m",
        f"free        {100 * s.free_fraction:.1f} % of the bounds' volume (ESDF > 0)",
        f"reachable   {100 * s.reachable_fraction:.1f} % of the free volume, from goal {_vec(s.goal_m)} m",
        f"build       {s.build_s:.2f} s ({'loaded from cache' if s.from_cache else 'built'}), "
        f"geodesic field {s.geodesic_s:.2f} s",
        f"cache       {s.cache_path if s.cache_path else '(not cached)'}",
    ])


def error_line(e: BaseException) -> str:
    """One line for stderr: the message with its line breaks folded, never a traceback."""
    msg = " ".join(str(e).split()) or type(e).__name__
    return f"error: {msg}"
