"""Single-thread query time of the baseline planner step (target ≤ 0.2 ms at 1024 rays).

Usage: ``python -m benchmarks.planner_baseline [--rays 1024] [--steps 3000] [--body-radius 0.1]``
(``--body-radius``: the obstacle policies on a body's swept-sphere ranges, ``planner.sweep``); or call
``baseline_query_benchmark()`` (returns a dict of stats per case). BLAS/OpenMP threads are pinned to
1 before numpy is imported (when run as a module; callers should do the same).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from planner.base import Observation  # noqa: E402
from planner.registry import make_planner  # noqa: E402
from planner.sweep import BodyConfig  # noqa: E402

MAX_RANGE_M = 10.0  # rmp_dl raycasting_dl maximum_ray_length


def fibonacci_sphere(n: int) -> np.ndarray:
    """n (N, 3) near-uniform unit directions (deterministic)."""
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    phi = np.pi * (1.0 + 5 ** 0.5) * i
    rho = np.sqrt(1.0 - z * z)
    return np.stack([rho * np.cos(phi), rho * np.sin(phi), z], axis=1)


def corner_distances(dirs: np.ndarray, offsets_m: np.ndarray) -> np.ndarray:
    """Hit distance (N,) of rays from the origin to the planes x_a = offsets_m[a] (a = x, y, z)."""
    with np.errstate(divide="ignore"):
        t = offsets_m / dirs
    t = np.where(t > 0, t, np.inf).min(axis=1)
    return np.where(t <= MAX_RANGE_M, t, np.inf)


def _observations(n_rays: int, case: str, rng: np.random.Generator, k: int = 32) -> list[Observation]:
    dirs = fibonacci_sphere(n_rays)
    out = []
    for _ in range(k):
        if case == "all_hit":
            dist = rng.uniform(0.2, 2.3, n_rays)
        else:  # a room corner: wall, side wall and floor 0.8–2 m away
            dist = corner_distances(dirs, rng.uniform(0.8, 2.0, 3) * np.array([1.0, -1.0, -1.0]))
        out.append(Observation(rng.uniform(0, 5, 3), rng.normal(0, 1.5, 3), dirs, dist, MAX_RANGE_M, 0.0))
    return out


def _stats(x_ms: np.ndarray) -> dict[str, float]:
    return {"mean_ms": float(x_ms.mean()), "p50_ms": float(np.percentile(x_ms, 50)),
            "p95_ms": float(np.percentile(x_ms, 95)), "max_ms": float(x_ms.max())}


def baseline_query_benchmark(n_rays: int = 1024, n_steps: int = 3000, seed: int = 0,
                             body_radius_m: float = 0.0) -> dict[str, dict]:
    """Per case ('corner', 'all_hit'): stats (ms) of the wall ``PlanStep.query_s`` and of the step's
    thread CPU time (``time.thread_time_ns``; insensitive to other processes on shared cores)."""
    rng = np.random.default_rng(seed)
    out = {}
    for case in ("corner", "all_hit"):
        obs = _observations(n_rays, case, rng)
        planner = make_planner("baseline", body=BodyConfig(body_radius_m))
        planner.reset(None, np.array([9.0, 9.0, 9.0]))
        for o in obs:  # warm-up
            planner.step(o)
        wall, cpu = np.empty(n_steps), np.empty(n_steps)
        for i in range(n_steps):
            t0 = time.thread_time_ns()
            wall[i] = planner.step(obs[i % len(obs)]).query_s
            cpu[i] = (time.thread_time_ns() - t0) * 1e-9
        out[case] = {"wall": _stats(wall * 1e3), "cpu": _stats(cpu * 1e3), "n_rays": n_rays,
                     "active_rays": float(np.mean([np.sum(o.ray_distance_m < 2.4) for o in obs]))}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rays", type=int, default=1024)
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--body-radius", type=float, default=0.0, help="m; 0 = the paper's point robot")
    args = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"body radius {args.body_radius} m")
    for case, r in baseline_query_benchmark(args.rays, args.steps, body_radius_m=args.body_radius).items():
        for kind in ("wall", "cpu"):
            s = r[kind]
            print(f"baseline step {case:8s} N={r['n_rays']} active={r['active_rays']:4.0f} {kind:4s}: "
                  f"mean {s['mean_ms']:.3f} ms  p50 {s['p50_ms']:.3f}  p95 {s['p95_ms']:.3f}")

if __name__ == "__main__":
    main()
