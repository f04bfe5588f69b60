"""The ray sensor on the CPU: one ``mujoco.mj_multiRay`` call per reading.

Frames: the sensor is **world-aligned** (the papers' point-mass setting, ethz-asl/rmp_dl and
reactive_avoidance cast their Halton rays in the world frame whatever the vehicle attitude), so
``Reading.dirs`` are world-frame unit vectors and equal ``halton_directions(n)``.

What is sensed: geoms in ``scenes.mjcf.RAY_GROUPS`` (native primitives and full-resolution ray
meshes; never the CoACD contact hulls nor the vehicle's own group), minus every geom of
``exclude_body`` (the vehicle body). The world is static: each sensor keeps its own ``MjData``
whose geom poses are computed once (``mj_kinematics`` at ``qpos0``).

Reading model (``finalize``), per ray with raw MuJoCo range ``d`` (-1 on a miss):

- hit  <=> ``0 <= d < max_range_m``; a miss, or a hit at or beyond the range, reads ``max_range_m``;
- a hit reads ``clip(d * (1 + N(0, noise_std^2)) - robot_radius_m, 0, max_range_m)``: noise is
  multiplicative on the range (rmp_dl ``RayNoiser``: ``rays * (1 + randn * std)``), then the
  optional radius offset turns centre range into clearance. Unlike ``RayNoiser`` (which also
  perturbs max-range rays), misses stay exactly ``max_range_m``: no return, no range to perturb.

Cost (``benchmarks/sensor.py``): ``mj_multiRay`` is O(rays x geoms). Per ray it loops over every
geom with a bounding-angle cull and a per-body bounding-sphere test, never descending a BVH across
geoms. On sb120 (126 geoms) a 1024-ray read takes ~2.2 ms of one core's time; perf puts ~47 % in
that loop and ~29 % in ``ray_box``. Putting the geoms into spatial-cluster bodies (so the
body-level cull applies) saved at most 15 %; the six boundary walls cost ~25 %. ``cutoff`` =
max range lets MuJoCo drop geoms wholly beyond the range.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.mjcf import RAY_GROUPS
from sim.halton import DEFAULT_N_RAYS, halton_directions


@dataclass(frozen=True)
class SensorConfig:
    """Ray sensor parameters."""

    n_rays: int = DEFAULT_N_RAYS   # paper: 1024 Halton rays
    max_range_m: float = 10.0      # paper: L = 10 m ray length
    robot_radius_m: float = 0.0    # offset subtracted from hits (clearance instead of range)
    noise_std: float = 0.0         # multiplicative range noise sigma (rmp_dl RayNoiser noise_std)

    def __post_init__(self) -> None:
        if self.n_rays < 1:
            raise ValueError(f"n_rays must be >= 1, got {self.n_rays}")
        if not (np.isfinite(self.max_range_m) and self.max_range_m > 0):
            raise ValueError(f"max_range_m must be finite and > 0, got {self.max_range_m}")
        if not (0 <= self.robot_radius_m < self.max_range_m):
            raise ValueError(f"robot_radius_m must lie in [0, max_range_m), got {self.robot_radius_m}")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ValueError(f"noise_std must be finite and >= 0, got {self.noise_std}")


DEFAULT_SENSOR = SensorConfig()


@dataclass(frozen=True, eq=False)
class Reading:
    """One reading: ``origin_m`` (3,), ``dirs`` (n, 3) world-frame unit vectors, ``distance_m`` (n,)
    in [0, max_range_m], ``hit`` (n,) bool (False: nothing within range, distance = max range)."""

    origin_m: np.ndarray
    dirs: np.ndarray
    distance_m: np.ndarray
    hit: np.ndarray

    @property
    def endpoints_m(self) -> np.ndarray:
        """(n, 3) world-frame end points ``origin + distance * dir`` of every ray."""
        return self.origin_m + self.distance_m[:, None] * self.dirs


def check_origin(origin_m) -> np.ndarray:
    """``origin_m`` as a float64 (3,) array; ValueError on a wrong shape or a NaN/inf coordinate."""
    o = np.asarray(origin_m, dtype=np.float64)
    if o.shape != (3,):
        raise ValueError(f"ray origin must have shape (3,), got {o.shape}")
    if not np.isfinite(o).all():
        raise ValueError(f"ray origin must be finite, got {o.tolist()}")
    return o


def check_dirs(dirs) -> np.ndarray:
    """``dirs`` as a C-contiguous float64 (n, 3) array of unit vectors; ValueError otherwise."""
    v = np.ascontiguousarray(dirs, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ValueError(f"ray directions must have shape (n, 3), got {v.shape}")
    if not np.allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-9):
        raise ValueError("ray directions must be unit vectors (distances are in units of |dir|)")
    return v


def finalize(raw_m: np.ndarray, cfg: SensorConfig,
             rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Raw ranges (..., n) (negative = miss) -> (distance_m (..., n), hit (..., n)); see module doc.

    ``rng`` is required when ``cfg.noise_std > 0`` (no hidden global random state).
    """
    raw = np.asarray(raw_m, dtype=np.float64)
    hit = (raw >= 0) & (raw < cfg.max_range_m)
    d = np.where(hit, raw, cfg.max_range_m)
    if cfg.noise_std > 0:
        if rng is None:
            raise ValueError("noise_std > 0 needs an np.random.Generator (rng=...)")
        d = np.where(hit, d * (1.0 + cfg.noise_std * rng.standard_normal(raw.shape)), d)
    if cfg.robot_radius_m > 0:
        d = np.where(hit, d - cfg.robot_radius_m, d)
    return np.clip(d, 0.0, cfg.max_range_m), hit


def multi_ray_raw(model: mujoco.MjModel, data: mujoco.MjData, origin_m: np.ndarray, vec_flat: np.ndarray,
                  dist_out: np.ndarray, geomid_out: np.ndarray, cutoff_m: float,
                  exclude_body: int = -1) -> np.ndarray:
    """One ``mj_multiRay`` call into preallocated buffers; returns ``dist_out`` (n,) (-1 = miss).

    ``vec_flat`` is the (3n,) float64 flattening of unit directions. ``cutoff_m`` lets MuJoCo skip
    geoms whose bounding sphere lies wholly beyond it (pass the sensor's max range).
    ``data`` must hold current geom poses (``mj_kinematics``/``mj_forward`` has run).
    """
    mujoco.mj_multiRay(model, data, origin_m, vec_flat, RAY_GROUPS, True, int(exclude_body),
                       geomid_out, dist_out, None, len(dist_out), float(cutoff_m))
    return dist_out


def cast_rays(model: mujoco.MjModel, data: mujoco.MjData, origin_m, dirs, cfg: SensorConfig,
              exclude_body: int = -1, rng: np.random.Generator | None = None) -> np.ndarray:
    """Distances (n,) in [0, max_range_m] along world-frame unit ``dirs`` (n, 3) from ``origin_m`` (3,).

    One ``mj_multiRay`` call against ``RAY_GROUPS``, excluding ``exclude_body``'s geoms; misses read
    ``cfg.max_range_m``. ``data`` must hold current geom poses. Allocates its buffers: for a
    control loop use ``RaySensor``.
    """
    o, v = check_origin(origin_m), check_dirs(dirs)
    dist, gid = np.empty(len(v)), np.empty(len(v), dtype=np.int32)
    raw = multi_ray_raw(model, data, o, v.ravel(), dist, gid, cfg.max_range_m, exclude_body)
    return finalize(raw, cfg, rng)[0]


class RaySensor:
    """A world-aligned Halton ray sensor on a static model: ``read(origin_m, rng) -> Reading``.

    Holds its own ``MjData`` (geom poses at ``qpos0``) and the direction/result buffers, so a
    reading costs one ``mj_multiRay`` call and a few vector operations.
    """

    def __init__(self, model: mujoco.MjModel, cfg: SensorConfig = DEFAULT_SENSOR, exclude_body: int = -1):
        if not -1 <= exclude_body < model.nbody:
            raise ValueError(f"exclude_body {exclude_body} is not a body of the model (nbody={model.nbody})")
        self.model, self.cfg, self.exclude_body = model, cfg, int(exclude_body)
        self.data = mujoco.MjData(model)
        mujoco.mj_kinematics(model, self.data)
        self.dirs = halton_directions(cfg.n_rays)
        self._vec = np.ascontiguousarray(self.dirs).ravel().copy()
        self._dist = np.empty(cfg.n_rays)
        self._geomid = np.empty(cfg.n_rays, dtype=np.int32)

    def read(self, origin_m, rng: np.random.Generator | None = None) -> Reading:
        """A reading from ``origin_m`` (3,) world frame; ``rng`` draws the noise (needed if noise_std > 0)."""
        o = check_origin(origin_m)
        raw = multi_ray_raw(self.model, self.data, o, self._vec, self._dist, self._geomid,
                            self.cfg.max_range_m, self.exclude_body)
        distance, hit = finalize(raw, self.cfg, rng)
        return Reading(origin_m=o, dirs=self.dirs, distance_m=distance, hit=hit)

    def geom_ids(self) -> np.ndarray:
        """(n,) geom id of each ray of the last reading (-1 = miss), for debugging and tests."""
        return self._geomid.copy()
