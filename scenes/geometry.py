"""Analytic geometry of primitives: signed distance, quaternion rotation, ray intersection.

All inputs are world-frame metres; quaternions are MuJoCo's ``[w, x, y, z]``.
"""

from __future__ import annotations

import numpy as np

from scenes.world import Box, Primitive, Sphere


def quat_to_mat(quat_wxyz) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion ``[w, x, y, z]`` (body -> world)."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=np.float64) / np.linalg.norm(quat_wxyz)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def sdf_sphere(points_m: np.ndarray, s: Sphere) -> np.ndarray:
    """Signed distance (N,) of points (N, 3) to a sphere; negative inside."""
    return np.linalg.norm(points_m - np.asarray(s.center_m), axis=-1) - s.radius_m


def sdf_box(points_m: np.ndarray, b: Box) -> np.ndarray:
    """Exact signed distance (N,) of points (N, 3) to an oriented box; negative inside."""
    rot = quat_to_mat(b.quat_wxyz)
    local = (points_m - np.asarray(b.center_m)) @ rot  # world -> box frame
    q = np.abs(local) - 0.5 * np.asarray(b.size_m)
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(q.max(axis=-1), 0.0)
    return outside + inside


_SDF = {Sphere: sdf_sphere, Box: sdf_box}


def sdf_primitive(points_m: np.ndarray, p: Primitive) -> np.ndarray:
    """Signed distance (N,) of points (N, 3) to one primitive."""
    return _SDF[type(p)](np.atleast_2d(points_m), p)


def sdf_primitives(points_m: np.ndarray, prims, chunk: int = 1 << 18) -> np.ndarray:
    """Signed distance (N,) to the union of primitives (min over them); +inf when there are none."""
    pts = np.atleast_2d(np.asarray(points_m, dtype=np.float64))
    out = np.full(len(pts), np.inf)
    for start in range(0, len(pts), chunk):
        sl = slice(start, start + chunk)
        for p in prims:
            np.minimum(out[sl], sdf_primitive(pts[sl], p), out=out[sl])
    return out


def ray_sphere(origin_m: np.ndarray, dirs: np.ndarray, s: Sphere) -> np.ndarray:
    """Distance (N,) along unit ``dirs`` (N, 3) from ``origin_m`` to a sphere's surface; inf on a miss.

    An origin inside the sphere hits the far side (as MuJoCo's ``mj_ray`` does not: callers keep
    origins outside obstacles).
    """
    oc = np.asarray(origin_m) - np.asarray(s.center_m)
    b = dirs @ oc
    c = oc @ oc - s.radius_m**2
    disc = b * b - c
    sq = np.sqrt(np.maximum(disc, 0.0))
    t0, t1 = -b - sq, -b + sq
    t = np.where(t0 >= 0, t0, t1)
    return np.where((disc >= 0) & (t >= 0), t, np.inf)


def ray_box(origin_m: np.ndarray, dirs: np.ndarray, b: Box) -> np.ndarray:
    """Distance (N,) along unit ``dirs`` (N, 3) to an oriented box (slab method); inf on a miss."""
    rot = quat_to_mat(b.quat_wxyz)
    o = (np.asarray(origin_m) - np.asarray(b.center_m)) @ rot
    d = dirs @ rot
    half = 0.5 * np.asarray(b.size_m)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d
        t1 = (-half - o) * inv
        t2 = (half - o) * inv
    tmin = np.nanmax(np.minimum(t1, t2), axis=-1)
    tmax = np.nanmin(np.maximum(t1, t2), axis=-1)
    t = np.where(tmin >= 0, tmin, tmax)
    return np.where((tmax >= tmin) & (t >= 0), t, np.inf)


_RAY = {Sphere: ray_sphere, Box: ray_box}


def ray_primitives(origin_m: np.ndarray, dirs: np.ndarray, prims) -> np.ndarray:
    """Nearest hit distance (N,) of rays against a union of primitives; inf on a miss."""
    out = np.full(len(dirs), np.inf)
    for p in prims:
        np.minimum(out, _RAY[type(p)](origin_m, dirs, p), out=out)
    return out


def closing_walls(lo_m, hi_m, thickness_m: float) -> tuple[Box, ...]:
    """Six slabs just outside the box ``[lo_m, hi_m]`` (3,) that close it (floor, ceiling, walls)."""
    lo, hi = np.asarray(lo_m, float), np.asarray(hi_m, float)
    c, span = 0.5 * (lo + hi), (hi - lo) + 2 * thickness_m
    walls = []
    for axis in range(3):
        for side in (lo[axis] - 0.5 * thickness_m, hi[axis] + 0.5 * thickness_m):
            center, size = c.copy(), span.copy()
            center[axis], size[axis] = side, thickness_m
            walls.append(Box(tuple(float(v) for v in center), tuple(float(v) for v in size)))
    return tuple(walls)
