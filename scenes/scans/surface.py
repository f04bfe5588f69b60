"""From TSDF to a clean ray mesh: floor fit and gravity alignment, free-space cleanup, marching
cubes and decimation.

The ray mesh is the closed boundary of observed free space (``free_space``, ``extract_surface``):
the real surface where one was observed, the frontier to never-observed space elsewhere, so that
the ray sensor, the CoACD collision hulls and the occupancy-based fields all see the same obstacles.

Frames: ``fit_floor`` works in the scan frame; ``floor_alignment`` returns the rigid transform
scan -> aligned (z up, floor at z = 0). Meshes are ``(V, 3)`` float64 metres and ``(F, 3)`` int.
"""

from __future__ import annotations

from dataclasses import dataclass

import fast_simplification
import numpy as np
from scipy import ndimage
from skimage import measure

from scenes.scans.tsdf import TsdfVolume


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
    """Free-space cleanup, mesh extraction and decimation (see ``free_space``)."""

    min_free_m3: float = 0.05          # smaller free pockets are sealed (a 37 cm cube)
    max_noise_blob_m3: float = 5e-4    # fully observed floaters up to this are noise (8 voxels at 4 cm)
    max_unknown_speck_m3: float = 0.0  # floaters with unobserved voxels up to this are cleared too (0: none)
    largest_free_only: bool = False    # keep only the largest free component (the "inside"), seal the rest
    target_faces: int = 200_000        # a 1024-ray sensor needs far fewer; MuJoCo BVH copes
    decimate_aggressiveness: float = 7.0  # fast-simplification default


@dataclass(frozen=True, eq=False)
class FreeSpace:
    """Output of ``free_space``: ``free`` (X, Y, Z) bool, the meshing field ``values`` (X, Y, Z)
    float32 (> 0 inside observed free space), and how many voxels cleanup sealed / cleared."""

    free: np.ndarray
    values: np.ndarray
    sealed_voxels: int
    cleared_voxels: int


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


def free_space(vol: TsdfVolume, margin: float, cfg: SurfaceConfig = SurfaceConfig()) -> FreeSpace:
    """Cleaned observed free space and the field whose zero level set bounds it.

    The field is the fused TSDF where observed and -1 (occupied) where never observed, so its zero
    level set is the real surface where one was seen and the frontier to unknown space elsewhere.
    ``margin`` is the normalised TSDF above which an observed voxel is free (the occupancy rule of
    ``scenes.scans.tsdf.observed_free``). Cleanup, applied to the field and the free mask alike so
    that mesh and occupancy agree (``free == values > margin``):

    - free components (6-connected) smaller than ``cfg.min_free_m3`` are sealed: pockets no
      vehicle fits in, and specks inside unknown space; with ``cfg.largest_free_only`` every
      component but the largest is sealed too (worlds whose one flyable space is the largest);
    - positive voxels that are not free (0 < tsdf <= margin) keep their value only next to free
      space (they place the surface there), elsewhere they are sealed;
    - obstacle components (26-connected) floating in free space, fully observed (no unknown voxel)
      and at most ``cfg.max_noise_blob_m3`` in volume are depth noise: set to +1 / free; so are
      floaters holding unobserved voxels up to ``cfg.max_unknown_speck_m3`` (default 0: none), for
      maps whose ray carving leaves single unobserved voxels amid observed free space (OctoMap).
    """
    known = vol.weight > 0
    values = np.where(known, vol.tsdf, -1.0).astype(np.float32)
    vox3 = vol.voxel_m ** 3
    free0 = values > margin
    labels, n = ndimage.label(free0)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    keep = sizes * vox3 >= cfg.min_free_m3
    keep[0] = False
    if cfg.largest_free_only and n > 0:
        keep &= sizes == sizes[1:].max()
    free = keep[labels]
    sealed = (values > 0) & ~(free | ((values <= margin) & ndimage.binary_dilation(free)))
    values[sealed] = -1.0
    labels, n = ndimage.label(values <= 0, structure=np.ones((3, 3, 3)))
    size = np.bincount(labels.ravel(), minlength=n + 1)
    unknown = np.bincount(labels.ravel(), weights=(~known).ravel(), minlength=n + 1)
    noise = ((size * vox3 <= cfg.max_noise_blob_m3) & (unknown == 0)) \
        | (size * vox3 <= cfg.max_unknown_speck_m3)
    noise[0] = False
    noise[np.concatenate([labels[[0, -1]].ravel(), labels[:, [0, -1]].ravel(),
                          labels[:, :, [0, -1]].ravel()])] = False  # touches the border: outside
    cleared = noise[labels]
    values[cleared] = 1.0
    free = values > margin
    return FreeSpace(free, values, int((free0 & ~free).sum()), int((free & ~free0).sum()))


def extract_surface(values: np.ndarray, origin_m: np.ndarray,
                    voxel_m: float) -> tuple[np.ndarray, np.ndarray]:
    """Closed zero level set of ``values`` (X, Y, Z) (vertices (V, 3) metres, faces (F, 3)).

    The grid is padded with -1, so the surface also closes where positive values reach the border:
    every ray from a point with positive value meets the surface.
    """
    if not (values > 0).any():
        raise ValueError("no observed free space: there is no surface to extract")
    padded = np.pad(values.astype(np.float32), 1, constant_values=-1.0)
    verts, faces, _, _ = measure.marching_cubes(padded, level=0.0, allow_degenerate=False)
    return (verts - 1.0) * voxel_m + np.asarray(origin_m), faces.astype(np.int64)


def compact(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop unreferenced vertices and re-index ``faces``."""
    used, inverse = np.unique(faces.ravel(), return_inverse=True)
    return verts[used], inverse.reshape(faces.shape)


def decimate(verts: np.ndarray, faces: np.ndarray, target_faces: int,
             aggressiveness: float = 7.0) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge-collapse decimation (fast-simplification) down to about ``target_faces``."""
    if len(faces) <= target_faces:
        return verts, faces
    v, f = fast_simplification.simplify(verts.astype(np.float64), faces.astype(np.int64),
                                        target_count=int(target_faces), agg=aggressiveness)
    area2 = np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1)
    return compact(v, f[area2 > 1e-12])
