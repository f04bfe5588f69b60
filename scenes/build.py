"""CLI: build a world's scene (or load it from the cache) and print what it holds.

    python -m scenes.build WORLD [--data-dir D] [--no-cache] [--json]

Prints the number of primitives, convex hulls and triangles, the bounds, the free and reachable
volume fractions, the build time, whether the scene came from the cache, and the cache path.

Representative goal (``representative_goal``), from which reachability is measured: for generated
worlds the paper's fixed goal (9, 9, 9) m if the ESDF there is positive; otherwise, and for every
other world, the centre of a grid cell drawn with ``GoalConfig.seed`` from the largest 6-connected
component of the space with ESDF > ``GoalConfig.margin_m``, so the goal is never in a sealed pocket.

``--data-dir`` (else ``$SCAN_DATA_DIR``) locates raw scans and is passed to ``load_scene``. Bad input
gives one line on stderr and exit status 1.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np
from scipy import ndimage

from scenes.fields import Esdf, reachable_fraction
from scenes.generators import FIXED_GOAL_M
from scenes.scene import Scene, load_scene


@dataclass(frozen=True)
class GoalConfig:
    """How the representative goal is drawn when the fixed goal cannot be used."""

    margin_m: float = 0.4   # ESDF margin of a sampled goal (the random protocol's margin)
    seed: int = 0           # seed of np.random.default_rng for the draw


DEFAULT_GOAL = GoalConfig()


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


def representative_goal(scene: Scene, cfg: GoalConfig = DEFAULT_GOAL) -> np.ndarray:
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


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scenes.build", description=__doc__.splitlines()[0])
    p.add_argument("world", help="world spec, e.g. sb120, planes:50:0, bf, PATH.ply, PATH.xml, SCAN_FOLDER")
    p.add_argument("--data-dir", default=None, help="raw scan data directory (default $SCAN_DATA_DIR)")
    p.add_argument("--no-cache", action="store_true", help="build afresh and do not write the cache")
    p.add_argument("--json", action="store_true", help="print the statistics as one JSON object")
    return p


def error_line(e: BaseException) -> str:
    """One line for stderr: the message with its line breaks folded, never a traceback."""
    msg = " ".join(str(e).split()) or type(e).__name__
    return f"error: {msg}"


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        scene = load_scene(args.world, data_dir=args.data_dir, use_cache=not args.no_cache, progress=True)
        stats = scene_stats(scene, representative_goal(scene))
    except (ValueError, FileNotFoundError) as e:  # WorldSpecError and ScanDataError included
        print(error_line(e), file=sys.stderr)
        return 1
    print(json.dumps(asdict(stats)) if args.json else format_stats(stats))
    return 0


if __name__ == "__main__":
    sys.exit(main())
