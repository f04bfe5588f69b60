"""OctoMap occupancy octrees (``.bt`` binary, ``.ot`` full) -> ``World`` with a ray mesh and occupancy.

The world ``fr079`` is the Freiburg FR-079 office floor shipped with OctoMap (Hornung et al.,
"OctoMap: an efficient probabilistic 3D mapping framework based on octrees", Autonomous Robots
2013): ``octomap/fr079/geb079.bt`` under the data root (``--data-dir`` or ``$SCAN_DATA_DIR``).

The tree is read with the ``pyoctomap`` binding (PyPI). Its leaves (0.08 m for FR-079, larger where
the tree is pruned) are rasterised onto a dense grid at the tree's resolution, in the map's own
frame (OctoMap maps are z up already; no alignment is applied). Voxel centres lie at
``(k + 0.5) * resolution``, OctoMap's key grid.

Occupancy semantics, the paper's convention as for the fused scans (``scenes.scans.pipeline``):
only leaves the map holds as *observed free* (occupancy below the tree's threshold) are free;
occupied leaves and every voxel the tree holds no leaf for (never observed) are occupied. The
ray mesh is the closed boundary of that free space, so a ray ends where observed free space ends.

Clean-up (``OctomapConfig``, applied by ``scenes.scans.surface.free_space`` to mesh and occupancy
alike): only the largest 6-connected free component is kept, the building's one flyable space
(FR-079: 98.6 % of the free voxels; the rest are pockets seen through gaps and single carved
voxels inside unknown space); and obstacle specks floating in that free space, up to
``speck_voxels`` voxels (26-connected, occupied or unobserved), are cleared: single voxels that the
laser's ray carving skipped or a stray return, not obstacles a vehicle meets.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from scenes.registry import OCTOMAP_SUFFIXES
from scenes.scans.pipeline import ray_mesh
from scenes.scans.readers import ScanDataError
from scenes.scans.surface import SurfaceConfig
from scenes.scans.tsdf import TsdfVolume
from scenes.world import TriMesh, VoxelGrid, World

OCTOMAP_WORLDS = {"fr079": "octomap/fr079/geb079.bt"}
OCTOMAP_SOURCE = ("original: the OctoMap repository (github.com/OctoMap/octomap), file "
                  "octomap/share/data/geb079.bt; cite Hornung et al., OctoMap, Autonomous Robots 2013")
_HEADERS = {".bt": "# Octomap OcTree binary file", ".ot": "# Octomap OcTree file"}
UNKNOWN, FREE, OCCUPIED = 0, 1, 2
# The meshing field is +1 in free and slightly below -1 in blocked voxels: the surface stays within
# 0.3 % of a voxel of the faces between free and blocked voxels, and marching cubes' ambiguous faces
# and cubes (free voxels touching only along an edge or at a corner) resolve as blocked, so the mesh
# has free space's 6-connected topology and no tunnel through a wall's diagonal gaps.
BLOCKED_VALUE = -1.01


@dataclass(frozen=True)
class OctomapConfig:
    """OctoMap conversion settings (see the module docstring for the clean-up rules)."""

    speck_voxels: int = 8              # floaters up to this many voxels amid free space are cleared
    largest_free_only: bool = True     # keep only the largest free component
    target_faces: int = 200_000        # ray mesh decimation target (as the fused scans)
    decimate_aggressiveness: float = 7.0
    max_voxels: int = 60_000_000       # refuse denser grids (memory guard, as TsdfConfig)

    def surface(self, voxel_m: float) -> SurfaceConfig:
        speck_m3 = (self.speck_voxels + 0.5) * voxel_m ** 3
        return SurfaceConfig(min_free_m3=0.0, max_noise_blob_m3=speck_m3, max_unknown_speck_m3=speck_m3,
                             largest_free_only=self.largest_free_only, target_faces=self.target_faces,
                             decimate_aggressiveness=self.decimate_aggressiveness)


@dataclass(frozen=True, eq=False)
class OctomapLeaves:
    """The leaves of a tree: centres (N, 3) m, edge lengths (N,) m, occupied (N,) bool."""

    centres_m: np.ndarray
    sizes_m: np.ndarray
    occupied: np.ndarray
    resolution_m: float

    @property
    def n_occupied(self) -> int:
        return int(self.occupied.sum())

    @property
    def n_free(self) -> int:
        return int((~self.occupied).sum())


def _missing(what: str, world: str = "fr079") -> ScanDataError:
    return ScanDataError(f"{what}: expected DIR/{OCTOMAP_WORLDS.get(world, 'FILE.bt')}; {OCTOMAP_SOURCE}; "
                         f"convert it with `python -m scenes.build {world} --data-dir DIR` "
                         f"(or set SCAN_DATA_DIR)")


def octomap_path(world: str, data_dir: str | os.PathLike | None = None) -> Path:
    """The ``.bt`` file of the named world (a key of ``OCTOMAP_WORLDS``) under the data root."""
    if world not in OCTOMAP_WORLDS:
        raise ScanDataError(f"unknown OctoMap world {world!r}: choose one of {sorted(OCTOMAP_WORLDS)}")
    chosen = data_dir if data_dir is not None else os.environ.get("SCAN_DATA_DIR")
    if not chosen:
        raise _missing(f"no scan data directory for world {world!r}: pass --data-dir DIR or set "
                       f"SCAN_DATA_DIR", world)
    root = Path(chosen).expanduser()
    if not root.is_dir():
        raise _missing(f"scan data directory {root} for world {world!r} does not exist", world)
    path = root / OCTOMAP_WORLDS[world]
    if not path.is_file():
        raise _missing(f"OctoMap world {world!r} not found at {path}", world)
    return path


def read_octomap(path: str | os.PathLike) -> OctomapLeaves:
    """All leaves of an OcTree file (``.bt`` or ``.ot``) via ``pyoctomap``; ``ScanDataError`` if
    unreadable."""
    import pyoctomap

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in _HEADERS:
        raise ScanDataError(f"{path}: not an OctoMap file (expected {' or '.join(OCTOMAP_SUFFIXES)})")
    if not path.is_file():
        raise _missing(f"OctoMap file {path} does not exist")
    with open(path, "rb") as fh:
        head = fh.read(4096).split(b"\n")
    if not head or head[0].decode("latin1").strip() != _HEADERS[suffix]:
        raise ScanDataError(f"cannot read OctoMap {path}: its first line is not {_HEADERS[suffix]!r}")
    if suffix == ".ot":
        ids = [ln.split()[1].decode("latin1") for ln in head if ln.startswith(b"id ") and len(ln.split()) > 1]
        if ids[:1] != ["OcTree"]:
            raise ScanDataError(f"cannot read OctoMap {path}: tree type {ids[:1] or 'missing'}, only "
                                f"OcTree is supported")
        tree = pyoctomap.OcTree(0.1).read(str(path))
    else:
        tree = pyoctomap.OcTree(0.1)
        tree = tree if tree.readBinary(str(path)) else None
    if tree is None or tree.getNumLeafNodes() == 0:
        raise ScanDataError(f"cannot read OctoMap {path}: truncated or corrupt, or the tree is empty")
    centres, sizes, occupied = [], [], []
    for leaf in tree.begin_leafs():
        centres.append(leaf.getCoordinate())
        sizes.append(leaf.getSize())
        occupied.append(tree.isNodeOccupied(leaf))
    return OctomapLeaves(np.asarray(centres, np.float64), np.asarray(sizes, np.float64),
                         np.asarray(occupied, bool), float(tree.getResolution()))


def rasterise(leaves: OctomapLeaves, max_voxels: int = 60_000_000) -> tuple[np.ndarray, np.ndarray]:
    """Dense labels (X, Y, Z) int8 (``UNKNOWN``, ``FREE``, ``OCCUPIED``) and the centre (3,) of voxel 0.

    The grid spans the leaves' bounds at the tree's resolution; a pruned leaf of edge ``2^k``
    voxels fills its ``2^k``-cube. Voxels that no leaf covers stay ``UNKNOWN``.
    """
    res = leaves.resolution_m
    half = 0.5 * leaves.sizes_m[:, None]
    lo_m = np.floor((leaves.centres_m - half).min(0) / res + 0.5) * res  # snap to the key grid
    hi_m = np.floor((leaves.centres_m + half).max(0) / res + 0.5) * res
    shape = tuple(int(s) for s in np.rint((hi_m - lo_m) / res).astype(int))
    if int(np.prod(shape)) > max_voxels:
        raise ValueError(f"OctoMap grid {shape} at {res} m exceeds max_voxels={max_voxels}")
    labels = np.zeros(shape, np.int8)
    n = np.rint(leaves.sizes_m / res).astype(np.int64)
    first = np.rint((leaves.centres_m - half - lo_m) / res).astype(np.int64)
    value = np.where(leaves.occupied, OCCUPIED, FREE).astype(np.int8)
    for k in np.unique(n):
        sel = n == k
        for off in np.ndindex(int(k), int(k), int(k)):
            labels[tuple((first[sel] + np.asarray(off)).T)] = value[sel]
    return labels, lo_m + 0.5 * res


def reconstruct_octomap(path: str | os.PathLike, cfg: OctomapConfig = OctomapConfig(),
                        progress: bool = True, name: str | None = None) -> World:
    """An OctoMap file as a ``World``: the closed boundary of its (cleaned) observed free space as
    the ray mesh, and a ``VoxelGrid`` at the tree's resolution where only that free space is False.

    ``meta`` records the leaf and voxel counts, the clean-up counts, face counts and timings (s).
    """
    path = Path(path)
    name = name or path.stem
    timings: dict[str, float] = {}
    counts: dict[str, int] = {}
    t0 = time.perf_counter()
    leaves = read_octomap(path)
    timings["read"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    labels, origin = rasterise(leaves, cfg.max_voxels)
    timings["rasterise"] = time.perf_counter() - t0
    res = leaves.resolution_m
    if not (labels == FREE).any():
        raise ScanDataError(f"OctoMap {path} holds no observed free leaf: nothing to fly in")
    free0 = labels == FREE
    # +1 observed free, BLOCKED_VALUE occupied or unobserved; weight 0 marks unobserved (speck rule)
    vol = TsdfVolume(origin, res, res, np.where(free0, 1.0, BLOCKED_VALUE).astype(np.float32),
                     (labels != UNKNOWN).astype(np.float32))
    space, verts, faces = ray_mesh(vol, 0.0, cfg.surface(res), timings, counts)
    free = space.free
    meta = {
        "source": "octomap", "file": path.name, "resolution_m": res, "grid_shape": list(labels.shape),
        "leaves_occupied": leaves.n_occupied, "leaves_free": leaves.n_free,
        "voxels_observed_free": int(free0.sum()), "voxels_occupied": int((labels == OCCUPIED).sum()),
        "voxels_unknown": int((labels == UNKNOWN).sum()), **counts,
        "free_volume_m3": float(free.sum() * res ** 3), "observed_free_frac": float(free.mean()),
        "timings_s": {k: round(v, 3) for k, v in timings.items()},
    }
    if progress:
        print(f"[octomap {name}] {leaves.n_occupied} occupied + {leaves.n_free} free leaves, grid "
              f"{labels.shape} at {res} m, free {meta['free_volume_m3']:.0f} m3, faces "
              f"{counts['faces_marching_cubes']} -> {counts['faces']}, "
              + ", ".join(f"{k} {v:.1f}s" for k, v in timings.items()))
    return World(name, tuple(float(x) for x in verts.min(0)), tuple(float(x) for x in verts.max(0)),
                 meshes=(TriMesh(verts, faces, name=f"{name}_octomap"),),
                 occupancy=VoxelGrid(tuple(float(x) for x in origin), res, ~free), meta=meta)
