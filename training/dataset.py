"""The dense training set (rmp_dl ``data_pipeline_config_train/dense.yml``), sharded per world.

Worlds (``training.worlds``): ``sphere_box`` with 50..200 obstacles in steps of 10 and ``planes``
with 25..100 in steps of 5, ``--seeds`` S worlds each (paper: 200); optionally the structured
worlds of issue 12 (``--kinds ...,rooms,corridors,traps``; also ``rooms2``), ``--structured-seeds``
worlds (default S) per count of ``--rooms-counts`` 0..16 step 4 furniture items,
``--corridors-counts`` 0..16 step 4 clutter items, ``--traps-counts`` 1,2,3,4,6,8 traps (a 10 m
hall holds about 4; the rest are skipped). Those three kinds have 16 counts in all, as each paper
kind: at equal seeds they make exactly 1/3 of the worlds. Per world (rmp_dl ``PositionSampler``):

1. a goal uniform in the world's bounds less ``goal_margin_m``; the world is generated with the
   paper's 0.5 m keep-out around it (``scenes.generators.generate(goal_m=...)``);
2. ESDF and geodesic field (``FieldConfig(inflation_m=--inflation)``); the world is kept only if
   >= 0.9 of free space reaches the goal and >= 0.125 of uniform positions are valid (free,
   reachable, defined geodesic direction), else a new goal is tried (``goal_attempts``);
3. for a kept world the clearance field too (``scenes.fields.compute_clearance``,
   ``--clearance-saturation``/``--clearance-min-speed``), and for its first ``samples_per_world``
   valid uniform positions: 1024 Halton rays (CPU ``RaySensor``), x_g - x, the geodesic and the
   clearance direction (each the unit goal vector within 2 voxels of the goal).

World generator seeds are hashed from (kind, n, seed) to at least ``training.worlds.EVAL_SEED_LIMIT``,
so no training world equals an evaluation world ``kind:n:seed`` (whose seeds are small integers).

Shard ``<kind>_<n>_<seed>.npz`` (uncompressed, written tmp -> rename):
``rays`` (K, n) float16 d/L in [0, 1] (or uint8 round(255 d/L)), ``rel_goal_m`` (K, 3) float32,
``label_dir`` (K, 3) float32 unit (geodesic), ``label_dir_clearance`` (K, 3) float32 unit,
``position_m`` (K, 3) float32, ``goal_m`` (3,), ``meta`` (JSON string), ``content_sha256`` (hash of
the arrays). Rejected worlds get K = 0. ``manifest.json``: config, per-world entries, the
train/validation split (by world-key hash) and the dataset hash. Existing shards are skipped, so a
killed run resumes where it stopped. Sets of format v1 have no clearance label.

Reading a built set (``load_manifest``, ``load_split``) needs numpy only: the scene and sensor
modules (MuJoCo, scikit-fmm) are imported where worlds are built, so a GPU box without them trains.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import multiprocessing as mp
import os
import re
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from tqdm import tqdm

from scenes.constants import N_RAYS, RAY_RANGE_M
from scenes.generators import MAX_COUNT
from training.worlds import (  # noqa: F401  (re-exported: training.probe, tests)
    ALL_KINDS,
    KINDS,
    PreparedWorld,
    WorldJob,
    clearance_labels,
    goal_bounds,
    hash_int,
    is_validation,
    labelled_positions,
    prepare_world,
    with_clearance,
    world_jobs,
    world_rays,
    world_seed,
)

if TYPE_CHECKING:
    from training.labels import LabelConfig

MANIFEST = "manifest.json"
FORMAT = "reactive_escape/dense_dataset/v2"   # v2: + label_dir_clearance
FORMAT_V1 = "reactive_escape/dense_dataset/v1"


class DatasetError(ValueError):
    """A built dataset that cannot serve the request; ``str()`` is one line."""


@dataclass(frozen=True)
class DatasetConfig:
    """Everything that determines the dataset's content (its hash covers this dict)."""

    seeds: int = 200                                   # runs_per_number_of_obstacles_densely_sampled
    kinds: tuple[str, ...] = KINDS                     # dense.yml: planes_head + sphere_boxes_head
    sphere_box_counts: tuple[int, ...] = tuple(range(50, 201, 10))   # start 50, stop 210, step 10
    planes_counts: tuple[int, ...] = tuple(range(25, 101, 5))        # start 25, stop 105, step 5
    rooms_counts: tuple[int, ...] = (0, 4, 8, 12, 16)       # furniture items (a floor holds ~15-18)
    rooms2_counts: tuple[int, ...] = (0, 8, 16, 24)         # furniture over two storeys
    corridors_counts: tuple[int, ...] = (0, 4, 8, 12, 16)   # clutter items along the corridors
    traps_counts: tuple[int, ...] = (1, 2, 3, 4, 6, 8)      # traps requested (a hall holds ~4)
    structured_seeds: int | None = None                # worlds per structured count (None: seeds)
    samples_per_world: int = 1024                      # PositionSampler num_samples
    min_fraction_valid: float = 0.125                  # PositionSampler min_fraction_valid
    min_fraction_reachable: float = 0.9                # PositionSampler min_fraction_reachable
    goal_margin_m: float = 0.5                         # start_goal_margin_to_obstacles
    goal_attempts: int = 3                             # goals tried before a world is rejected
    near_goal_m: float = 0.2                           # 2 voxels: label = unit goal vector inside
    inflation_m: float = 0.0                           # geodesic obstacle inflation (dense.yml: 0)
    # Rays as a sphere of this radius sweeps them (planner.sweep.swept_sphere_ranges), the input a
    # planner with BodyConfig(radius_m, for_network=True) hands its network: with inflation_m = the
    # radius, the configuration-space set rmp_dl's dense_inflated.yml trains on (InflationCycler).
    body_radius_m: float = 0.0                         # 0: the sensor's ranges (sixteenth session)
    clearance_saturation_m: float = 0.5                # = scenes.fields.ClearanceFieldConfig defaults
    clearance_min_speed: float = 0.1
    n_rays: int = N_RAYS                               # Halton rays
    max_range_m: float = RAY_RANGE_M                   # L, ray range and scaling
    ray_dtype: str = "float16"                         # 'float16' | 'uint8' (d / L quantised)
    val_fraction: float = 0.1                          # worlds held out, chosen by key hash

    def __post_init__(self) -> None:
        if self.ray_dtype not in ("float16", "uint8"):
            raise ValueError(f"ray_dtype must be float16 or uint8, got {self.ray_dtype!r}")
        if bad := [k for k in self.kinds if k not in ALL_KINDS]:
            raise ValueError(f"unknown world kinds {bad}; expected a subset of {ALL_KINDS}")
        if bad := [(k, n) for k in self.kinds for n in self.counts(k) if not 0 <= n <= MAX_COUNT[k]]:
            raise ValueError(f"obstacle counts out of range (kind, n): {bad}")
        if not 0 < self.min_fraction_valid <= 1:
            raise ValueError("min_fraction_valid must be in (0, 1]")

    def counts(self, kind: str) -> tuple[int, ...]:
        """The obstacle counts of ``kind`` (``<kind>_counts``)."""
        return getattr(self, f"{kind}_counts")

    def seeds_of(self, kind: str) -> int:
        """Worlds per count: ``seeds`` (paper kinds) or ``structured_seeds`` (default ``seeds``)."""
        if kind in KINDS or self.structured_seeds is None:
            return self.seeds
        return self.structured_seeds

    @property
    def candidates_per_world(self) -> int:
        """Uniform positions drawn per world: enough that min_fraction_valid yields the samples."""
        return int(np.ceil(self.samples_per_world / self.min_fraction_valid))

    @property
    def field(self):
        """The ``scenes.fields.FieldConfig`` of the geodesic field (``inflation_m``)."""
        from scenes.fields import FieldConfig

        return FieldConfig(inflation_m=self.inflation_m)

    @property
    def clearance(self):
        """The ``scenes.fields.ClearanceFieldConfig`` of the clearance label."""
        from scenes.fields import ClearanceFieldConfig

        return ClearanceFieldConfig(self.clearance_saturation_m, self.clearance_min_speed)

    def to_dict(self) -> dict:
        """The config as the manifest and the dataset hash hold it; ``body_radius_m`` only when
        set, so that every set built before it keeps its hash."""
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
        if not d["body_radius_m"]:
            del d["body_radius_m"]
        return d


# ---------------------------------------------------------------------------------------------
# One world
# ---------------------------------------------------------------------------------------------

def quantise_rays(rays_m: np.ndarray, cfg: DatasetConfig) -> np.ndarray:
    frac = np.clip(np.nan_to_num(rays_m, nan=cfg.max_range_m, posinf=cfg.max_range_m), 0.0,
                   cfg.max_range_m) / cfg.max_range_m
    if cfg.ray_dtype == "uint8":
        return np.round(frac * 255).astype(np.uint8)
    return frac.astype(np.float16)


def _empty(cfg: DatasetConfig) -> dict:
    dt = np.uint8 if cfg.ray_dtype == "uint8" else np.float16
    v3 = np.zeros((0, 3), np.float32)
    return {"rays": np.zeros((0, cfg.n_rays), dt), "rel_goal_m": v3, "label_dir": v3,
            "label_dir_clearance": v3, "position_m": v3}


def _kept_arrays(prep: PreparedWorld, pts: np.ndarray, label: np.ndarray, cfg: DatasetConfig):
    """(arrays, clearance fallbacks) of a kept world at its valid positions ``pts`` (K, 3)."""
    from scenes.mjcf import compile_world

    prep = with_clearance(prep, cfg)
    label_c, fallback = clearance_labels(prep, pts, label, cfg)
    rays = world_rays(compile_world(prep.world), pts, cfg)
    arrays = {"rays": quantise_rays(rays, cfg), "rel_goal_m": (prep.goal - pts).astype(np.float32),
              "label_dir": label.astype(np.float32), "label_dir_clearance": label_c.astype(np.float32),
              "position_m": pts.astype(np.float32), "goal_m": prep.goal}
    return arrays, fallback


def sample_world(job: WorldJob, cfg: DatasetConfig) -> tuple[dict, dict]:
    """(arrays, meta) of one world; deterministic in (job, cfg). Rejected worlds have K = 0."""
    rng = np.random.default_rng([hash_int(f"goal/{job.key}") % 2**32, 0])
    meta = {"key": job.key, "world_seed": world_seed(job), "status": "rejected", "attempts": []}
    lo, hi = goal_bounds(job, cfg)
    for attempt in range(cfg.goal_attempts):
        goal = rng.uniform(lo, hi, 3)
        try:
            prep = prepare_world(job, cfg, goal)
        except ValueError as e:  # a structured goal the generator cannot keep free
            meta["attempts"].append({"goal_m": goal.tolist(), "error": str(e)})
            continue
        pts, valid, label = labelled_positions(prep, cfg, rng)
        meta["attempts"].append({"goal_m": goal.tolist(), "reachable": prep.reachable,
                                 "valid": float(valid.mean())})
        if prep.reachable >= cfg.min_fraction_reachable and valid.mean() >= cfg.min_fraction_valid:
            keep = np.flatnonzero(valid)[: cfg.samples_per_world]
            arrays, fallback = _kept_arrays(prep, pts[keep], label[keep], cfg)
            meta |= {"status": "ok", "attempt": attempt, "clearance_fallback": fallback,
                     "n_obstacles": prep.world.meta["n_obstacles"]}
            return arrays, meta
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
    if n_jobs <= 1 or not todo:  # nothing to build: no worker pool to start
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


def shard_info(path: Path) -> tuple[int, str, dict]:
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
        k, sha, meta = shard_info(path)
        worlds.append({"key": j.key, "shard": j.shard, "n_samples": k, "status": meta["status"],
                       "split": "val" if j in val_jobs else "train", "sha256": sha})
        h.update(f"{j.shard}:{sha}".encode())
    return publish_manifest(out, FORMAT, cfg.to_dict(), worlds, len(worlds) == len(jobs), h.hexdigest()[:16])


def publish_manifest(out: Path, fmt: str, config: dict, worlds: list[dict], complete: bool,
                     dataset_hash: str) -> dict:
    """Write ``manifest.json`` atomically (held-out fallback applied, sample counts per split)."""
    _ensure_validation(worlds)
    manifest = {"format": fmt, "config": config, "worlds": worlds, "complete": complete,
                "dataset_hash": dataset_hash,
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
    """One split in memory: ``rays`` (M, n) stored dtype (d/L), ``rel_goal_m`` (M, 3) and
    ``label_dir`` (M, 3), the chosen label's directions."""

    rays: np.ndarray
    rel_goal_m: np.ndarray
    label_dir: np.ndarray


def load_manifest(data_dir: str | os.PathLike) -> dict:
    path = Path(data_dir) / MANIFEST
    if not path.is_file():
        raise FileNotFoundError(f"{path} not found: build the dataset with python -m training.dataset")
    return json.loads(path.read_text())


def _label_array(man: dict, data_dir: Path, label: LabelConfig | None) -> str:
    """The shard array of ``label`` (default: the geodesic 'label_dir'); DatasetError if the set
    predates it."""
    name = "label_dir" if label is None else label.array
    if name != "label_dir" and man.get("format") == FORMAT_V1:
        raise DatasetError(f"{data_dir}: dataset format v1 has no '{name}' ({label.kind} label); "
                           "rebuild it with python -m training.dataset")
    return name


def _read_shard(path: Path, name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        if name not in z.files:
            raise DatasetError(f"{path}: no '{name}' array (built before that label); rebuild the "
                               "dataset with python -m training.dataset")
        return z["rays"], z["rel_goal_m"], z[name]


def load_split(data_dir: str | os.PathLike, split: str, progress: bool = True,
               label: LabelConfig | None = None) -> SplitArrays:
    """Concatenate the shards of ``split`` ('train' | 'val') into preallocated arrays, with the
    directions of ``label`` (``training.labels.LabelConfig``; default the geodesic label)."""
    data_dir = Path(data_dir)
    man = load_manifest(data_dir)
    name = _label_array(man, data_dir, label)
    worlds = [w for w in man["worlds"] if w["split"] == split and w["n_samples"] > 0]
    total = sum(w["n_samples"] for w in worlds)
    n = man["config"]["n_rays"]
    dt = np.uint8 if man["config"]["ray_dtype"] == "uint8" else np.float16
    rays = np.empty((total, n), dt)
    goal, lab = np.empty((total, 3), np.float32), np.empty((total, 3), np.float32)
    i = 0
    for w in tqdm(worlds, desc=f"load {split}", unit="shard", disable=not progress):
        k = w["n_samples"]
        rays[i:i + k], goal[i:i + k], lab[i:i + k] = _read_shard(data_dir / w["shard"], name)
        i += k
    return SplitArrays(rays, goal, lab)


RAY_KEYS = ("n_rays", "max_range_m", "ray_dtype")   # what sets read together must agree on


def _dir_list(data_dirs) -> list:
    """One directory or several, as a list."""
    return [data_dirs] if isinstance(data_dirs, (str, os.PathLike)) else list(data_dirs)


def combined_manifest(data_dirs: list[str | os.PathLike]) -> dict:
    """The manifest of several sets read as one (``load_splits``): the first set's, with a hash
    over every set's and each set's hash and config under ``parts``. DatasetError if the sets'
    rays differ (``RAY_KEYS``)."""
    data_dirs = _dir_list(data_dirs)
    mans = [load_manifest(d) for d in data_dirs]
    for d, m in zip(data_dirs[1:], mans[1:], strict=True):
        diff = [k for k in RAY_KEYS if m["config"][k] != mans[0]["config"][k]]
        if diff:
            raise DatasetError(f"{d}: {', '.join(diff)} differ from {data_dirs[0]}'s; sets read "
                               "together must share their rays")
    if len(mans) == 1:
        return mans[0]
    joined = "+".join(m["dataset_hash"] for m in mans)
    return mans[0] | {"dataset_hash": hashlib.sha256(joined.encode()).hexdigest()[:16],
                      "parts": [{"dir": str(d), "dataset_hash": m["dataset_hash"], "format": m["format"],
                                 "n_samples": m["n_samples"]} for d, m in zip(data_dirs, mans, strict=True)]}


def load_splits(data_dirs: list[str | os.PathLike], split: str, progress: bool = True,
                label: LabelConfig | None = None) -> SplitArrays:
    """``load_split`` of each set, concatenated in order (e.g. the dense set and on-policy flights,
    ``training.onpolicy``)."""
    parts = [load_split(d, split, progress, label) for d in _dir_list(data_dirs)]
    if len(parts) == 1:
        return parts[0]
    return SplitArrays(*(np.concatenate(arrays) for arrays in zip(*parts, strict=True)))


# ---------------------------------------------------------------------------------------------
# CLI
# ---------------------------------------------------------------------------------------------

def _ints(text: str) -> tuple[int, ...]:
    """'50:201:10' (range) or '50,60,70' (list)."""
    if ":" in text:
        return tuple(range(*map(int, text.split(":"))))
    return tuple(int(t) for t in text.split(","))


def _kinds(text: str) -> tuple[str, ...]:
    """'sphere_box,planes' or 'sphere_box planes rooms' (commas and/or spaces)."""
    return tuple(k for k in re.split(r"[,\s]+", text) if k)


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="python -m training.dataset", description=__doc__.split("\n")[0])
    d = DatasetConfig()
    p.add_argument("--out", required=True, help="output directory (shards + manifest.json)")
    p.add_argument("--seeds", type=int, required=True, help="worlds per obstacle count (paper: 200)")
    p.add_argument("--structured-seeds", type=int, default=None,
                   help="worlds per structured-kind count (default: --seeds)")
    p.add_argument("--jobs", type=int, default=1, help="worker processes")
    p.add_argument("--samples-per-world", type=int, default=d.samples_per_world)
    p.add_argument("--inflation", type=float, default=d.inflation_m, help="geodesic inflation (m)")
    p.add_argument("--body-radius", type=float, default=d.body_radius_m,
                   help="rays as a sphere of this radius (m) sweeps them (planner.sweep)")
    p.add_argument("--clearance-saturation", type=float, default=d.clearance_saturation_m,
                   help="clearance label: ESDF (m) at which the speed reaches 1")
    p.add_argument("--clearance-min-speed", type=float, default=d.clearance_min_speed,
                   help="clearance label: speed floor near obstacles")
    p.add_argument("--kinds", type=_kinds, default=KINDS, help="comma/space-separated subset of "
                   + ",".join(ALL_KINDS) + " (default " + ",".join(KINDS) + ")")
    for kind in ALL_KINDS:
        p.add_argument(f"--{kind.replace('_', '-')}-counts", type=_ints, default=d.counts(kind),
                       help=f"obstacle counts of {kind}, e.g. 0:17:4 or 1,2,4 "
                            f"(default {','.join(map(str, d.counts(kind)))})")
    p.add_argument("--ray-dtype", choices=("float16", "uint8"), default=d.ray_dtype)
    p.add_argument("--val-fraction", type=float, default=d.val_fraction)
    p.add_argument("--no-progress", action="store_true")
    return p.parse_args(argv)


def config_from_args(a: argparse.Namespace) -> DatasetConfig:
    counts = {f"{k}_counts": tuple(getattr(a, f"{k}_counts")) for k in ALL_KINDS}
    return DatasetConfig(seeds=a.seeds, structured_seeds=a.structured_seeds, kinds=tuple(a.kinds),
                         samples_per_world=a.samples_per_world, inflation_m=a.inflation,
                         body_radius_m=a.body_radius,
                         clearance_saturation_m=a.clearance_saturation,
                         clearance_min_speed=a.clearance_min_speed, ray_dtype=a.ray_dtype,
                         val_fraction=a.val_fraction, **counts)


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
    mix = {k: sum(j.kind == k for j in jobs) for k in cfg.kinds}
    print("worlds: " + ", ".join(f"{k} {v}" for k, v in mix.items()) + f" = {len(jobs)}", flush=True)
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
