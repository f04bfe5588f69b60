"""From TSDF to a clean ray mesh: floor fit and gravity alignment, marching cubes, component
filtering and decimation.

Frames: ``fit_floor`` works in the scan frame; ``floor_alignment`` returns the rigid transform
scan -> aligned (z up, floor at z = 0). Meshes are ``(V, 3)`` float64 metres and ``(F, 3)`` int.
"""

from __future__ import annotations

from dataclasses import dataclass

import fast_simplification
import numpy as np
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from skimage import measure

from scenes.scans.tsdf import TsdfVolume, known_mask


@dataclass(frozen=True)
class FloorConfig:
    """RANSAC floor fit."""

    max_tilt_deg: float = 40.0         # candidate normals within this of the cameras' mean up
    inlier_m: float = 0.03             # ~ depth noise at 2-3 m for Kinect-class sensors
    iterations: int = 3000
    eval_points: int = 30_000
    min_support_frac: float = 0.2      # a "large" plane has >= this x the best plane's support
    seed: int = 0


@dataclass(frozen=True)
class SurfaceConfig:
    """Mesh extraction and cleanup."""

    min_component_faces: int = 200     # smaller connected pieces are floating noise
    target_faces: int = 200_000        # a 1024-ray sensor needs far fewer; MuJoCo BVH copes
    decimate_aggressiveness: float = 7.0  # fast-simplification default


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _ransac_planes(pts: np.ndarray, up: np.ndarray, cfg: FloorConfig, rng: np.random.Generator):
    """Candidate planes (normals (K, 3) with n.up > cos(max_tilt), offsets (K,), support (K,))."""
    tri = pts[rng.integers(0, len(pts), size=(cfg.iterations, 3))]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(n, axis=1)
    good = norm > 1e-9
    n, tri = n[good] / norm[good, None], tri[good]
    n *= np.sign(n @ up)[:, None]
    keep = n @ up > np.cos(np.radians(cfg.max_tilt_deg))
    n, d = n[keep], np.einsum("ij,ij->i", n[keep], tri[keep, 0])
    ev = pts[rng.choice(len(pts), size=min(cfg.eval_points, len(pts)), replace=False)]
    support = np.zeros(len(n), dtype=np.int64)
    for s in range(0, len(n), 256):  # (eval, 256) blocks keep memory small
        support[s:s + 256] = (np.abs(ev @ n[s:s + 256].T - d[s:s + 256]) < cfg.inlier_m).sum(0)
    return n, d, support


def _refine_plane(pts: np.ndarray, n: np.ndarray, d: float, inlier_m: float,
                  rounds: int = 5) -> tuple[np.ndarray, float]:
    """Least-squares plane through the inliers of ``(n, d)``, iterated; keeps the sign of ``n``."""
    for r in range(rounds):
        inl = pts[np.abs(pts @ n - d) < (2 * inlier_m if r < rounds - 1 else inlier_m)]
        if len(inl) < 3:
            break
        c = inl.mean(0)
        n_new = np.linalg.svd(inl - c, full_matrices=False)[2][2]
        n_new *= np.sign(n_new @ n)
        n, d = n_new, float(n_new @ c)
    return n, d


def _lowest_large_level(heights: np.ndarray, bin_m: float, min_frac: float) -> float:
    """Centre height of the lowest histogram peak with >= ``min_frac`` x the largest peak's count."""
    edges = np.arange(heights.min(), heights.max() + 2 * bin_m, bin_m)
    counts = np.histogram(heights, edges)[0]
    pair = counts[:-1] + counts[1:]  # two bins, so that a plane straddling an edge counts fully
    if len(pair) == 0:
        return float(np.median(heights))
    i = int(np.flatnonzero(pair >= min_frac * pair.max())[0])
    sel = (heights >= edges[i]) & (heights < edges[i + 2])
    return float(np.median(heights[sel]))


def fit_floor(points_m: np.ndarray, cam_up: np.ndarray, cam_centres_m: np.ndarray,
              cfg: FloorConfig = FloorConfig()) -> tuple[np.ndarray, float]:
    """Floor plane ``n . x = d`` (unit ``n`` (3,) pointing up, ``d`` metres) in the scan frame.

    ``points_m`` (N, 3) sample the scan, ``cam_up`` (3,) is the cameras' mean up direction (sign
    prior), ``cam_centres_m`` (M, 3) their centres. RANSAC finds the best-supported
    near-horizontal plane (floor, ceiling or table: all share the gravity normal); its refined
    normal gives a height histogram whose lowest large peak is the floor, refined again by least
    squares. If the cameras end up below it, the fit is redone with ``-cam_up``.
    """
    rng = np.random.default_rng(cfg.seed)
    for up in (_unit(cam_up), -_unit(cam_up)):
        n, d, support = _ransac_planes(points_m, up, cfg, rng)
        if len(n) == 0:
            continue
        best = int(np.argmax(support))
        n_g, _ = _refine_plane(points_m, n[best], d[best], cfg.inlier_m)
        level = _lowest_large_level(points_m @ n_g, cfg.inlier_m, cfg.min_support_frac)
        n_f, d_f = _refine_plane(points_m, n_g, level, cfg.inlier_m)
        if np.median(cam_centres_m @ n_f - d_f) > 0:
            return n_f, d_f
    raise ValueError("no floor plane found: no large near-horizontal plane below the cameras")


def rotation_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The smallest rotation (3, 3) taking unit vector ``a`` to unit vector ``b`` (Rodrigues)."""
    a, b = _unit(np.asarray(a, float)), _unit(np.asarray(b, float))
    v, c = np.cross(a, b), float(a @ b)
    if c < -1 + 1e-12:  # opposite: rotate pi about any axis orthogonal to a
        axis = _unit(np.cross(a, [1.0, 0, 0] if abs(a[0]) < 0.9 else [0, 1.0, 0]))
        return 2 * np.outer(axis, axis) - np.eye(3)
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return np.eye(3) + vx + vx @ vx / (1 + c)


def floor_alignment(normal: np.ndarray, offset_m: float) -> np.ndarray:
    """Rigid transform (4, 4) scan -> aligned: the floor ``n . x = d`` becomes the plane z = 0."""
    T = np.eye(4)
    T[:3, :3] = rotation_between(normal, np.array([0.0, 0.0, 1.0]))
    T[2, 3] = -offset_m
    return T


def _cubes_observed(known: np.ndarray) -> np.ndarray:
    """(X-1, Y-1, Z-1) bool: cubes whose 8 corner voxels are all observed."""
    nx, ny, nz = (n - 1 for n in known.shape)
    cube = np.ones((nx, ny, nz), bool)
    for di in (0, 1):
        for dj in (0, 1):
            for dk in (0, 1):
                cube &= known[di:di + nx, dj:dj + ny, dk:dk + nz]
    return cube


def extract_surface(vol: TsdfVolume) -> tuple[np.ndarray, np.ndarray]:
    """Zero level set of the TSDF (vertices (V, 3) grid frame, faces (F, 3)).

    Only faces inside cubes whose 8 corners are all observed are kept, so no surface appears
    between observed and unknown space. Carved voxels outside the band count as +1 (free).
    """
    values = np.where(vol.weight > 0, vol.tsdf, 1.0).astype(np.float32)
    cube = _cubes_observed(known_mask(vol))
    if not (values < 0).any():
        raise ValueError("the TSDF has no zero crossing: no surface was observed")
    verts, faces, _, _ = measure.marching_cubes(values, level=0.0, allow_degenerate=False)
    cell = np.floor(verts[faces].mean(axis=1)).astype(np.int64)
    cell = np.minimum(cell, np.array(cube.shape) - 1)
    faces = faces[cube[cell[:, 0], cell[:, 1], cell[:, 2]]]
    if len(faces) == 0:
        raise ValueError("the TSDF has no zero crossing inside observed space")
    verts, faces = compact(verts, faces)
    return verts * vol.voxel_m + vol.origin_m, faces.astype(np.int64)


def compact(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop unreferenced vertices and re-index ``faces``."""
    used, inverse = np.unique(faces.ravel(), return_inverse=True)
    return verts[used], inverse.reshape(faces.shape)


def remove_small_components(verts: np.ndarray, faces: np.ndarray,
                            min_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Keep only connected components (by shared vertices) with at least ``min_faces`` faces."""
    nv = len(verts)
    rows = np.concatenate([faces[:, 0], faces[:, 1], faces[:, 2]])
    cols = np.concatenate([faces[:, 1], faces[:, 2], faces[:, 0]])
    graph = sparse.coo_matrix((np.ones(len(rows), np.int8), (rows, cols)), shape=(nv, nv))
    _, labels = connected_components(graph, directed=False)
    face_label = labels[faces[:, 0]]
    counts = np.bincount(face_label)
    keep = counts[face_label] >= min_faces
    if not keep.any():
        raise ValueError(f"no mesh component has >= {min_faces} faces")
    return compact(verts, faces[keep])


def decimate(verts: np.ndarray, faces: np.ndarray, target_faces: int,
             aggressiveness: float = 7.0) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge-collapse decimation (fast-simplification) down to about ``target_faces``."""
    if len(faces) <= target_faces:
        return verts, faces
    v, f = fast_simplification.simplify(verts.astype(np.float64), faces.astype(np.int64),
                                        target_count=int(target_faces), agg=aggressiveness)
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return compact(v, f[area2 > 1e-12])
