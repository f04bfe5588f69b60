"""Scene build timings: cold build, cached load, ESDF and FMM (geodesic) per world. Figures only.

    python -m benchmarks.scenes [--worlds sb120 planes:50:0 bundlefusion_apt0] [--data-dir D]

Every world is built into a fresh temporary ``SCENE_CACHE_DIR``, so "cold" really is cold. The
geodesic field goes to ``scenes.summary.representative_goal``. Scanned worlds need their raw data
(``--data-dir`` or ``$SCAN_DATA_DIR``) and the scan pipeline; without either they are skipped with a
message. Targets: generated worlds cold + FMM < 5 s; a cached scan < 3 s.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib.util
import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

if not __package__:  # run as a file: its own folder would shadow the ``scenes`` package
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

from scenes.fields import compute_esdf  # noqa: E402
from scenes.registry import parse_world_spec  # noqa: E402
from scenes.scene import load_scene  # noqa: E402
from scenes.summary import representative_goal  # noqa: E402

DEFAULT_WORLDS = ("sb120", "planes:50:0", "bundlefusion_apt0")
SCAN_MODULES = ("scenes.scans.pipeline", "scenes.decompose")


@dataclass(frozen=True)
class Stage:
    """Wall-clock and this process's CPU seconds of one stage (CPU time is robust to shared cores)."""

    wall_s: float
    cpu_s: float

    def __add__(self, other: Stage) -> Stage:
        return Stage(self.wall_s + other.wall_s, self.cpu_s + other.cpu_s)

    def __str__(self) -> str:
        return f"{self.wall_s:.2f} ({self.cpu_s:.2f})"


@dataclass(frozen=True)
class Timing:
    """Stages of one world; ``cells`` is the field grid's cell count."""

    world: str
    cells: int
    cold_build: Stage       # load_scene into an empty cache: world, hulls, ESDF, cache write
    fmm: Stage              # one geodesic field
    cached_load: Stage      # load_scene from the cache just written (nan if it missed)
    esdf: Stage             # compute_esdf alone, on the built world


@contextlib.contextmanager
def fresh_cache_dir():
    """A temporary, empty ``SCENE_CACHE_DIR`` for the duration of the block."""
    old = os.environ.get("SCENE_CACHE_DIR")
    with tempfile.TemporaryDirectory(prefix="scene_bench_") as d:
        os.environ["SCENE_CACHE_DIR"] = d
        try:
            yield Path(d)
        finally:
            if old is None:
                os.environ.pop("SCENE_CACHE_DIR")
            else:
                os.environ["SCENE_CACHE_DIR"] = old


def _timed(fn):
    t0, c0 = time.perf_counter(), time.process_time()
    out = fn()
    return out, Stage(time.perf_counter() - t0, time.process_time() - c0)


def bench_world(world: str, data_dir: str | None) -> Timing:
    """Time every stage of one world (see ``Timing``)."""
    with fresh_cache_dir():
        scene, cold = _timed(lambda: load_scene(world, data_dir=data_dir, progress=True))
        goal = representative_goal(scene)
        _, fmm = _timed(lambda: scene.geodesic(goal))
        cached_scene, cached = _timed(lambda: load_scene(world, data_dir=data_dir))
        cached = cached if cached_scene.from_cache else Stage(float("nan"), float("nan"))  # missed
        _, esdf = _timed(lambda: compute_esdf(scene.world, scene.field_cfg))
    return Timing(scene.spec.name, int(scene.esdf.distance_m.size), cold, fmm, cached, esdf)


def scan_skip_reason(world: str, data_dir: str | None) -> str | None:
    """Why a scanned world cannot be benchmarked here, or None if it can be tried."""
    missing = [m for m in SCAN_MODULES if importlib.util.find_spec(m) is None]
    if missing:
        return f"scan pipeline not available yet ({', '.join(missing)} missing)"
    if data_dir is None and not os.environ.get("SCAN_DATA_DIR"):
        return "no scan data: pass --data-dir or set SCAN_DATA_DIR"
    return None


def format_table(rows: list[Timing]) -> str:
    """Seconds as ``wall (cpu)``."""
    cols = ("cold build", "FMM", "cold+FMM", "cached", "ESDF")
    head = f"{'world':<18} {'cells':>8} " + " ".join(f"{c:>13}" for c in cols)
    lines = ["seconds: wall (CPU of this process)", head, "-" * len(head)]
    for r in rows:
        stages = (r.cold_build, r.fmm, r.cold_build + r.fmm, r.cached_load, r.esdf)
        lines.append(f"{r.world:<18} {r.cells:>8d} " + " ".join(f"{str(s):>13}" for s in stages))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks.scenes", description=__doc__.splitlines()[0])
    p.add_argument("--worlds", nargs="+", default=list(DEFAULT_WORLDS))
    p.add_argument("--data-dir", default=None, help="raw scan data directory (default $SCAN_DATA_DIR)")
    args = p.parse_args(argv)
    rows = []
    for world in args.worlds:
        reason = None if parse_world_spec(world).is_generated else scan_skip_reason(world, args.data_dir)
        if reason is None:
            try:
                rows.append(bench_world(world, args.data_dir))
            except (ValueError, FileNotFoundError) as e:  # ScanDataError included
                reason = " ".join(str(e).split())
        if reason is not None:
            print(f"skip {world}: {reason}", file=sys.stderr)
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
