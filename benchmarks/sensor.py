"""Ray sensor throughput: CPU ms per reading (one mj_multiRay call), MJX and MuJoCo Warp batch rays/s.

    python -m benchmarks.sensor                       # sb120 CPU + synthetic mesh world + MJX
    python -m benchmarks.sensor --no-mjx --warp gpu   # + MuJoCo Warp rays (BVH) on a GPU (or cpu)
    python -m benchmarks.sensor --world sb120 bf      # a scan is timed only if its scene is cached
    python -m benchmarks.sensor --batch 256 --mjx-world sphere_box:20 --worlds 8

Prints figures only. CPU figures are single-threaded (``mj_multiRay`` uses one thread).
"""

from __future__ import annotations

import argparse
import gzip
import sys
import time
from pathlib import Path

import mujoco
import numpy as np

if not __package__:  # run as a file: benchmarks/scenes.py would shadow the ``scenes`` package
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from scenes.geometry import sdf_primitives  # noqa: E402
from scenes.mjcf import compile_world  # noqa: E402
from scenes.registry import generated_world, parse_world_spec  # noqa: E402
from scenes.world import TriMesh, World  # noqa: E402
from sim.sensing.mjx import BatchConfig, BatchRaySensor, MultiWorldBatchSensor, ray_cost  # noqa: E402
from sim.sensing.rays import RaySensor, SensorConfig  # noqa: E402


def free_positions(world: World, n: int, rng: np.random.Generator, margin_m: float = 0.1) -> np.ndarray:
    """(n, 3) positions inside the bounds, ``margin_m`` clear of primitives (meshes are ignored)."""
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    pts = rng.uniform(lo, hi, (8 * n, 3))
    if world.primitives:
        pts = pts[sdf_primitives(pts, world.primitives) > margin_m]
    return pts[:n]


def cached_world(name: str) -> World | None:
    """The world of the newest cached scene of a scan spec, or None when none is cached."""
    from scenes.scene import cache_root  # lazily: it pulls in the field solvers

    safe = parse_world_spec(name).name.replace("/", "_").replace(":", "_")[-60:]
    dirs = sorted(cache_root().glob(f"{safe}-*/world.json.gz"), key=lambda p: p.stat().st_mtime)
    if not dirs:
        return None
    with gzip.open(dirs[-1], "rt") as f:
        return World.from_json(f.read())


def world_of(name: str) -> World | None:
    """A generated world (no ESDF needed) or a cached scan's world; None if the scan is not cached."""
    spec = parse_world_spec(name)
    return generated_world(spec) if spec.is_generated else cached_world(name)


def meshed(world: World, subdivisions: int = 2) -> World:
    """The primitives of ``world`` as one triangle mesh (icospheres and 12-face boxes)."""
    import trimesh

    parts = []
    for p in world.primitives:
        if hasattr(p, "radius_m"):
            parts.append(trimesh.creation.icosphere(subdivisions, p.radius_m).apply_translation(p.center_m))
        else:
            tf = trimesh.transformations.quaternion_matrix(p.quat_wxyz)
            tf[:3, 3] = p.center_m
            parts.append(trimesh.creation.box(p.size_m, tf))
    tm = trimesh.util.concatenate(parts)
    return World(f"{world.name}:mesh", world.bounds_min_m, world.bounds_max_m,
                 meshes=(TriMesh(tm.vertices, tm.faces, "synthetic"),), meta={"kind": "mesh"})


def time_cpu(model: mujoco.MjModel, origins: np.ndarray, cfg: SensorConfig,
             repeats: int = 3, cull: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Per-reading (thread CPU, wall) times (s) of ``RaySensor.read`` (best of ``repeats`` passes),
    with the octant broad phase (``cull``, the default sensor) or one plain ``mj_multiRay`` call.

    Thread CPU time is the figure to quote on a shared machine: it ignores time descheduled.
    """
    sensor = RaySensor(model, cfg, cull=cull)
    cpu, wall = np.full(len(origins), np.inf), np.full(len(origins), np.inf)
    for _ in range(repeats):
        for i, o in enumerate(origins):
            c0, w0 = time.thread_time(), time.perf_counter()
            sensor.read(o)
            cpu[i] = min(cpu[i], time.thread_time() - c0)
            wall[i] = min(wall[i], time.perf_counter() - w0)
    return cpu, wall


def report_cpu(label: str, world: World, cfg: SensorConfig, n: int, rng: np.random.Generator) -> None:
    model = compile_world(world)
    origins = free_positions(world, n, rng)
    faces = sum(len(m.faces) for m in world.meshes)
    for cull in (True, False):
        cpu, wall = time_cpu(model, origins, cfg, cull=cull)
        ms = 1e3 * cpu
        print(f"CPU  {label:34s} {'octant cull' if cull else 'plain call ':11s} ngeom={model.ngeom:4d} "
              f"faces={faces:7d}  ms/read ({cfg.n_rays} rays, 1 thread): cpu mean {ms.mean():.3f} "
              f"median {np.median(ms):.3f} p95 {np.percentile(ms, 95):.3f} | wall median "
              f"{1e3 * np.median(wall):.3f}")
    cull = RaySensor(model, cfg)._cull
    kept = np.mean([[m.sum() for m in cull.masks(o)] for o in origins])
    print(f"CPU  {label:34s} octant cull keeps {kept:.1f} of {model.ngeom} geoms per octant call (mean)")


def _rate(fn, origins, repeats: int = 3) -> tuple[float, float]:
    t0 = time.perf_counter()
    fn(origins)
    first = time.perf_counter() - t0
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(origins)
        best = min(best, time.perf_counter() - t0)
    return first, best


def report_mjx(world: World, cfg: SensorConfig, batch: BatchConfig, b: int, rng: np.random.Generator) -> None:
    model = compile_world(world)
    sensor = BatchRaySensor(model, cfg, batch)
    first, best = _rate(sensor.cast, free_positions(world, b, rng))
    print(f"MJX  {world.name:34s} cost/ray={ray_cost(model):6d} B={b:5d} f64={batch.float64!s:5s} "
          f"chunk={sensor.chunk:5d}  {b * cfg.n_rays / best:11.0f} rays/s  "
          f"({1e3 * best / b:.3f} ms/position; first call incl. jit {first:.1f} s)")


def report_multi(kind: str, n_obst: int, w: int, cfg: SensorConfig, batch: BatchConfig, b: int,
                 rng: np.random.Generator) -> None:
    from scenes.generators import generate

    worlds = [generate(kind, n_obst, seed) for seed in range(w)]
    sensor = MultiWorldBatchSensor(worlds, cfg, batch)
    origins = np.stack([free_positions(x, b, rng) for x in worlds])
    first, best = _rate(sensor.cast, origins)
    total = w * b * cfg.n_rays
    print(f"MJX  {w} x {kind}:{n_obst} padded (G={sensor.padded.model.ngeom:3d})       B={b:5d} "
          f"f64={batch.float64!s:5s} chunk={sensor.chunk:5d}  {total / best:11.0f} rays/s  "
          f"(first call incl. jit {first:.1f} s)")


def report_warp(name: str, world: World, device: str, b: int, rng: np.random.Generator) -> None:
    from sim.sensing.mjwarp import WarpRays  # lazily: only this report needs Warp

    model = compile_world(world)
    rays = WarpRays(RaySensor(model), device)
    faces = int(model.mesh_facenum.sum()) if model.nmesh else 0
    first, best = _rate(rays.read_batch, free_positions(world, b, rng))
    kernel = rays.kernel_seconds()
    print(f"Warp {name:34s} geoms={model.ngeom:5d} faces={faces:7d} B={b:5d} device={device:4s} "
          f"{b * len(rays.dirs) / best:11.0f} rays/s with host copies, {b * len(rays.dirs) / kernel:11.0f} "
          f"kernel only  (first call incl. BVH/compile {first:.1f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", nargs="+", default=["sb120"], help="world specs for the CPU timing")
    ap.add_argument("--reads", type=int, default=300, help="CPU readings per world")
    ap.add_argument("--mjx-world", default="sphere_box:20", help="world spec for the MJX batch")
    ap.add_argument("--batch", type=int, default=256, help="MJX positions per batch (B)")
    ap.add_argument("--worlds", type=int, default=8, help="worlds in the multi-world batch (W)")
    ap.add_argument("--pairs-log2", type=int, default=25, help="log2 of BatchConfig.max_ray_geom_pairs")
    ap.add_argument("--no-mjx", action="store_true")
    ap.add_argument("--warp", choices=("cpu", "gpu"), default=None,
                    help="also time MuJoCo Warp rays (sim.sensing.mjwarp) on this device")
    args = ap.parse_args()
    cfg, rng = SensorConfig(), np.random.default_rng(0)
    for name in args.world:
        world = world_of(name)
        if world is None:
            print(f"CPU  {name}: no cached scene (build it with load_scene first); skipped")
            continue
        report_cpu(world.name, world, cfg, args.reads, rng)
    report_cpu("sphere_box:20 as mesh (synthetic)", meshed(world_of("sphere_box:20")), cfg,
               args.reads, rng)
    if args.warp:
        for name in args.world:
            if (world := world_of(name)) is not None:
                report_warp(name, world, args.warp, args.batch, rng)
        report_warp("sphere_box:20 as mesh (synthetic)", meshed(world_of("sphere_box:20")), args.warp,
                    args.batch, rng)
    if args.no_mjx:
        return
    import jax

    print(f"MJX  JAX devices: {jax.devices()}")
    pairs = 1 << args.pairs_log2
    f64, f32 = BatchConfig(pairs, float64=True), BatchConfig(pairs, float64=False)
    mjx_world = world_of(args.mjx_world)
    for batch in (f64, f32):
        report_mjx(mjx_world, cfg, batch, args.batch, rng)
    for batch in (f64, f32):
        report_mjx(world_of("sb120"), cfg, batch, args.batch, rng)
    report_mjx(meshed(world_of("sphere_box:5"), 1), cfg, f64, max(8, args.batch // 8), rng)
    for batch in (f64, f32):
        report_multi("sphere_box", 20, args.worlds, cfg, batch, max(1, args.batch // args.worlds), rng)


if __name__ == "__main__":
    main()
