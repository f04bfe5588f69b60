"""Closed-loop speed, single thread: sensor ms per reading, baseline query ms, loop steps per second.

    python -m benchmarks.closed_loop                      # sb120
    python -m benchmarks.closed_loop --with-scans         # + bundlefusion_apt0, if its scene is cached
    python -m benchmarks.closed_loop --worlds sb120 sphere_box:30 --steps 2000 --quad-steps 500

Figures only. Every figure is given as wall time and as CPU time (thread CPU for the parts,
process CPU for whole loops): on a shared, loaded machine the CPU figure is the one to compare.
A scan world is timed only when its scene is already in the scene cache (no conversion is started).
The loop is ``sim.loop.run_episode`` as ``sim.run`` flies it (no log), baseline planner, episodes
of the random protocol (seed 0, at most 1000 steps each) chained until the step budget is spent;
episode set-up (scene, start/goal sampling) is not timed.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import asdict  # noqa: E402
from pathlib import Path  # noqa: E402

_ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: its own folder would shadow the ``scenes`` package
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT / "benchmarks"]
    sys.path.insert(0, str(_ROOT))

import numpy as np  # noqa: E402

from benchmarks.planner_baseline import baseline_query_benchmark  # noqa: E402
from planner.registry import make_planner  # noqa: E402
from scenes.fields import DEFAULT_FIELD  # noqa: E402
from scenes.registry import parse_world_spec  # noqa: E402
from scenes.sampling import SamplingError  # noqa: E402
from scenes.scene import Scene, _cache_key, cache_root, load_scene, source_fingerprint  # noqa: E402
from sim.episodes import make_episode  # noqa: E402
from sim.loop import EpisodeConfig, run_episode  # noqa: E402
from sim.sensing.rays import RaySensor, SensorConfig  # noqa: E402
from sim.vehicles import make_vehicle  # noqa: E402

SCAN_ALIASES = ("bf",)


def cached_scene_path(name: str) -> Path:
    """Where ``load_scene(name)`` keeps its scene (same key as ``scenes.scene.load_scene``)."""
    spec = parse_world_spec(name)
    params = {"keepout": None, "field": asdict(DEFAULT_FIELD), "source": source_fingerprint(spec)}
    safe = spec.name.replace("/", "_").replace(":", "_")[-60:]
    return cache_root() / f"{safe}-{_cache_key(spec, params)}"


def scene_or_none(name: str) -> Scene | None:
    """Generated worlds are built if needed; scans only load when already cached (else None)."""
    spec = parse_world_spec(name)
    if not spec.is_generated and not cached_scene_path(name).is_dir():
        return None
    return load_scene(spec)


def free_points(scene: Scene, n: int, rng: np.random.Generator, clearance_m: float = 0.3) -> np.ndarray:
    """(n, 3) ESDF cell centres with at least ``clearance_m`` (scans: observed free space only)."""
    centers = scene.esdf.grid.centers().reshape(-1, 3)
    free = centers[scene.esdf.distance_m.ravel() >= clearance_m]
    return free[rng.choice(len(free), size=min(n, len(free)), replace=False)]


def bench_sensor(scene: Scene, n_reads: int, n_rays: int, rng: np.random.Generator) -> None:
    sensor = RaySensor(scene.model, SensorConfig(n_rays=n_rays))
    origins = free_points(scene, n_reads, rng)
    for o in origins[:10]:
        sensor.read(o)                                   # warm-up
    cpu, wall = np.empty(len(origins)), np.empty(len(origins))
    for i, o in enumerate(origins):
        c0, w0 = time.thread_time(), time.perf_counter()
        sensor.read(o)
        cpu[i], wall[i] = time.thread_time() - c0, time.perf_counter() - w0
    faces = sum(len(m.faces) for m in scene.world.meshes)
    cpu_ms, wall_ms = 1e3 * cpu, 1e3 * wall
    print(f"sensor   {scene.spec.name:22s} ngeom={scene.model.ngeom:4d} faces={faces:8d}  "
          f"ms per {n_rays} rays: cpu mean {cpu_ms.mean():.3f} median {np.median(cpu_ms):.3f} "
          f"p95 {np.percentile(cpu_ms, 95):.3f} | wall mean {wall_ms.mean():.3f} "
          f"median {np.median(wall_ms):.3f}  ({len(origins)} reads)")


class _Timed:
    """Wraps a sensor (``read``) or vehicle (``step``) and accumulates that call's wall and thread CPU."""

    def __init__(self, inner, method: str) -> None:
        self._inner, self._method = inner, method
        self.wall_s = self.cpu_s = 0.0
        self.calls = 0
        setattr(self, method, self._timed)

    def _timed(self, *args, **kwargs):
        c0, w0 = time.thread_time(), time.perf_counter()
        out = getattr(self._inner, self._method)(*args, **kwargs)
        self.cpu_s += time.thread_time() - c0
        self.wall_s += time.perf_counter() - w0
        self.calls += 1
        return out

    def __getattr__(self, name):
        return getattr(self._inner, name)


def bench_loop(world: str, dynamics: str, n_steps: int, n_rays: int) -> None:
    """Chain random-protocol episodes of ``world`` until ``n_steps`` planner steps have been flown."""
    steps = wall = cpu = query = 0.0
    sense, act = np.zeros(2), np.zeros(2)              # (wall, thread CPU) seconds
    outcomes: dict[str, int] = {}
    index = 0
    while steps < n_steps:
        try:
            ep = make_episode(world, "random", 0, index)
        except SamplingError as e:
            print(f"loop     {world}: episode {index}: {e}; skipped")
            index += 1
            continue
        index += 1
        vehicle = _Timed(make_vehicle(dynamics, ep.scene), "step")
        sensor = _Timed(RaySensor(vehicle.model, SensorConfig(n_rays=n_rays), exclude_body=vehicle.body_id),
                        "read")
        planner = make_planner("baseline")
        cfg = EpisodeConfig(max_steps=int(min(EpisodeConfig().max_steps, n_steps - steps)))
        c0, w0 = time.process_time(), time.perf_counter()
        r = run_episode(ep.scene, planner, vehicle, sensor, ep.start_m, ep.goal_m, cfg, rng=None)
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
        steps += r.steps
        query += float(r.query_s.sum())
        outcomes[r.outcome.value] = outcomes.get(r.outcome.value, 0) + 1
        sense += (sensor.wall_s, sensor.cpu_s)
        act += (vehicle.wall_s, vehicle.cpu_s)
    ms = 1e3 / steps
    print(f"loop     {world:14s} {dynamics:9s} {int(steps):5d} steps in {index} episode(s) {outcomes}: "
          f"{steps / wall:7.1f} steps/s wall, {steps / cpu:7.1f} steps/s process CPU")
    print(f"         per step ms: sense {ms * sense[0]:.3f} wall / {ms * sense[1]:.3f} cpu, "
          f"plan (query_s) {ms * query:.3f} wall, act {ms * act[0]:.3f} wall / {ms * act[1]:.3f} cpu, "
          f"rest (ESDF clearance, loop) {ms * (wall - sense[0] - query - act[0]):.3f} wall; "
          f"total {ms * wall:.3f} wall / {ms * cpu:.3f} process CPU")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worlds", nargs="+", default=["sb120"], help="worlds for the sensor timing")
    ap.add_argument("--with-scans", action="store_true", help="also time bundlefusion_apt0 (if cached)")
    ap.add_argument("--loop-world", default="sb120", help="world of the closed-loop timing")
    ap.add_argument("--reads", type=int, default=300, help="sensor readings per world")
    ap.add_argument("--rays", type=int, default=1024)
    ap.add_argument("--query-steps", type=int, default=3000, help="planner steps of the query timing")
    ap.add_argument("--steps", type=int, default=1500, help="closed-loop steps, point mass")
    ap.add_argument("--quad-steps", type=int, default=500, help="closed-loop steps, quadrotor")
    args = ap.parse_args()
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} / {load[1]:.1f} on {os.cpu_count()} cores; threads pinned to 1; "
          f"scene cache {cache_root()}")
    rng = np.random.default_rng(0)
    worlds = list(args.worlds) + (list(SCAN_ALIASES) if args.with_scans else [])
    for name in worlds:
        scene = scene_or_none(name)
        if scene is None:
            print(f"sensor   {name}: scene not cached at {cached_scene_path(name)} "
                  f"(build it with python -m scenes.build {name}); skipped")
            continue
        bench_sensor(scene, args.reads, args.rays, rng)
    for case, r in baseline_query_benchmark(args.rays, args.query_steps).items():
        w, c = r["wall"], r["cpu"]
        print(f"planner  baseline {case:8s} N={r['n_rays']} active={r['active_rays']:4.0f}: ms per query "
              f"cpu mean {c['mean_ms']:.3f} p50 {c['p50_ms']:.3f} p95 {c['p95_ms']:.3f} | "
              f"wall mean {w['mean_ms']:.3f} p50 {w['p50_ms']:.3f} p95 {w['p95_ms']:.3f}")
    bench_loop(args.loop_world, "pointmass", args.steps, args.rays)
    bench_loop(args.loop_world, "quadrotor", args.quad_steps, args.rays)


if __name__ == "__main__":
    main()
