"""Single-thread CPU query time of every available planner (network + RMP, rays given).

Usage: ``python -m benchmarks.planner [--world sb120] [--steps 500]``. Rays are real readings of the
1024-ray Halton sensor at free positions of the world (cast once, before timing); each planner runs
``--steps`` consecutive steps of one episode so the RNN carries its state. Targets (issue #4, this
CPU): FFN ≤ 0.5 ms, RNN ≤ 0.7 ms; the paper measured 2.8 ms and 5.7 ms. Prints figures only.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

from planner.base import Observation  # noqa: E402
from planner.networks import ARCHS  # noqa: E402
from planner.registry import available_planners, is_available, make_planner  # noqa: E402
from scenes.scene import load_scene  # noqa: E402
from sim.sensor import RaySensor, SensorConfig  # noqa: E402


def observations(world: str, n: int, seed: int = 0) -> tuple[list[Observation], np.ndarray]:
    """``n`` observations at free points of ``world`` (margin 0.3 m) and a goal for them."""
    scene = load_scene(world)
    sensor = RaySensor(scene.model, SensorConfig())
    rng = np.random.default_rng(seed)
    free = np.argwhere(scene.esdf.distance_m > 0.3)
    pts = scene.esdf.grid.origin_m + scene.esdf.grid.voxel_m * free[rng.choice(len(free), n)]
    obs = []
    for x in pts:
        r = sensor.read(x)
        obs.append(Observation(position_m=x, velocity_mps=rng.normal(0, 0.5, 3), ray_dirs=r.dirs,
                               ray_distance_m=r.distance_m, max_range_m=sensor.cfg.max_range_m))
    return obs, np.array([9.0, 9.0, 9.0])


def time_planner(name: str, scene, obs: list[Observation], goal: np.ndarray, **overrides) -> dict[str, float]:
    planner = make_planner(name, **overrides)
    planner.reset(scene, goal)
    wall, cpu = [], []
    for o in obs:
        c0 = time.thread_time()
        step = planner.step(o)
        cpu.append(time.thread_time() - c0)
        wall.append(step.query_s)
    w, c = 1e3 * np.array(wall[10:]), 1e3 * np.array(cpu[10:])  # first steps warm caches up
    return {"mean": w.mean(), "p50": np.median(w), "p95": np.percentile(w, 95), "cpu_mean": c.mean()}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="sb120")
    ap.add_argument("--steps", type=int, default=500)
    a = ap.parse_args()
    torch.set_num_threads(1)
    obs, goal = observations(a.world, a.steps)
    scene = load_scene(a.world)
    print(f"{'planner':10s} {'mean ms':>8s} {'p50 ms':>8s} {'p95 ms':>8s} {'CPU ms':>8s}   ({a.steps} steps, "
          f"1 thread, {a.world})")
    for name in available_planners():
        if not is_available(name):
            continue
        engines = ("numpy", "torch") if name in ARCHS else (None,)
        for engine in engines:   # learned planners: the default NumPy query path, then PyTorch
            s = time_planner(name, scene, obs, goal, **({"engine": engine} if engine else {}))
            label = name if engine in (None, "numpy") else f"{name}/torch"
            print(f"{label:10s} {s['mean']:8.3f} {s['p50']:8.3f} {s['p95']:8.3f} {s['cpu_mean']:8.3f}")


if __name__ == "__main__":
    main()
