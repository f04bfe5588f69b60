"""The dense training set (rmp_dl ``data_pipeline_config_train/dense.yml``), sharded per world.

Worlds: ``sphere_box`` with 50..200 obstacles in steps of 10 and ``planes`` with 25..100 in steps
of 5, ``--seeds`` S worlds each (paper: 200). Per world (rmp_dl ``PositionSampler``):

1. a goal uniform in the world limits less ``goal_margin_m``; the world is generated with the
   paper's 0.5 m keep-out around it (``scenes.generators.generate(goal_m=...)``);
2. ESDF and geodesic field (``FieldConfig(inflation_m=--inflation)``); the world is kept only if
   >= 0.9 of free space reaches the goal and >= 0.125 of uniform positions are valid (free,
   reachable, defined geodesic direction), else a new goal is tried (``goal_attempts``);
3. the first ``samples_per_world`` valid uniform positions: 1024 Halton rays (CPU ``RaySensor``),
   x_g - x, and the geodesic direction (the unit goal vector within 2 voxels of the goal).

World generator seeds are hashed from (kind, n, seed), so no training world equals an evaluation
world ``kind:n:seed`` with a small integer seed.

Shard ``<kind>_<n>_<seed>.npz`` (uncompressed, written tmp -> rename):
``rays`` (K, n) float16 d/L in [0, 1] (or uint8 round(255 d/L)), ``rel_goal_m`` (K, 3) float32,
``label_dir`` (K, 3) float32 unit, ``position_m`` (K, 3) float32, ``goal_m`` (3,),
``meta`` (JSON string), ``content_sha256`` (hash of the arrays). Rejected worlds get K = 0.
``manifest.json``: config, per-world entries, the train/validation split (by world-key hash) and
the dataset hash. Existing shards are skipped, so a killed run resumes where it stopped.

Reading a built set (``load_manifest``, ``load_split``) needs numpy only: the scene and sensor
modules (MuJoCo, scikit-fmm) are imported where worlds are built, so a GPU box without them trains.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

KINDS = ("sphere_box", "planes")
MANIFEST = "manifest.json"
FORMAT = "reactive_escape/dense_dataset/v1"


@dataclass(frozen=True)
class DatasetConfig:
    """Everything that determines the dataset's content (its hash covers this dict)."""

    seeds: int = 200                                   # runs_per_number_of_obstacles_densely_sampled
    kinds: tuple[str, ...] = KINDS                     # dense.yml: planes_head + sphere_boxes_head
    sphere_box_counts: tuple[int, ...] = tuple(range(50, 201, 10))   # start 50, stop 210, step 10
    planes_counts: tuple[int, ...] = tuple(range(25, 101, 5))        # start 25, stop 105, step 5
    samples_per_world: int = 1024                      # PositionSampler num_samples
    min_fraction_valid: float = 0.125                  # PositionSampler min_fraction_valid
    min_fraction_reachable: float = 0.9                # PositionSampler min_fraction_reachable
    goal_margin_m: float = 0.5                         # start_goal_margin_to_obstacles
    goal_attempts: int = 3                             # goals tried before a world is rejected
    near_goal_m: float = 0.2                           # 2 voxels: label = unit goal vector inside
    inflation_m: float = 0.0                           # geodesic obstacle inflation (dense.yml: 0)
    n_rays: int = 1024                                 # Halton rays
    max_range_m: float = 10.0                          # L, ray range and scaling
    ray_dtype: str = "float16"                         # 'float16' | 'uint8' (d / L quantised)
    val_fraction: float = 0.1                          # worlds held out, chosen by key hash

    def __post_init__(self) -> None:
        if self.ray_dtype not in ("float16", "uint8"):
            raise ValueError(f"ray_dtype must be float16 or uint8, got {self.ray_dtype!r}")
        if bad := [k for k in self.kinds if k not in KINDS]:
            raise ValueError(f"unknown world kinds {bad}; expected a subset of {KINDS}")
        if not 0 < self.min_fraction_valid <= 1:
            raise ValueError("min_fraction_valid must be in (0, 1]")

    @property
    def candidates_per_world(self) -> int:
        """Uniform positions drawn per world: enough that min_fraction_valid yields the samples."""
        return int(np.ceil(self.samples_per_world / self.min_fraction_valid))

    @property
    def field(self):
        """The ``scenes.fields.FieldConfig`` of the geodesic field (``inflation_m``)."""
        from scenes.fields import FieldConfig

        return FieldConfig(inflation_m=self.inflation_m)

    def to_dict(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


class WorldJob(NamedTuple):
    kind: str
    n: int
    seed: int

    @property
    def key(self) -> str:
        return f"{self.kind}:{self.n}:{self.seed}"

    @property
    def shard(self) -> str:
        return f"{self.kind}_{self.n:03d}_{self.seed:04d}.npz"


def _hash_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def world_seed(job: WorldJob) -> int:
    """The generator seed of a dataset world, hashed from (kind, n, seed)."""
    return _hash_int(f"dense/{job.key}") % (2**31)


def is_validation(job: WorldJob, val_fraction: float) -> bool:
    return _hash_int(f"split/{job.key}") / 2**64 < val_fraction


def world_jobs(cfg: DatasetConfig) -> list[WorldJob]:
    counts = {"sphere_box": cfg.sphere_box_counts, "planes": cfg.planes_counts}
    return [WorldJob(k, n, s) for k in cfg.kinds for n in counts[k] for s in range(cfg.seeds)]


# ---------------------------------------------------------------------------------------------
# One world
# ---------------------------------------------------------------------------------------------

class PreparedWorld(NamedTuple):
    """A world ready for labelling: its ESDF, the geodesic field to ``goal`` (3,) m, reachable fraction."""

    world: object
    esdf: object
    geo: object
    goal: np.ndarray
    reachable: float


def _prepare(job: WorldJob, cfg: DatasetConfig, rng: np.random.Generator) -> PreparedWorld:
    from scenes.fields import compute_esdf, compute_geodesic, reachable_fraction
    from scenes.generators import DEFAULT_GENERATOR as gen
    from scenes.generators import generate

    goal = rng.uniform(gen.limits_min_m + cfg.goal_margin_m, gen.limits_max_m - cfg.goal_margin_m, 3)
    world = generate(job.kind, job.n, world_seed(job), goal_m=goal)
    esdf = compute_esdf(world, cfg.field)
    geo = compute_geodesic(esdf, goal, cfg.field)
    return PreparedWorld(world, esdf, geo, goal, reachable_fraction(esdf, geo))


def labelled_positions(p: PreparedWorld, cfg: DatasetConfig, rng: np.random.Generator):
    """Uniform candidates (C, 3), their validity (C,) and label directions (C, 3)."""
    lo = np.asarray(p.world.bounds_min_m) + p.esdf.grid.voxel_m
    hi = np.asarray(p.world.bounds_max_m) - p.esdf.grid.voxel_m
    pts = rng.uniform(lo, hi, (cfg.candidates_per_world, 3))
    to_goal = p.goal - pts
    dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
    near = dist[:, 0] < cfg.near_goal_m
    label = np.where(near[:, None], to_goal / np.maximum(dist, 1e-9), p.geo.direction_at(pts))
    valid = ((p.esdf(pts) > cfg.inflation_m) & np.isfinite(p.geo.distance(pts))
             & (np.linalg.norm(label, axis=1) > 0.5))
    return pts, valid, label


def cast_rays(model, positions_m: np.ndarray, cfg: DatasetConfig) -> np.ndarray:
    """Ray distances (K, n) in metres from the CPU ``RaySensor`` at each position (K, 3)."""
    from sim.sensing.rays import RaySensor, SensorConfig

    sensor = RaySensor(model, SensorConfig(n_rays=cfg.n_rays, max_range_m=cfg.max_range_m))
    return np.stack([np.asarray(sensor.read(x).distance_m, np.float64) for x in positions_m])


def quantise_rays(rays_m: np.ndarray, cfg: DatasetConfig) -> np.ndarray:
    frac = np.clip(np.nan_to_num(rays_m, nan=cfg.max_range_m, posinf=cfg.max_range_m), 0.0,
                   cfg.max_range_m) / cfg.max_range_m
    if cfg.ray_dtype == "uint8":
        return np.round(frac * 255).astype(np.uint8)
    return frac.astype(np.float16)


def ray_fraction(stored: np.ndarray) -> np.ndarray:
    """Stored rays -> d / L as float32 (inverse of ``quantise_rays``)."""
    if stored.dtype == np.uint8:
        return stored.astype(np.float32) / 255.0
    return stored.astype(np.float32)


def _empty(cfg: DatasetConfig) -> dict:
    dt = np.uint8 if cfg.ray_dtype == "uint8" else np.float16
    return {"rays": np.zeros((0, cfg.n_rays), dt), "rel_goal_m": np.zeros((0, 3), np.float32),
            "label_dir": np.zeros((0, 3), np.float32), "position_m": np.zeros((0, 3), np.float32)}


def sample_world(job: WorldJob, cfg: DatasetConfig) -> tuple[dict, dict]:
    """(arrays, meta) of one world; deterministic in (job, cfg). Rejected worlds have K = 0."""
    from scenes.mjcf import compile_world

    rng = np.random.default_rng([_hash_int(f"goal/{job.key}") % 2**32, 0])
    meta = {"key": job.key, "world_seed": world_seed(job), "status": "rejected", "attempts": []}
    for attempt in range(cfg.goal_attempts):
        prep = _prepare(job, cfg, rng)
        pts, valid, label = labelled_positions(prep, cfg, rng)
        meta["attempts"].append({"goal_m": prep.goal.tolist(), "reachable": prep.reachable,
                                 "valid": float(valid.mean())})
        if prep.reachable >= cfg.min_fraction_reachable and valid.mean() >= cfg.min_fraction_valid:
            keep = np.flatnonzero(valid)[: cfg.samples_per_world]
            rays = cast_rays(compile_world(prep.world), pts[keep], cfg)
            meta |= {"status": "ok", "attempt": attempt, "n_obstacles": prep.world.meta["n_obstacles"]}
            arrays = {"rays": quantise_rays(rays, cfg),
                      "rel_goal_m": (prep.goal - pts[keep]).astype(np.float32),
                      "label_dir": label[keep].astype(np.float32),
                      "position_m": pts[keep].astype(np.float32)}
            return arrays | {"goal_m": prep.goal}, meta
    return _empty(cfg) | {"goal_m": np.zeros(3)}, meta


def content_hash(arrays: dict) -> str:
    h = hashlib.sha256()
    for k in sorted(arrays):
        a = np.ascontiguousarray(arrays[k])
        h.update(f"{k}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def write_shard(path: Path, arrays: dict, meta: dict) -> None:
    """Atomic write: a killed run never leaves a partial shard under its final name."""
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        np.savez(f, **arrays, meta=np.array(json.dumps(meta, sort_keys=True)),
                 content_sha256=np.array(content_hash(arrays)))
    os.replace(tmp, path)


def _build_one(args: tuple[WorldJob, DatasetConfig, str]) -> tuple[str, int, float]:
    job, cfg, out = args
    t0 = time.perf_counter()
    arrays, meta = sample_world(job, cfg)
    write_shard(Path(out) / job.shard, arrays, meta)
    return job.shard, len(arrays["rays"]), time.perf_counter() - t0


# ---------------------------------------------------------------------------------------------
# The whole set
# ---------------------------------------------------------------------------------------------

@dataclass
class BuildStats:
    worlds_built: int = 0
    worlds_skipped: int = 0
    samples: int = 0
    seconds: float = 0.0
    shards: list[str] = field(default_factory=list)

    @property
    def samples_per_s(self) -> float:
        return self.samples / max(self.seconds, 1e-9)


def build_shards(out: Path, cfg: DatasetConfig, jobs: list[WorldJob], n_jobs: int = 1,
                 progress: bool = True) -> BuildStats:
    """Build every missing shard of ``jobs`` under ``out`` with ``n_jobs`` worker processes."""
    out.mkdir(parents=True, exist_ok=True)
    for stale in out.glob("*.npz.tmp*"):
        stale.unlink()
    todo = [j for j in jobs if not (out / j.shard).is_file()]
    stats = BuildStats(worlds_skipped=len(jobs) - len(todo))
    t0 = time.perf_counter()
    bar = tqdm(total=len(todo), desc="worlds", unit="world", disable=not progress)
    work = [(j, cfg, str(out)) for j in todo]
    if n_jobs <= 1:
        results = map(_build_one, work)
        _collect(results, stats, bar)
    else:
        ctx = mp.get_context("forkserver" if sys.platform.startswith("linux") else "spawn")
        with ctx.Pool(n_jobs, maxtasksperchild=32) as pool:
            _collect(pool.imap_unordered(_build_one, work), stats, bar)
    bar.close()
    stats.seconds = time.perf_counter() - t0
    return stats


def _collect(results, stats: BuildStats, bar) -> None:
    for shard, k, _ in results:
        stats.worlds_built += 1
        stats.samples += k
        stats.shards.append(shard)
        bar.update(1)
        bar.set_postfix(samples=stats.samples)


def _shard_info(path: Path) -> tuple[int, str, dict]:
    with np.load(path, allow_pickle=False) as z:
        return int(z["rays"].shape[0]), str(z["content_sha256"]), json.loads(str(z["meta"]))


def write_manifest(out: Path, cfg: DatasetConfig, jobs: list[WorldJob]) -> dict:
    """Scan the shards of ``jobs``; write ``manifest.json`` with the split and the dataset hash."""
    worlds, h = [], hashlib.sha256(json.dumps(cfg.to_dict(), sort_keys=True).encode())
    val_jobs = {j for j in jobs if is_validation(j, cfg.val_fraction)}
    for j in sorted(jobs):
        path = out / j.shard
        if not path.is_file():
            continue
        k, sha, meta = _shard_info(path)
        worlds.append({"key": j.key, "shard": j.shard, "n_samples": k, "status": meta["status"],
                       "split": "val" if j in val_jobs else "train", "sha256": sha})
        h.update(f"{j.shard}:{sha}".encode())
    _ensure_validation(worlds)
    manifest = {"format": FORMAT, "config": cfg.to_dict(), "worlds": worlds,
                "complete": len(worlds) == len(jobs), "dataset_hash": h.hexdigest()[:16],
                "n_samples": {s: sum(w["n_samples"] for w in worlds if w["split"] == s)
                              for s in ("train", "val")}}
    tmp = out / (MANIFEST + ".tmp")
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, out / MANIFEST)
    return manifest


def _ensure_validation(worlds: list[dict]) -> None:
    """Tiny sets: if the hash split left no kept validation world, hold out the last kept one."""
    kept = [w for w in worlds if w["n_samples"] > 0]
    if len(kept) >= 2 and not any(w["split"] == "val" for w in kept):
        kept[-1]["split"] = "val"


class SplitArrays(NamedTuple):
    """One split in memory: ``rays`` (M, n) stored dtype (d/L), ``rel_goal_m``/``label_dir`` (M, 3)."""

    rays: np.ndarray
    rel_goal_m: np.ndarray
    label_dir: np.ndarray


def load_manifest(data_dir: str | os.PathLike) -> dict:
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: build the dataset with python -m training.dataset")
    return json.loads(path.read_text())


def load_split(data_dir: str | os.PathLike, split: str, progress: bool = True) -> SplitArrays:
    """Concatenate the shards of ``split`` ('train' | 'val') into preallocated arrays."""
    data_dir = Path(data_dir)
    man = load_manifest(data_dir)
    worlds = [w for w in man["worlds"] if w["split"] == split and w["n_samples"] > 0]
    total = sum(w["n_samples"] for w in worlds)
    n = man["config"]["n_rays"]
    dt = np.uint8 if man["config"]["ray_dtype"] == "uint8" else np.float16
    rays = np.empty((total, n), dt)
    goal, label = np.empty((total, 3), np.float32), np.empty((total, 3), np.float32)
    i = 0
    for w in tqdm(worlds, desc=f"load {split}", unit="shard", disable=not progress):
        with np.load(data_dir / w["shard"], allow_pickle=False) as z:
            k = w["n_samples"]
            rays[i:i + k], goal[i:i + k], label[i:i + k] = z["rays"], z["rel_goal_m"], z["label_dir"]
            i += k
    return SplitArrays(rays, goal, label)


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------

def _ints(text: str) -> tuple[int, ...]:
    """'50:201:10' (range) or '50,60,70' (list)."""
    if ":" in text:
        return tuple(range(*map(int, text.split(":"))))
    return tuple(int(t) for t in text.split(","))


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m training.dataset", description=__doc__.split("\n")[0])
    d = DatasetConfig()
    p.add_argument("--out", required=True, help="output directory (shards + manifest.json)")
    p.add_argument("--seeds", type=int, required=True, help="worlds per obstacle count (paper: 200)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--samples-per-world", type=int, default=d.samples_per_world)
    p.add_argument("--inflation", type=float, default=d.inflation_m, help="geodesic inflation (m)")
    p.add_argument("--kinds", default=",".join(KINDS), help="comma-separated subset of " + ",".join(KINDS))
    p.add_argument("--sphere-box-counts", type=_ints, default=d.sphere_box_counts, help="e.g. 50:201:10")
    p.add_argument("--planes-counts", type=_ints, default=d.planes_counts, help="e.g. 25:101:5")
    p.add_argument("--ray-dtype", choices=("float16", "uint8"), default=d.ray_dtype)
    p.add_argument("--val-fraction", type=float, default=d.val_fraction)
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def config_from_args(a: argparse.Namespace) -> DatasetConfig:
    return DatasetConfig(seeds=a.seeds, kinds=tuple(k for k in a.kinds.split(",") if k),
                         sphere_box_counts=tuple(a.sphere_box_counts),
                         planes_counts=tuple(a.planes_counts), samples_per_world=a.samples_per_world,
                         inflation_m=a.inflation, ray_dtype=a.ray_dtype, val_fraction=a.val_fraction)


def main(argv=None) -> int:
    a = parse_args(argv)
    try:
        cfg = config_from_args(a)
    except ValueError as e:
        raise SystemExit(str(e)) from e
    out = Path(a.out)
    old = out / MANIFEST
    if old.is_file() and json.loads(old.read_text())["config"] != cfg.to_dict():
        raise SystemExit(f"{out} holds a dataset with another config; use a new --out")
    jobs = world_jobs(cfg)
    stats = build_shards(out, cfg, jobs, a.jobs, progress=not a.no_progress)
    man = write_manifest(out, cfg, jobs)
    print(f"built {stats.worlds_built} worlds ({stats.worlds_skipped} already present), "
          f"{stats.samples} samples in {stats.seconds:.1f} s = {stats.samples_per_s:.1f} samples/s "
          f"with {a.jobs} jobs")
    kept = sum(w["n_samples"] > 0 for w in man["worlds"])
    print(f"manifest: {kept}/{len(man['worlds'])} worlds kept, train {man['n_samples']['train']} / "
          f"val {man['n_samples']['val']} samples, hash {man['dataset_hash']}, complete={man['complete']}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
