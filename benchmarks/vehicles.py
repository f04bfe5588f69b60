"""Vehicle speed: planner periods (0.04 s) simulated per wall-clock second, single thread, in sb120.

``python -m benchmarks.vehicles [--world sb120] [--steps 500]``. Both vehicles fly the same
gentle commands (random +-2 m/s^2 pulled back to a start with >= 1 m clearance), so the point mass
pays its rays + ESDF lookup per period and the quadrotor its 20 physics/control substeps.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

if not __package__:  # run as a file: its own folder would shadow the ``scenes`` package
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from scenes.scene import Scene, load_scene  # noqa: E402
from sim.vehicles import VEHICLE_KINDS, make_vehicle  # noqa: E402


def free_start(scene: Scene, clearance_m: float = 1.0) -> np.ndarray:
    """The free ESDF cell (3,) m nearest the world centre with at least ``clearance_m``."""
    centers = scene.esdf.grid.centers().reshape(-1, 3)
    free = centers[scene.esdf.distance_m.ravel() >= clearance_m]
    mid = 0.5 * (np.asarray(scene.world.bounds_min_m) + np.asarray(scene.world.bounds_max_m))
    return free[np.argmin(np.linalg.norm(free - mid, axis=1))]


def commands(n: int, start_m: np.ndarray, seed: int = 0):
    """A command generator: random +-2 m/s^2 plus a pull back to ``start_m`` (closed on the state)."""
    rng = np.random.default_rng(seed)
    noise = rng.uniform(-2.0, 2.0, (n, 3))
    return lambda k, s: np.clip(noise[k] - 2.0 * (s.position_m - start_m) - 2.0 * s.velocity_mps, -3, 3)


def steps_per_second(kind: str, scene: Scene, start_m: np.ndarray, n: int) -> tuple[float, int]:
    """(planner periods per second, collisions seen) for ``n`` periods of ``kind``."""
    vehicle = make_vehicle(kind, scene)
    state = vehicle.reset(start_m)
    cmd, hits = commands(n, start_m), 0
    t0 = time.perf_counter()
    for k in range(n):
        state = vehicle.step(cmd(k, state))
        hits += int(state.collided)
    return n / (time.perf_counter() - t0), hits


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="sb120")
    ap.add_argument("--steps", type=int, default=500)
    args = ap.parse_args()
    scene = load_scene(args.world)
    start = free_start(scene)
    print(f"world {scene.spec.name}: {scene.model.ngeom} geoms, start {np.round(start, 2).tolist()}")
    for kind in VEHICLE_KINDS:
        rate, hits = steps_per_second(kind, scene, start, args.steps)
        print(f"{kind:10s} {rate:9.0f} steps/s  ({rate * 0.04:7.1f}x real time, {hits} collided periods)")


if __name__ == "__main__":
    main()
