"""Single-thread CPU query time of every available planner (network + RMP, rays given).

Usage: ``python -m benchmarks.planner [--world sb120] [--steps 500]``. Rays are real readings of the
1024-ray Halton sensor at free positions of the world (cast once, before timing); each planner runs
``--steps`` consecutive steps of one episode so the RNN carries its state. Every registered planner
is timed, so the ``*_int8`` planners (``planner.qnet``, same weights) appear beside the float32
ones; the float32 planners are also timed through PyTorch (``/torch``). Targets (issue #4, this
CPU): FFN ≤ 0.5 ms, RNN ≤ 0.7 ms; the paper measured 2.8 ms and 5.7 ms. Prints figures only.

Map-based planners (``rrt_star``, ``chomp``) plan once per episode, so a step time says nothing of
them: ``--plans N`` times their plan from start to goal of the first N random-protocol episodes of
``--plan-world`` (default ``sphere_box:120``: the episodes of ``results/mapbased/``) instead (wall and
thread CPU time, one thread).

``--phases`` also splits each planner's step into its obstacle policy, direction source (network
and decoding for the learned planners), goal policy and RMP resolve, each timed inside the same
sequence of steps (so each phase pays for the caches the others leave behind).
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
from planner.mapbased import MAP_PLANNERS  # noqa: E402
from planner.networks import ARCHS  # noqa: E402
from planner.policies import goal_policy, obstacle_policy_of  # noqa: E402
from planner.registry import available_planners, is_available, make_planner  # noqa: E402
from scenes.scene import load_scene  # noqa: E402
from sim.episodes import make_episode  # noqa: E402
from sim.sensing.rays import RaySensor, SensorConfig  # noqa: E402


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


def phase_times(name: str, scene, obs: list[Observation], goal: np.ndarray) -> dict[str, float]:
    """Mean ms of each phase of ``RmpPlanner.step``, run in order on every observation."""
    planner = make_planner(name)
    planner.reset(scene, goal)
    src, clock, acc = planner.direction_source, time.perf_counter, np.zeros(4)
    for k, o in enumerate(obs):
        t0 = clock()
        ob = obstacle_policy_of(o, planner.obstacle_cfg)
        t1 = clock()
        y, _ = src.direction(o, goal)
        t2 = clock()
        f_goal, A_goal = goal_policy(o.position_m, o.velocity_mps, goal, planner.goal_cfg, y)
        t3 = clock()
        planner._resolve(ob.Af, ob.A, f_goal, A_goal)
        if k >= 10:  # first steps warm caches up
            acc += [t1 - t0, t2 - t1, t3 - t2, clock() - t3]
    return dict(zip(("obstacle", "direction", "goal", "resolve"), 1e3 * acc / (len(obs) - 10), strict=True))


def plan_times(world: str, n: int) -> None:
    """Print each map-based planner's plan time over the first ``n`` random-protocol episodes."""
    episodes = [make_episode(world, "random", 0, i) for i in range(n)]
    for name, plan in MAP_PLANNERS.items():
        wall, cpu, found = [], [], 0
        for ep in episodes:
            t0, c0 = time.perf_counter(), time.thread_time()
            found += plan(ep.scene.esdf, ep.start_m, ep.goal_m).found
            wall.append(time.perf_counter() - t0)
            cpu.append(time.thread_time() - c0)
        w, c = 1e3 * np.array(wall), 1e3 * np.array(cpu)
        print(f"{name:10s} plan ms: mean {w.mean():7.1f} p50 {np.median(w):7.1f} max {w.max():7.1f} | "
              f"CPU mean {c.mean():7.1f} | found {found}/{n} ({world}, 1 thread)")


def stepping_planners() -> list[str]:
    """The available planners whose cost is per step (all but the map-based ones)."""
    return [p for p in available_planners() if is_available(p) and p not in MAP_PLANNERS]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="sb120")
    ap.add_argument("--steps", type=int, default=500)
    ap.add_argument("--phases", action="store_true", help="also time the phases of each step")
    ap.add_argument("--plans", type=int, default=0, help="time the map-based plans of N episodes")
    ap.add_argument("--plan-world", default="sphere_box:120", help="world family of --plans")
    a = ap.parse_args()
    torch.set_num_threads(1)
    obs, goal = observations(a.world, a.steps)
    scene = load_scene(a.world)
    print(f"{'planner':10s} {'mean ms':>8s} {'p50 ms':>8s} {'p95 ms':>8s} {'CPU ms':>8s}   ({a.steps} steps, "
          f"1 thread, {a.world})")
    for name in stepping_planners():
        engines = ("numpy", "torch") if name in ARCHS else (None,)
        for engine in engines:   # learned planners: the default NumPy query path, then PyTorch
            s = time_planner(name, scene, obs, goal, **({"engine": engine} if engine else {}))
            label = name if engine in (None, "numpy") else f"{name}/torch"
            print(f"{label:10s} {s['mean']:8.3f} {s['p50']:8.3f} {s['p95']:8.3f} {s['cpu_mean']:8.3f}")
    if a.phases:
        print("phases, mean ms: " + "  ".join(("planner", "obstacle", "direction", "goal", "resolve")))
        for name in stepping_planners():
            phases = phase_times(name, scene, obs, goal)
            print(f"{name:10s} " + " ".join(f"{v:9.3f}" for v in phases.values()))
    if a.plans:
        plan_times(a.plan_world, a.plans)


if __name__ == "__main__":
    main()
