"""What the contact hulls cost the sensor's model: compile time and 1024-ray reads, without hulls
(``Scene.model``, what rays and the point mass use) and with them (``Scene.mj_spec()``, the
quadrotor's scene, which the sensor also used before hulls became lazy).

    SCAN_DATA_DIR=../shared/data python -m benchmarks.scene_hulls --world fr079

Figures only; wall time on whatever machine runs it. Loads (or builds) the scene and its hulls.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from scenes.scene import Scene, load_scene
from sim.sensing.rays import RaySensor


def _time(fn, n: int = 1) -> tuple[object, float]:
    t0 = time.perf_counter()
    for _ in range(n):
        out = fn()
    return out, (time.perf_counter() - t0) / n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--world", default="fr079")
    ap.add_argument("--reads", type=int, default=20, help="sensor reads per model")
    args = ap.parse_args(argv)
    scene = load_scene(args.world)
    hulls, load_s = _time(lambda: scene.hulls)
    print(f"{args.world}: {len(hulls)} hulls (loaded or built in {load_s:.1f} s)")
    centre = 0.5 * (np.asarray(scene.world.bounds_min_m) + np.asarray(scene.world.bounds_max_m))
    for name, compile_fn in (("without hulls (Scene.model)", lambda: Scene.model.func(scene)),  # uncached
                             ("with hulls (mj_spec)", lambda: scene.mj_spec().compile())):
        model, compile_s = _time(compile_fn)
        sensor = RaySensor(model)
        _, read_s = _time(lambda s=sensor: s.read(centre), args.reads)
        print(f"  {name:28s} ngeom {model.ngeom:6d}  compile {compile_s:6.2f} s  "
              f"read {1e3 * read_s:6.1f} ms per 1024 rays (from the bounds' centre)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
