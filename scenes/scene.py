"""Build or load a ``Scene``: world, collision hulls, compiled MuJoCo model and ESDF, cached.

Scenes are cached under ``$SCENE_CACHE_DIR`` (default ``<repo>/.cache/scenes``), keyed by a hash of
the world spec, the build parameters and the source of the modules that build that kind of world
(``BUILD_SOURCES``), so a changed pipeline never serves a stale scene while an edit to a module that
only reads scenes (sampling, the CLIs) keeps every cached one. A cached scan loads in seconds.

Scans, OctoMap files and mesh files all get CoACD hulls of their ray meshes for contact. The hulls
are lazy: built (or read from the cache entry's ``hulls-<key>.npz``) on the first use of
``Scene.hulls``, which only contact (the quadrotor, ``mj_spec``) and the hull checks make. Rays and
the point mass see primitives and ray meshes only (``Scene.model``), so they never wait for CoACD,
and the hull key (``HULL_SOURCES``, ``DecomposeConfig``) is apart from the world's: a change to the
decomposition rebuilds hulls, never the world.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import os
import shutil
import time
from collections.abc import Callable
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
from scenes.world import TriMesh, World

_PKG_DIR = Path(__file__).resolve().parent


@dataclass(frozen=True, eq=False)
class Scene:
    """A built world: ``world``, its ``esdf``, the MuJoCo model the rays see and, on first use, the
    CoACD contact ``hulls`` of scan, OctoMap and mesh-file worlds (``hull_source``: the hulls, or a
    zero-argument callable that builds or loads them)."""

    spec: WorldSpec
    world: World
    hull_source: tuple[TriMesh, ...] | Callable[[], tuple[TriMesh, ...]]
    esdf: Esdf
    cache_path: Path | None = None
    build_s: float = 0.0
    from_cache: bool = False
    field_cfg: FieldConfig = field(default=DEFAULT_FIELD)

    @cached_property
    def hulls(self) -> tuple[TriMesh, ...]:
        """The contact hulls (world frame, m), built or loaded on first access (module doc)."""
        src = self.hull_source
        return tuple(src() if callable(src) else src)

    def mj_spec(self) -> mujoco.MjSpec:
        """A fresh ``MjSpec`` of the scene with its contact hulls, to which a vehicle can be added."""
        return build_spec(self.world, self.hulls)

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The compiled scene without a vehicle and without contact hulls: the primitives and ray
        meshes that rays (``RAY_GROUPS``) see and the point mass collides with. Geom ids match
        ``mj_spec()``'s, whose hulls come after every other geom."""
        return build_spec(self.world).compile()

    def geodesic(self, goal_m) -> GeodesicField:
        """Geodesic field to ``goal_m`` (privileged: expert and training only)."""
        return compute_geodesic(self.esdf, goal_m, self.field_cfg)


def cache_root() -> Path:
    return Path(os.environ.get("SCENE_CACHE_DIR", _PKG_DIR.parent / ".cache" / "scenes"))


# The modules whose code shapes a built scene (and so its cache entry), each with the world kinds it
# builds: "*" every kind, "generated" the generated kinds (``WorldSpec.is_generated``), else
# ``WorldSpec.kind`` names. Only these are hashed into the cache key (``code_version``): world
# readers and converters, the scan pipeline, surface, TSDF, the MJCF writer (CoACD: ``HULL_SOURCES``),
# the fields, the world model and the generators. Editing any other module (``NOT_BUILD_SOURCES``:
# start/goal sampling, the CLIs, the viewer -- they read built scenes, never shape them) keeps every
# cached scene. A new module that builds scenes must be listed here (tests/test_scene_cache.py fails
# on a module of scenes/ listed in neither tuple); a listed file that does not exist hashes as absent.
BUILD_SOURCES = (
    ("scene.py", "*"),                # build dispatch, build parameters, the cache format
    ("world.py", "*"),
    ("fields.py", "*"),
    ("geometry.py", "*"),             # primitive SDFs of the fields and generators
    ("mjcf.py", "*"),
    ("constants.py", "*"),            # the MJCF timestep (mjcf.py) among the paper's constants
    ("registry.py", "generated"),     # generated_world: spec -> generator
    ("generators.py", "generated"),
    ("structured.py", "generated"),   # structured indoor worlds (rooms, corridors, traps)
    ("floorplan.py", "generated"),    # their floor plans
    ("scans/surface.py", "scan octomap mesh"),
    ("scans/tsdf.py", "scan octomap mesh"),
    ("scans/pipeline.py", "scan octomap"),
    ("scans/readers.py", "scan"),
    ("scans/octomap.py", "octomap"),
    ("scans/meshes.py", "mesh"),
)
# The modules that shape the contact hulls alone (keyed apart, ``HullCache``): a change rebuilds the
# hulls of the worlds that have them, on their next use, and keeps every world.
HULL_SOURCES = ("decompose.py",)
NOT_BUILD_SOURCES = ("__init__.py", "scans/__init__.py", "build.py", "show.py", "summary.py", "sampling.py",
                     "hullcheck.py", "halton.py")


def build_sources(kind: str) -> tuple[str, ...]:
    """The ``BUILD_SOURCES`` paths (relative to ``scenes/``) that build a world of ``kind``
    (a ``WorldSpec.kind``; generated kinds also match "generated")."""
    generated = WorldSpec(kind, kind).is_generated
    return tuple(path for path, kinds in BUILD_SOURCES
                 if kinds == "*" or kind in kinds.split() or (generated and "generated" in kinds.split()))


def _sources_digest(rels: tuple[str, ...], seed: bytes = b"") -> str:
    """Hash of ``seed`` and the named sources (paths relative to ``scenes/``; absent ones as such)."""
    h = hashlib.sha256(seed)
    for rel in rels:
        p = _PKG_DIR / rel
        h.update(rel.encode())
        h.update(p.read_bytes() if p.is_file() else b"<absent>")
    return h.hexdigest()[:12]


def code_version(kind: str = "scan") -> str:
    """Hash of the sources that build a world of ``kind`` (``build_sources``)."""
    return _sources_digest(build_sources(kind))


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
    code = code_version(spec.kind)
    blob = json.dumps({"spec": asdict(spec), "params": params, "code": code}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def _publish(tmp: Path, path: Path) -> None:
    """Move the finished ``tmp`` to ``path`` atomically: a killed build never leaves a half-written
    entry, and where a concurrent build published first its entry is kept."""
    try:
        tmp.rename(path)
    except OSError:
        if not path.exists():
            raise
        shutil.rmtree(tmp) if tmp.is_dir() else tmp.unlink()


def _save(path: Path, world: World, esdf: Esdf) -> None:
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.mkdir(parents=True, exist_ok=True)
    with gzip.open(tmp / "world.json.gz", "wt") as f:
        f.write(world.to_json())
    np.savez_compressed(tmp / "esdf.npz", origin_m=esdf.grid.origin_m, voxel_m=esdf.grid.voxel_m,
                        distance_m=esdf.distance_m.astype(np.float32))
    (tmp / "scene.xml").write_text(build_spec(world).to_xml())  # the scene as rays see it (no hulls)
    _publish(tmp, path)


def _as_stored(esdf: Esdf) -> Esdf:
    """The ESDF rounded to the cache's float32, so a fresh build equals its later cached load."""
    return Esdf(esdf.grid, esdf.distance_m.astype(np.float32).astype(np.float64))


def _load(path: Path) -> tuple[World, Esdf]:
    with gzip.open(path / "world.json.gz", "rt") as f:
        world = World.from_json(f.read())
    with np.load(path / "esdf.npz") as z:
        dist = z["distance_m"].astype(np.float64)
        esdf = Esdf(Grid(z["origin_m"], float(z["voxel_m"]), dist.shape), dist)
    return world, esdf


def _hulls(meshes: tuple[TriMesh, ...], progress: bool) -> tuple[TriMesh, ...]:
    """CoACD convex pieces of ``meshes`` (``scenes.decompose``), for contact."""
    from scenes.decompose import DecomposeConfig, convex_decompose

    return tuple(h for m in meshes for h in convex_decompose(m, DecomposeConfig(), progress=progress))


def hull_key() -> str:
    """Hash of the sources (``HULL_SOURCES``) and the ``DecomposeConfig`` that shape contact hulls."""
    from scenes.decompose import DecomposeConfig

    return _sources_digest(HULL_SOURCES, json.dumps(asdict(DecomposeConfig()), sort_keys=True).encode())


@dataclass(frozen=True)
class HullCache:
    """The ``hull_source`` of a world with meshes: its hulls from ``entry/hulls-<hull_key>.npz``, or
    CoACD's (saved there when the world is cached; ``entry`` None: not cached). Picklable."""

    world: World
    mesh_file: bool  # mesh-file worlds decompose ``hull_input`` of their meshes (long edges split)
    entry: Path | None
    progress: bool = False

    def __call__(self) -> tuple[TriMesh, ...]:
        file = None if self.entry is None else self.entry / f"hulls-{hull_key()}.npz"
        if file is not None and file.is_file():
            with np.load(file) as z:
                return tuple(TriMesh(z[f"v{i}"], z[f"f{i}"], f"hull_{i}") for i in range(int(z["n"])))
        meshes = self.world.meshes
        if self.mesh_file:
            from scenes.scans.meshes import hull_input

            meshes = tuple(hull_input(m) for m in meshes)
        hulls = _hulls(meshes, self.progress)
        if file is not None and self.entry.is_dir():
            _save_hulls(file, hulls)
        return hulls


def _save_hulls(file: Path, hulls: tuple[TriMesh, ...]) -> None:
    tmp = file.with_name(f"{file.stem}.tmp{os.getpid()}.npz")
    arrays = {f"v{i}": h.vertices_m for i, h in enumerate(hulls)}
    arrays |= {f"f{i}": h.faces for i, h in enumerate(hulls)}
    np.savez_compressed(tmp, n=len(hulls), **arrays)
    _publish(tmp, file)


def _mjcf_world(path: Path) -> World:
    try:
        model = mujoco.MjModel.from_xml_path(str(path))
    except ValueError as e:
        detail = "; ".join(line.strip() for line in str(e).splitlines() if line.strip())
        raise ValueError(f"malformed MJCF {path}: {detail}") from e
    return world_from_model(model, str(path))


def _scan_world(spec: WorldSpec, data_dir: str | None, progress: bool) -> World:
    from scenes.scans.pipeline import SCAN_WORLDS, ScanConfig, reconstruct_scan, resolve_data_dir

    folder = Path(spec.path) if spec.path else resolve_data_dir(data_dir, spec.name) / SCAN_WORLDS[spec.name]
    return reconstruct_scan(folder, ScanConfig(), progress=progress)


def _octomap_world(spec: WorldSpec, data_dir: str | None, progress: bool) -> World:
    from scenes.scans.octomap import OctomapConfig, octomap_path, reconstruct_octomap

    path = Path(spec.path) if spec.path else octomap_path(spec.name, data_dir)
    return reconstruct_octomap(path, OctomapConfig(), progress=progress,
                               name=None if spec.path else spec.name)


def _build_world(spec: WorldSpec, data_dir, keepout, progress) -> World:
    if spec.is_generated:
        start, goal = keepout if keepout else (None, None)
        return generated_world(spec, start, goal)
    if spec.kind == "mjcf":
        return _mjcf_world(Path(spec.path))
    if spec.kind == "mesh":
        from scenes.scans.meshes import reconstruct_mesh

        return reconstruct_mesh(Path(spec.path))
    return _octomap_world(spec, data_dir, progress) if spec.kind == "octomap" else \
        _scan_world(spec, data_dir, progress)


def _hull_source(spec: WorldSpec, world: World, entry: Path | None, progress: bool):
    """Scans, OctoMap and mesh-file worlds get lazy CoACD hulls; generated and MJCF worlds none."""
    if spec.is_generated or spec.kind == "mjcf" or not world.meshes:
        return ()
    return HullCache(world, spec.kind == "mesh", entry, progress)


def load_scene(world: str | WorldSpec, data_dir: str | None = None, keepout=None,
               field_cfg: FieldConfig = DEFAULT_FIELD, use_cache: bool = True,
               progress: bool = False) -> Scene:
    """Build the scene of a world spec, or load it from the cache (hulls: on first use, module doc).

    ``keepout`` = (start_m, goal_m) applies the paper's rule to generated worlds: obstacles within
    0.5 m of either are skipped. ``data_dir`` (or ``$SCAN_DATA_DIR``) locates raw scans.
    """
    spec = world if isinstance(world, WorldSpec) else parse_world_spec(world)
    keep = None if keepout is None else [list(map(float, p)) for p in keepout]
    params = {"keepout": keep, "field": asdict(field_cfg), "source": source_fingerprint(spec)}
    path = cache_root() / f"{spec.name.replace('/', '_').replace(':', '_')[-60:]}-{_cache_key(spec, params)}"
    t0 = time.perf_counter()
    cached = use_cache and path.is_dir()
    if cached:
        w, esdf = _load(path)
    else:
        w = _build_world(spec, data_dir, keepout, progress)
        esdf = _as_stored(compute_esdf(w, field_cfg))
        if use_cache:
            _save(path, w, esdf)
    entry = path if use_cache else None
    return Scene(spec, w, _hull_source(spec, w, entry, progress), esdf, entry, time.perf_counter() - t0,
                 cached, field_cfg)
