"""How tightly the CoACD hulls keep to a scan's mesh, for other decomposition settings (issue 14).

    python results/fidelity/coacd_sweep.py WORLD [KEY=VALUE[,KEY=VALUE...] ...] > FILE.md

Loads WORLD's scene (cached; set SCAN_DATA_DIR for a scan), prints the hull over-fill of its cached
hulls (``scenes.hullcheck.hull_overfill``: the hull volume in observed free space more than 0.05 m from
the mesh), then re-decomposes the world's meshes serially with each given ``DecomposeConfig``
override set (``scenes.decompose``) and prints the same for each, with the hull count and the time.
Nothing is written to the cache. The twelfth session ran it on sun3d with the old defaults cached:
``sun3d threshold=0.12 preprocess_resolution=40 threshold=0.05,preprocess_resolution=40
threshold=0.08,preprocess_resolution=40`` (the last with another job beside it: its time is not
comparable), and made ``threshold=0.05,preprocess_resolution=40`` the default.
"""

from __future__ import annotations

import sys
import time
import types
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from scenes.decompose import DecomposeConfig, convex_decompose  # noqa: E402
from scenes.hullcheck import SurfaceDistance, hull_overfill  # noqa: E402
from scenes.scene import load_scene  # noqa: E402


def overrides(arg: str) -> DecomposeConfig:
    """``threshold=0.05,preprocess_resolution=40`` -> that ``DecomposeConfig`` (serial)."""
    base = DecomposeConfig(workers=1)
    kw = dict(kv.split("=", 1) for kv in arg.split(","))
    return replace(base, **{k: type(getattr(base, k))(v) for k, v in kw.items()})


def main() -> int:
    scene = load_scene(sys.argv[1])
    surface = SurfaceDistance(scene.world.meshes)
    print("| hulls | setting | count | volume (m^3) | over-fill > 0.05 m | decomposition (s) |\n"
          "|---|---|---|---|---|---|")
    fill = hull_overfill(scene, surface)
    print(f"| cached | {DecomposeConfig()} | {fill.n_hulls} | {fill.hull_volume_m3:.2f} | "
          f"{100 * fill.fraction:.2f} % | – |", flush=True)
    for arg in sys.argv[2:]:
        t = time.time()
        hulls = tuple(h for m in scene.world.meshes for h in convex_decompose(m, overrides(arg), progress=False))
        fill = hull_overfill(types.SimpleNamespace(hulls=hulls, esdf=scene.esdf), surface)
        print(f"| rebuilt | {arg} | {fill.n_hulls} | {fill.hull_volume_m3:.2f} | {100 * fill.fraction:.2f} % | "
              f"{time.time() - t:.0f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
