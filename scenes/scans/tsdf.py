"""Projective TSDF fusion of depth frames on a dense voxel grid (as nvblox/KinectFusion do).

Frames: the grid lives in one world frame ("grid frame", here the gravity-aligned frame); every
``DepthFrame`` handed to ``integrate_frame`` must carry its camera-to-grid pose. Units: metres.

Per frame, every voxel centre of the frame's view box is projected into the image (one vectorised
pass), and the projective signed distance ``sdf = depth(pixel) - z_cam(voxel)`` is

- fused into the running-average TSDF (normalised by the truncation, in [-1, 1]) where
  ``|sdf| <= trunc``: the *band* around the surface, with nvblox's linear weight drop-off behind
  the surface (weight 1 down to ``sdf = -voxel``, falling to 0 at ``-trunc``);
- fused as +1 (*observed free*) where the voxel's whole image footprint lies more than ``trunc``
  in front of the surface: the depth is min-filtered over a window at least as wide as the
  projected voxel, so voxels next to depth edges or holes (no reading) are never carved.

Voxels behind the band or outside every frustum keep weight 0: unknown. Unknown is never free.

Point-cloud fragments are turned into depth frames first (``fragment_depth_frame``): the points
are z-buffer splatted into a virtual wide-angle pinhole image at the fragment's camera origin, so
the free space between that camera and the surface is carved and everything else stays unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from scenes.scans.readers import DepthFrame, Fragment


@dataclass(frozen=True)
class TsdfConfig:
    """TSDF fusion settings."""

    voxel_m: float = 0.04              # brief / README: "fused at about 4 cm"
    trunc_vox: float = 3.0             # truncation 3-4 voxels (nvblox default: 4 voxels)
    min_depth_m: float = 0.2           # sensor minimum range (Kinect-class ~0.4 m; keep permissive)
    max_depth_m: float = 4.0           # structured-light depth is unreliable past ~4 m
    max_weight: float = 64.0           # cap of the running-average weight (nvblox: 100 per voxel)
    carve_windows_px: tuple[int, ...] = (3, 5, 9, 17, 33, 65)  # min-filter widths for carving
    free_weight: float = 1.0           # weight of a +1 (free) observation vs 1 for a band one
    free_margin_vox: float = 0.5       # band voxels count as free only beyond this distance
    max_voxels: int = 60_000_000       # refuse grids larger than this (memory guard, ~0.5 GB)
    # Fragments (point clouds) -> virtual depth frames
    virtual_f_px: float = 150.0        # ~0.4 deg pixels at the image centre: 2.6 cm at 3.5 m
    virtual_max_tan: float = 3.0       # half field of view atan(3) = 72 deg
    splat_radius_m: float = 0.015      # ~ fragment point spacing (README: about 1.3 cm)
    max_splat_px: int = 4


@dataclass(eq=False)
class TsdfVolume:
    """A dense TSDF grid. Voxel ``(i, j, k)`` has centre ``origin_m + (i, j, k) * voxel_m``.

    ``tsdf`` (X, Y, Z) float32 in [-1, 1] (sdf / trunc, +1 = free), ``weight`` (X, Y, Z) float32
    (0 = never observed). The arrays are updated in place by ``integrate_frame``.
    """

    origin_m: np.ndarray
    voxel_m: float
    trunc_m: float
    tsdf: np.ndarray
    weight: np.ndarray

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.tsdf.shape


def make_volume(lo_m: np.ndarray, hi_m: np.ndarray, cfg: TsdfConfig) -> TsdfVolume:
    """An empty (all unknown) volume covering the box ``[lo_m, hi_m]`` (3,) in the grid frame."""
    lo_m = np.asarray(lo_m, dtype=np.float64)
    shape = np.maximum(np.ceil((np.asarray(hi_m) - lo_m) / cfg.voxel_m).astype(int) + 1, 2)
    if np.prod(shape) > cfg.max_voxels:
        raise ValueError(f"TSDF grid {tuple(shape)} at {cfg.voxel_m} m exceeds max_voxels="
                         f"{cfg.max_voxels}: raise voxel_m or max_voxels")
    shape = tuple(int(s) for s in shape)
    return TsdfVolume(lo_m, cfg.voxel_m, cfg.trunc_vox * cfg.voxel_m,
                      np.ones(shape, np.float32), np.zeros(shape, np.float32))


def backproject(frame: DepthFrame, stride_px: int = 1, max_depth_m: float = np.inf) -> np.ndarray:
    """World points (N, 3) of the valid pixels of ``frame`` (every ``stride_px``-th row/column)."""
    d = frame.depth_m[::stride_px, ::stride_px]
    v, u = np.nonzero((d > 0) & (d <= max_depth_m))
    z = d[v, u].astype(np.float64)
    K = frame.K
    x = (u * stride_px - K[0, 2]) / K[0, 0] * z
    y = (v * stride_px - K[1, 2]) / K[1, 1] * z
    pc = np.stack([x, y, z], axis=1)
    return pc @ frame.cam_to_world[:3, :3].T + frame.cam_to_world[:3, 3]


def _splat_offsets(radius_px: int) -> np.ndarray:
    r = np.arange(-radius_px, radius_px + 1)
    du, dv = np.meshgrid(r, r, indexing="ij")
    keep = du**2 + dv**2 <= radius_px**2 + radius_px  # a disc, slightly fuller than exact
    return np.stack([du[keep], dv[keep]], axis=1)


def fragment_depth_frame(frag: Fragment, cfg: TsdfConfig) -> DepthFrame:
    """A virtual pinhole depth frame (z-buffer splat) of a fragment, seen from its camera origin.

    Each point covers a disc of ``splat_radius_m`` (at least 1 pixel), so that a surface sampled at
    the fragment's point spacing shows no holes to see through.
    """
    p = frag.points_m
    z = p[:, 2]
    ok = (z > cfg.min_depth_m) & (np.abs(p[:, 0]) <= cfg.virtual_max_tan * z) \
        & (np.abs(p[:, 1]) <= cfg.virtual_max_tan * z)
    p, z = p[ok], z[ok]
    f = cfg.virtual_f_px
    uf, vf = f * p[:, 0] / z, f * p[:, 1] / z
    pad = cfg.max_splat_px + 1
    u0, v0 = np.floor(uf.min()) - pad, np.floor(vf.min()) - pad
    w, h = int(np.ceil(uf.max() - u0)) + pad + 1, int(np.ceil(vf.max() - v0)) + pad + 1
    ui, vi = np.rint(uf - u0).astype(np.int64), np.rint(vf - v0).astype(np.int64)
    radius = np.clip(np.ceil(cfg.splat_radius_m * f / z), 1, cfg.max_splat_px).astype(int)
    depth = np.full(h * w, np.inf, np.float32)
    for r in np.unique(radius):
        sel = radius == r
        for du, dv in _splat_offsets(int(r)):
            np.minimum.at(depth, (vi[sel] + dv) * w + ui[sel] + du, z[sel].astype(np.float32))
    depth[~np.isfinite(depth)] = 0.0
    K = np.array([[f, 0.0, -u0], [0.0, f, -v0], [0.0, 0.0, 1.0]])
    return DepthFrame(depth.reshape(h, w), K, frag.cam_to_world, frag.origin)


def _view_box(vol: TsdfVolume, frame: DepthFrame, cfg: TsdfConfig) -> tuple[np.ndarray, np.ndarray]:
    """Index range ``[lo, hi)`` (3,) of the voxels that ``frame`` can update (points + camera)."""
    pts = backproject(frame, stride_px=4, max_depth_m=cfg.max_depth_m)
    pts = np.vstack([pts, frame.cam_to_world[:3, 3]])
    lo = np.floor((pts.min(0) - vol.trunc_m - vol.origin_m) / vol.voxel_m).astype(int)
    hi = np.ceil((pts.max(0) + vol.trunc_m - vol.origin_m) / vol.voxel_m).astype(int) + 1
    return np.clip(lo, 0, vol.shape), np.clip(hi, 0, vol.shape)


def _camera_coords(vol: TsdfVolume, lo: np.ndarray, hi: np.ndarray, w2c: np.ndarray):
    """Camera-frame x, y, z (each (nx, ny, nz) float32) of the voxel centres in ``[lo, hi)``."""
    ax = [(vol.origin_m[a] + vol.voxel_m * np.arange(lo[a], hi[a])).astype(np.float32) for a in range(3)]
    X, Y, Z = ax[0][:, None, None], ax[1][None, :, None], ax[2][None, None, :]
    R, t = w2c[:3, :3].astype(np.float32), w2c[:3, 3].astype(np.float32)
    return [R[r, 0] * X + R[r, 1] * Y + (R[r, 2] * Z + t[r]) for r in range(3)]


def _project(frame: DepthFrame, xc, yc, zc, min_depth_m: float):
    """Sub-box flat indices (M,) of voxels projecting into the image, their pixels and z (M,)."""
    idx = np.flatnonzero(zc > min_depth_m)
    z = zc.ravel()[idx]
    K, (h, w) = frame.K, frame.depth_m.shape
    u = np.rint(K[0, 0] * xc.ravel()[idx] / z + K[0, 2]).astype(np.int32)
    v = np.rint(K[1, 1] * yc.ravel()[idx] / z + K[1, 2]).astype(np.int32)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    return idx[inside], v[inside] * w + u[inside], z[inside]


def _carve_pyramid(depth: np.ndarray, windows: tuple[int, ...]) -> np.ndarray:
    """(L, H*W) min-filtered depths, one per window width; a hole (0) anywhere in a window -> 0."""
    return np.stack([ndimage.minimum_filter(depth, size=w, mode="constant", cval=0.0).ravel()
                     for w in windows])


def _observations(vol: TsdfVolume, frame: DepthFrame, depth: np.ndarray, pix: np.ndarray,
                  z: np.ndarray, cfg: TsdfConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per projected voxel: (mask of used ones, normalised value, observation weight)."""
    trunc, vox = vol.trunc_m, vol.voxel_m
    sdf = depth.ravel()[pix] - z
    band = (depth.ravel()[pix] > 0) & (np.abs(sdf) <= trunc)
    windows = np.asarray(cfg.carve_windows_px)
    footprint = 2 * np.ceil(frame.K[0, 0] * 0.5 * np.sqrt(3) * vox / z) + 1  # projected voxel, px
    level = np.minimum(np.searchsorted(windows, footprint), len(windows) - 1)
    carve = _carve_pyramid(depth, tuple(cfg.carve_windows_px))[level, pix]
    free = ~band & (carve - z > trunc)
    w_band = np.clip((trunc + sdf) / (trunc - vox), 0.0, 1.0)  # nvblox linear drop-off behind
    weight = np.where(band, w_band, np.where(free, cfg.free_weight, 0.0)).astype(np.float32)
    value = np.where(band, sdf / trunc, 1.0).astype(np.float32)
    used = weight > 0
    return used, value[used], weight[used]


def integrate_frame(vol: TsdfVolume, frame: DepthFrame, cfg: TsdfConfig) -> int:
    """Fuse one depth frame (pose camera-to-grid) into ``vol`` in place; returns voxels updated."""
    depth = np.where((frame.depth_m >= cfg.min_depth_m) & (frame.depth_m <= cfg.max_depth_m),
                     frame.depth_m, 0.0).astype(np.float32)
    lo, hi = _view_box(vol, frame, cfg)
    if np.any(hi <= lo):
        return 0
    xc, yc, zc = _camera_coords(vol, lo, hi, np.linalg.inv(frame.cam_to_world))
    idx, pix, z = _project(frame, xc, yc, zc, cfg.min_depth_m)
    used, value, w_obs = _observations(vol, frame, depth, pix, z, cfg)
    sub = np.unravel_index(idx[used], tuple(hi - lo))
    g = np.ravel_multi_index(tuple(s + l for s, l in zip(sub, lo, strict=True)), vol.shape)
    tsdf, weight = vol.tsdf.reshape(-1), vol.weight.reshape(-1)
    w_old = weight[g]
    tsdf[g] = (tsdf[g] * w_old + value * w_obs) / (w_old + w_obs)
    weight[g] = np.minimum(w_old + w_obs, cfg.max_weight)
    return len(g)


def free_margin(vol: TsdfVolume, cfg: TsdfConfig) -> float:
    """Normalised TSDF above which an observed voxel is free (``free_margin_vox`` voxels)."""
    return cfg.free_margin_vox * vol.voxel_m / vol.trunc_m


def observed_free(vol: TsdfVolume, cfg: TsdfConfig) -> np.ndarray:
    """(X, Y, Z) bool: observed voxels whose fused distance exceeds ``free_margin_vox`` voxels."""
    return (vol.weight > 0) & (vol.tsdf > free_margin(vol, cfg))
