"""Public entry points: raw scan folder -> ``World`` with a ray mesh and an occupancy grid.

The output world frame is gravity aligned: z up, floor at z = 0 (x, y keep the scan's heading;
only the smallest rotation taking the floor normal to +z is applied).

Occupancy semantics (``World.occupancy``): ``occupied[i, j, k]`` is False only for voxels that
some frame *observed free* (see ``scenes.scans.tsdf.observed_free``); surface voxels, voxels
behind surfaces and never-observed voxels are True. Free pockets too small for a vehicle are
sealed and tiny fully observed floaters cleared (``scenes.scans.surface.free_space``).

The ray mesh is the closed boundary of that free space (the real surface where observed, the
frontier to unknown space elsewhere), so rays from any free point hit it where the occupancy,
and hence the ESDF, turns occupied.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from scenes.scans.readers import (
    DepthFrame,
    Fragment,
    ScanDataError,
    detect_format,
    list_items,
    missing_data_error,
    read_item,
)
from scenes.scans.surface import (
    FloorConfig,
    FreeSpace,
    SurfaceConfig,
    decimate,
    extract_surface,
    fit_floor,
    floor_alignment,
    free_space,
)
from scenes.scans.tsdf import (
    TsdfConfig,
    TsdfVolume,
    backproject,
    fragment_depth_frame,
    free_margin,
    integrate_frame,
    make_volume,
)
from scenes.world import TriMesh, VoxelGrid, World

SCAN_WORLDS = {
    "sun3d": "sun3d/home_at_scan1_2013_jan_1",
    "bundlefusion_apt0": "bundlefusion/apt0",
}


@dataclass(frozen=True)
class ScanConfig:
    """Scan conversion settings (TSDF, floor fit, mesh cleanup, frame subset, grid bounds)."""

    tsdf: TsdfConfig = field(default_factory=TsdfConfig)
    floor: FloorConfig = field(default_factory=FloorConfig)
    surface: SurfaceConfig = field(default_factory=SurfaceConfig)
    frame_stride: int = 1              # use every n-th frame / fragment
    max_frames: int | None = None      # then at most this many (None: all)
    sample_stride_px: int = 8          # pixel stride of the point sample for floor fit and bounds
    bounds_pct: float = 0.0            # robust bounds: drop this percentile of points per side
    margin_m: float = 0.2              # grid padding around the sampled points
    below_floor_m: float = 0.2         # grid reaches this far below the floor (the rest is cut)


def resolve_data_dir(data_dir: str | os.PathLike | None, world: str | None = None) -> Path:
    """The raw-data root: ``data_dir`` if given, else ``$SCAN_DATA_DIR``; raises ``ScanDataError``.

    ``world`` (a key of ``SCAN_WORLDS``) only sharpens the error message.
    """
    chosen = data_dir if data_dir is not None else os.environ.get("SCAN_DATA_DIR")
    need = [SCAN_WORLDS[world]] if world in SCAN_WORLDS else list(SCAN_WORLDS.values())
    expected = "DIR/" + " and DIR/".join(need)
    what = f" for scan world {world!r}" if world else ""
    if not chosen:
        raise missing_data_error(f"no scan data directory{what}: pass --data-dir DIR or set "
                                 f"SCAN_DATA_DIR", expected)
    path = Path(chosen).expanduser()
    if not path.is_dir():
        raise missing_data_error(f"scan data directory {path}{what} does not exist", expected)
    return path


def scan_folder(world: str, data_dir: str | os.PathLike | None = None) -> Path:
    """The raw folder of the named scan world (a key of ``SCAN_WORLDS``) under the data root."""
    if world not in SCAN_WORLDS:
        raise ScanDataError(f"unknown scan world {world!r}: choose one of {sorted(SCAN_WORLDS)}")
    folder = resolve_data_dir(data_dir, world) / SCAN_WORLDS[world]
    if not folder.is_dir():
        raise missing_data_error(f"scan world {world!r} not found at {folder}",
                                 f"the raw files of {SCAN_WORLDS[world]}")
    return folder


def _as_depth_frame(item: DepthFrame | Fragment, cfg: TsdfConfig) -> DepthFrame:
    return fragment_depth_frame(item, cfg) if isinstance(item, Fragment) else item


def _frames(fmt: str, items: list[Path], cfg: ScanConfig, desc: str, progress: bool) -> Iterator[DepthFrame]:
    for path in tqdm(items, desc=desc, disable=not progress, unit="frame", leave=False):
        yield _as_depth_frame(read_item(fmt, path), cfg.tsdf)


def _sample_pass(fmt: str, items: list[Path], cfg: ScanConfig, progress: bool):
    """Point sample (N, 3), camera centres (M, 3) and mean camera up (3,), all in the scan frame."""
    pts, centres, ups = [], [], []
    for fr in _frames(fmt, items, cfg, "sample", progress):
        pts.append(backproject(fr, cfg.sample_stride_px, cfg.tsdf.max_depth_m))
        centres.append(fr.cam_to_world[:3, 3])
        ups.append(-fr.cam_to_world[:3, 1])  # image rows point down: camera up is -y
    pts = np.concatenate(pts) if pts else np.zeros((0, 3))
    if len(pts) < 100:
        raise ScanDataError(f"scan {items[0].parent}: the frames hold almost no depth readings "
                            f"({len(pts)} sampled points)")
    return pts, np.array(centres), np.mean(ups, axis=0)


def _grid_box(pts_aligned: np.ndarray, centres_aligned: np.ndarray, cfg: ScanConfig):
    q = cfg.bounds_pct
    lo = np.minimum(np.percentile(pts_aligned, q, axis=0), centres_aligned.min(0)) - cfg.margin_m
    hi = np.maximum(np.percentile(pts_aligned, 100 - q, axis=0), centres_aligned.max(0)) + cfg.margin_m
    lo[2] = max(lo[2], -cfg.below_floor_m)
    return lo, hi


def _transform(T: np.ndarray, p: np.ndarray) -> np.ndarray:
    return p @ T[:3, :3].T + T[:3, 3]


def _fuse(fmt: str, items: list[Path], cfg: ScanConfig, progress: bool, timings: dict):
    """Sample pass, floor fit, then TSDF fusion in the aligned frame -> (volume, T, floor n, d)."""
    t0 = time.perf_counter()
    pts, centres, up = _sample_pass(fmt, items, cfg, progress)
    normal, offset = fit_floor(pts, up, centres, cfg.floor)
    T = floor_alignment(normal, offset)
    vol = make_volume(*_grid_box(_transform(T, pts), _transform(T, centres), cfg), cfg.tsdf)
    timings["sample_and_floor"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    for fr in _frames(fmt, items, cfg, f"fuse {items[0].parent.name}", progress):
        integrate_frame(vol, replace(fr, cam_to_world=T @ fr.cam_to_world), cfg.tsdf)
    timings["fusion"] = time.perf_counter() - t0
    return vol, T, normal, offset


def ray_mesh(vol: TsdfVolume, margin: float, cfg: SurfaceConfig, timings: dict,
             counts: dict) -> tuple[FreeSpace, np.ndarray, np.ndarray]:
    """Free-space cleanup, marching cubes of its closed boundary, decimation -> (free, verts, faces).

    ``margin``: the normalised value above which an observed voxel is free (``free_space``);
    ``timings`` (s) and ``counts`` are filled in. Shared by fused scans and OctoMap worlds.
    """
    t0 = time.perf_counter()
    space = free_space(vol, margin, cfg)
    counts["voxels_sealed"], counts["voxels_cleared"] = space.sealed_voxels, space.cleared_voxels
    timings["free_space_cleanup"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    verts, faces = extract_surface(space.values, vol.origin_m, vol.voxel_m)
    counts["faces_marching_cubes"] = len(faces)
    timings["meshing"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    verts, faces = decimate(verts, faces, cfg.target_faces, cfg.decimate_aggressiveness)
    counts["faces"] = len(faces)
    timings["decimation"] = time.perf_counter() - t0
    return space, verts, faces


def reconstruct_scan(folder: Path, cfg: ScanConfig = ScanConfig(), progress: bool = True,
                     name: str | None = None) -> World:
    """Fuse a raw scan folder into a gravity-aligned ``World`` (ray mesh + occupancy).

    ``folder`` holds one layout of ``scenes.scans.readers.FORMATS``. The world's ``meshes`` is one
    decimated ``TriMesh`` (metres, aligned frame) closing observed free space, ``occupancy`` a
    ``VoxelGrid`` in which only observed free space is False, and ``bounds`` the mesh's AABB.
    ``meta`` records the format, frame counts, floor fit, the scan -> world transform, face and
    cleanup counts and timings (seconds).
    """
    folder, name = Path(folder), name or Path(folder).name
    fmt = detect_format(folder)
    all_items = list_items(folder, fmt)
    items = all_items[:: max(cfg.frame_stride, 1)][: cfg.max_frames]
    timings: dict[str, float] = {}
    counts: dict[str, int] = {}
    vol, T, normal, offset = _fuse(fmt, items, cfg, progress, timings)
    space, verts, faces = ray_mesh(vol, free_margin(vol, cfg.tsdf), cfg.surface, timings, counts)
    free = space.free  # the occupancy is its complement: the mesh bounds exactly this free space
    meta = {
        "source": "scan", "format": fmt, "folder": folder.name,
        "frames_available": len(all_items), "frames_used": len(items),
        "voxel_m": vol.voxel_m, "trunc_m": vol.trunc_m, "grid_shape": list(vol.shape),
        "floor_normal_scan": [float(x) for x in normal], "floor_offset_scan_m": float(offset),
        "scan_to_world": T.tolist(), **counts, "observed_free_frac": float(free.mean()),
        "timings_s": {k: round(v, 3) for k, v in timings.items()},
    }
    if progress:
        print(f"[scan {name}] {len(items)} frames, grid {vol.shape}, faces "
              f"{counts['faces_marching_cubes']} -> {counts['faces']}, "
              + ", ".join(f"{k} {v:.1f}s" for k, v in timings.items()))
    return World(name, tuple(float(x) for x in verts.min(0)), tuple(float(x) for x in verts.max(0)),
                 meshes=(TriMesh(verts, faces, name=f"{name}_scan"),),
                 occupancy=VoxelGrid(tuple(float(x) for x in vol.origin_m), vol.voxel_m, ~free),
                 meta=meta)


def build_scan_world(world: str, data_dir: str | os.PathLike | None = None,
                     cfg: ScanConfig = ScanConfig(), progress: bool = True) -> World:
    """``reconstruct_scan`` of a named world (``SCAN_WORLDS``) under the data root."""
    return reconstruct_scan(scan_folder(world, data_dir), cfg, progress, name=world)
