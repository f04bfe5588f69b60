"""Build or load a ``Scene``: world, collision hulls, compiled MuJoCo model and ESDF, cached.

Scenes are cached under ``$SCENE_CACHE_DIR`` (default ``<repo>/.cache/scenes``), keyed by a hash of
the world spec, the build parameters and the source code of the ``scenes`` package, so a changed
pipeline never serves a stale scene. A cached scan loads in seconds.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import shutil
import time
from dataclasses import asdict, dataclass, field
from functools import cached_property
from pathlib import Path

import mujoco
import numpy as np

from scenes.fields import (
    DEFAULT_FIELD,
    Esdf,
    FieldConfig,
    GeodesicField,
    Grid,
    compute_esdf,
    compute_geodesic,
)
from scenes.mjcf import build_spec, world_from_model
from scenes.registry import WorldSpec, generated_world, parse_world_spec
from scenes.world import TriMesh, VoxelGrid, World

_PKG_DIR = Path(__file__).resolve().parent
MESH_VOXEL_M = 0.05  # voxel size used to derive occupancy from a user-supplied mesh


@dataclass(frozen=True, eq=False)
class Scene:
    """A built world: ``world``, its CoACD ``hulls`` (scans only), ``esdf`` and MuJoCo model."""

    spec: WorldSpec
    world: World
    hulls: tuple[TriMesh, ...]
    esdf: Esdf
    cache_path: Path | None = None
    build_s: float = 0.0
    from_cache: bool = False
    field_cfg: FieldConfig = field(default=DEFAULT_FIELD)

    def mj_spec(self) -> mujoco.MjSpec:
        """A fresh ``MjSpec`` of the scene, to which a vehicle can be added."""
        return build_spec(self.world, self.hulls)

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The compiled scene without a vehicle (for sensing and collision checks)."""
        return self.mj_spec().compile()

    def geodesic(self, goal_m) -> GeodesicField:
        """Geodesic field to ``goal_m`` (privileged: expert and training only)."""
        return compute_geodesic(self.esdf, goal_m, self.field_cfg)


def cache_root() -> Path:
    return Path(os.environ.get("SCENE_CACHE_DIR", _PKG_DIR.parent / ".cache" / "scenes"))


_NOT_IN_BUILD = ("build.py", "show.py", "__main__.py")  # CLIs: they read scenes, never shape them


_SCAN_ONLY = ("scans/", "decompose.py")  # sources that only scanned worlds depend on


def code_version(scan: bool = True) -> str:
    """Hash of the ``scenes`` sources that take part in building a scene (scan code only if ``scan``)."""
    h = hashlib.sha256()
    for p in sorted(q for q in _PKG_DIR.rglob("*.py") if q.name not in _NOT_IN_BUILD):
        if not scan and p.relative_to(_PKG_DIR).as_posix().startswith(_SCAN_ONLY):
            continue
        h.update(p.relative_to(_PKG_DIR).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:12]


def source_fingerprint(spec: WorldSpec) -> str | None:
    """What a path-based world was built from: a file's content hash, or a folder's file listing with
    sizes and mtimes, so an edited mesh/MJCF/scan is rebuilt. None for generated and named worlds."""
    if not spec.path:
        return None
    p = Path(spec.path)
    if p.is_file():
        return hashlib.sha256(p.read_bytes()).hexdigest()[:16]
    listing = sorted((f.relative_to(p).as_posix(), f.stat().st_size, f.stat().st_mtime_ns)
                     for f in p.rglob("*") if f.is_file())
    return hashlib.sha256(json.dumps(listing).encode()).hexdigest()[:16]


def _cache_key(spec: WorldSpec, params: dict) -> str:
    code = code_version(scan=spec.kind == "scan")
    blob = json.dumps({"spec": asdict(spec), "params": params, "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _save(path: Path, world: World, hulls: tuple[TriMesh, ...], esdf: Esdf, spec: mujoco.MjSpec) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.mkdir(parents=True, exist_ok=True)
    with gzip.open(tmp / "world.json.gz", "wt") as f:
        f.write(world.to_json())
    hull_arrays = {f"v{i}": h.vertices_m for i, h in enumerate(hulls)}
    hull_arrays |= {f"f{i}": h.faces for i, h in enumerate(hulls)}
    np.savez_compressed(tmp / "hulls.npz", n=len(hulls), **hull_arrays)
    np.savez_compressed(tmp / "esdf.npz", origin_m=esdf.grid.origin_m, voxel_m=esdf.grid.voxel_m,
                        distance_m=esdf.distance_m.astype(np.float32))
    (tmp / "scene.xml").write_text(spec.to_xml())
    try:
        tmp.rename(path)  # atomic publish: a killed build never leaves a half-written cache entry
    except OSError:
        if not path.is_dir():
            raise
        shutil.rmtree(tmp)  # a concurrent build of the same scene published first: keep its entry


def _as_stored(esdf: Esdf) -> Esdf:
    """The ESDF rounded to the cache's float32, so a fresh build equals its later cached load."""
    return Esdf(esdf.grid, esdf.distance_m.astype(np.float32).astype(np.float64))


def _load(path: Path) -> tuple[World, tuple[TriMesh, ...], Esdf]:
    with gzip.open(path / "world.json.gz", "rt") as f:
        world = World.from_json(f.read())
    with np.load(path / "hulls.npz") as z:
        hulls = tuple(TriMesh(z[f"v{i}"], z[f"f{i}"], f"hull_{i}") for i in range(int(z["n"])))
    with np.load(path / "esdf.npz") as z:
        dist = z["distance_m"].astype(np.float64)
        esdf = Esdf(Grid(z["origin_m"], float(z["voxel_m"]), dist.shape), dist)
    return world, hulls, esdf


def _mesh_file_world(path: Path) -> World:
    """A user mesh file as a world: the mesh for rays, its voxelised volume as occupancy."""
    import trimesh

    try:
        tm = trimesh.load(path, force="mesh", process=True)
    except Exception as e:  # trimesh raises many types on bad files
        raise ValueError(f"cannot read mesh {path}: {e}") from e
    if tm.is_empty or len(tm.faces) == 0:
        raise ValueError(f"mesh {path} has no faces")
    vox = tm.voxelized(MESH_VOXEL_M)
    vox = vox.fill() if tm.is_watertight else vox
    occ = np.pad(vox.matrix, 2)
    origin = vox.translation - 2 * MESH_VOXEL_M
    lo, hi = tm.bounds
    return World(name=str(path), bounds_min_m=tuple(lo), bounds_max_m=tuple(hi),
                 meshes=(TriMesh(tm.vertices, tm.faces, path.stem),),
                 occupancy=VoxelGrid(tuple(origin), MESH_VOXEL_M, occ),
                 meta={"kind": "mesh", "watertight": bool(tm.is_watertight)})


def _mjcf_world(path: Path) -> World:
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        detail = "; ".join(line.strip() for line in str(e).splitlines() if line.strip())
        raise ValueError(f"malformed MJCF {path}: {detail}") from e
    return world_from_model(model, str(path))


def _scan_world(spec: WorldSpec, data_dir: str | None, progress: bool) -> tuple[World, tuple[TriMesh, ...]]:
    from scenes.decompose import DecomposeConfig, convex_decompose
    from scenes.scans.pipeline import SCAN_WORLDS, ScanConfig, reconstruct_scan, resolve_data_dir

    folder = Path(spec.path) if spec.path else resolve_data_dir(data_dir, spec.name) / SCAN_WORLDS[spec.name]
    world = reconstruct_scan(folder, ScanConfig(), progress=progress)
    hulls = tuple(h for m in world.meshes for h in convex_decompose(m, DecomposeConfig(), progress=progress))
    return world, hulls


def _build_world(spec: WorldSpec, data_dir, keepout, progress) -> tuple[World, tuple[TriMesh, ...]]:
    if spec.is_generated:
        start, goal = keepout if keepout else (None, None)
        return generated_world(spec, start, goal), ()
    if spec.kind == "mesh":
        return _mesh_file_world(Path(spec.path)), ()
    if spec.kind == "mjcf":
        return _mjcf_world(Path(spec.path)), ()
    return _scan_world(spec, data_dir, progress)


def load_scene(world: str | WorldSpec, data_dir: str | None = None, keepout=None,
               field_cfg: FieldConfig = DEFAULT_FIELD, use_cache: bool = True,
               progress: bool = False) -> Scene:
    """Build the scene of a world spec, or load it from the cache.

    ``keepout`` = (start_m, goal_m) applies the paper's rule to generated worlds: obstacles within
    0.5 m of either are skipped. ``data_dir`` (or ``$SCAN_DATA_DIR``) locates raw scans.
    """
    spec = world if isinstance(world, WorldSpec) else parse_world_spec(world)
    keep = None if keepout is None else [list(map(float, p)) for p in keepout]
    params = {"keepout": keep, "field": asdict(field_cfg), "source": source_fingerprint(spec)}
    path = cache_root() / f"{spec.name.replace('/', '_').replace(':', '_')[-60:]}-{_cache_key(spec, params)}"
    t0 = time.perf_counter()
    if use_cache and path.is_dir():
        w, hulls, esdf = _load(path)
        return Scene(spec, w, hulls, esdf, path, time.perf_counter() - t0, True, field_cfg)
    w, hulls = _build_world(spec, data_dir, keepout, progress)
    esdf = _as_stored(compute_esdf(w, field_cfg))
    if use_cache and not path.is_dir():
        _save(path, w, hulls, esdf, build_spec(w, hulls))
    return Scene(spec, w, hulls, esdf, path if use_cache else None, time.perf_counter() - t0, False,
                 field_cfg)
