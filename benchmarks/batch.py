"""Lockstep batch loop (sim.eval.batch) against the per-episode loop (sim.loop), single thread.

    python -m benchmarks.batch                                   # sb120, baseline and ffn, B = 1, 8, 32
    python -m benchmarks.batch --planners baseline --sizes 1 8 --steps 100
    python -m benchmarks.batch --ray-backend warp --device gpu --sizes 32 1024   # MuJoCo Warp rays, GPU net
    python -m benchmarks.batch --ray-backend warp --device gpu --rmp torch   # ... and the plan on the GPU

Figures only. For each planner and batch size B: B episodes of one sphere_box:120 world (start/goal
pairs drawn by protocol (b)'s geometric rules from ``episode_rng(seed, i)``; reachability is not
checked, no geodesic field is computed), at most ``--steps`` planner steps each, flown once by the
per-episode loop (``fly`` with a prebuilt planner: the shipped engines, the ffn in batch-1 float32
NumPy) and once by ``run_batch`` (the ffn as one float32 torch forward per step). Steps/s counts
planner steps of all episodes over wall time and over process CPU time (on a shared, loaded machine
the CPU figure is the one to compare); the batch's per-step split is sense / plan / act, in ms per
episode-step (CPU).
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMEXPR_NUM_THREADS",
             "VECLIB_MAXIMUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

_ROOT = Path(__file__).resolve().parents[1]
if not __package__:  # run as a file: its own folder would shadow the ``scenes`` package
    sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _ROOT / "benchmarks"]
    sys.path.insert(0, str(_ROOT))

import torch  # noqa: E402

from scenes.sampling import episode_rng, sample_pair  # noqa: E402
from scenes.scene import load_scene  # noqa: E402
from sim.config import resolve_config  # noqa: E402
from sim.episodes import Episode  # noqa: E402
from sim.eval.batch import Lockstep  # noqa: E402
from sim.eval.batch_torch import RMP_BACKENDS  # noqa: E402
from sim.eval.flight import build_planner, fly  # noqa: E402
from sim.sensing.backends import RAY_BACKENDS, TORCH_DEVICES, ray_backend  # noqa: E402


class TimedLockstep(Lockstep):
    """``Lockstep`` with the CPU time of its sense, plan and act phases (s) and episode-steps counted."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.cpu_s = {"sense": 0.0, "plan": 0.0, "act": 0.0}

    def _timed(self, phase: str, fn, *args):
        t0 = time.thread_time()
        out = fn(*args)
        self.cpu_s[phase] += time.thread_time() - t0
        return out

    def sense(self, lanes):
        return self._timed("sense", super().sense, lanes)

    def plan(self, lanes, dist):
        return self._timed("plan", super().plan, lanes, dist)

    def act(self, lanes, accel, k):
        return self._timed("act", super().act, lanes, accel, k)


def episodes_of(world: str, n: int, seed: int) -> list[Episode]:
    """``n`` start/goal pairs (3,) m in one world, by protocol (b)'s geometric rules."""
    scene = load_scene(world)
    return [Episode(scene, i, *sample_pair(scene.esdf, episode_rng(seed, i)), None) for i in range(n)]


def _clocks() -> tuple[float, float]:
    return time.perf_counter(), time.process_time()


def bench_one(planner_name: str, episodes: list[Episode], steps: int, rays: str = "cpu",
              device: str = "cpu", loop_n: int | None = None, rmp: str = "numpy") -> dict:
    """Steps/s of the per-episode loop (over the first ``loop_n`` episodes, default all: its rate
    does not depend on B) and of the batch over ``episodes``; the batch's phase split."""
    cfg = resolve_config([("world.spec", episodes[0].scene.spec.name), ("planner.name", planner_name),
                          ("loop.max_steps", str(steps))])
    planner = build_planner(cfg.planner)
    w0, c0 = _clocks()
    loop_steps = sum(fly(replace(cfg, episode=ep.index), ep, planner=planner).steps
                     for ep in episodes[:loop_n])
    w1, c1 = _clocks()
    batch = TimedLockstep(cfg, episodes, planner, ray_backend(rays, device), device=TORCH_DEVICES[device],
                          rmp=rmp)
    batch_steps = sum(r.steps for r in batch.run())
    w2, c2 = _clocks()
    return {"loop_wall": loop_steps / (w1 - w0), "loop_cpu": loop_steps / (c1 - c0),
            "batch_wall": batch_steps / (w2 - w1), "batch_cpu": batch_steps / (c2 - c1),
            "split_ms": {k: 1e3 * v / batch_steps for k, v in batch.cpu_s.items()},
            "steps": (loop_steps, batch_steps)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.batch", description=__doc__.splitlines()[0])
    ap.add_argument("--world", default="sphere_box:120:0")
    ap.add_argument("--planners", nargs="+", default=["baseline", "ffn"])
    ap.add_argument("--sizes", nargs="+", type=int, default=[1, 8, 32])
    ap.add_argument("--steps", type=int, default=200, help="planner steps per episode at most")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--loop-episodes", type=int, default=None,
                    help="episodes the per-episode loop flies for its rate (default: all B)")
    ap.add_argument("--ray-backend", choices=RAY_BACKENDS, default="cpu", help="the batch loop's rays")
    ap.add_argument("--device", choices=tuple(TORCH_DEVICES), default="cpu",
                    help="where warp rays are cast and the batch loop's network runs")
    ap.add_argument("--rmp", choices=RMP_BACKENDS, default="numpy",
                    help="plan: NumPy on the CPU, or torch on --device (sim.eval.batch_torch)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    episodes = episodes_of(args.world, max(args.sizes), args.seed)
    print(f"{args.world}, <= {args.steps} steps per episode, 1 thread, batch rays {args.ray_backend} on "
          f"{args.device}, plan {args.rmp}; steps/s wall (cpu); "
          f"batch split: CPU ms per episode-step")
    print(f"{'planner':9} {'B':>3} {'loop steps/s':>18} {'batch steps/s':>18} {'x (cpu)':>7}  "
          f"{'sense':>6} {'plan':>6} {'act':>6}")
    for name in args.planners:
        for b in args.sizes:
            r = bench_one(name, episodes[:b], args.steps, args.ray_backend, args.device, args.loop_episodes,
                          args.rmp)
            s = r["split_ms"]
            print(f"{name:9} {b:3d} {r['loop_wall']:8.0f} ({r['loop_cpu']:6.0f})  "
                  f"{r['batch_wall']:8.0f} ({r['batch_cpu']:6.0f})  {r['batch_cpu'] / r['loop_cpu']:6.2f}  "
                  f"{s['sense']:6.3f} {s['plan']:6.3f} {s['act']:6.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
