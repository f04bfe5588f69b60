"""Configuration-space ranges: how far a spherical body can move along each ray (issue 14).

The paper's obstacle policies act on a point robot: ray ``i`` reads the distance ``d_i`` to the
first surface along its direction. A body of radius ``R`` needs the distance its *centre* can
travel along ``r_i`` before the sphere touches anything, i.e. the ray cast against the obstacles
inflated by ``R`` (their Minkowski sum with the sphere). Subtracting ``R`` from every range
(``sensor.robot_radius_m``) is that distance only for a ray that meets a surface head-on: along a
wall at perpendicular clearance ``delta``, an oblique ray at angle ``theta`` to the normal reads
``(delta + R)/cos(theta) - R`` instead of ``delta/cos(theta)``. As the body nears the wall only the
few head-on rays read ~0, and the hemisphere of rays that makes the RMP obstacle term a barrier
for the point robot never does: the goal policy then creeps the body into the wall (the fidelity
study's collisions on sphere_box:120 at 0.1 m/s with zero commanded acceleration).

Here the inflated obstacle is built from what the sensor returned: every hit is a point
``P_j = d_j r_j`` (relative to the sensor, world frame), and ray ``i`` reads the first ``t >= 0``
at which the sphere centred at ``t r_i`` touches any ``P_j``:

    s = P_j . r_i,  p^2 = |P_j|^2 - s^2;   if s > 0 and p < R:  t_ij = max(s - sqrt(R^2 - p^2), 0)
    t_i = min(d_i, min_j t_ij)

(ray ``i``'s own hit gives ``d_i - R``). A miss (``d >= max_range_m``) is no point. A point at
``|P|`` gives ``t >= |P| - R`` (the head-on case is the nearest touch), so points are visited
nearest first and a ray stops at the first one with ``|P| - R`` at or past its best so far or
``cutoff_m``; points past ``cutoff_m + 2R`` are never gathered. Every range below ``cutoff_m``, all
the obstacle policy reads, is exact for the sampled points; one at or past it is only ``>= cutoff_m``.
Between the samples of a distant surface (ray spacing ~ 6 deg, 0.25 m at 2.4 m) the sphere may
fit through a gap that is not there; near the body the samples are dense.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from planner.base import later_field


@dataclass(frozen=True)
class BodyConfig:
    """The body the obstacle policies keep clear: a sphere of ``radius_m`` about the sensor.

    0 is the paper's point robot (the ranges pass unchanged). The fidelity study's quadrotor is a
    0.1 m sphere (``sim.vehicles.quadrotor.QuadrotorConfig.robot_radius_m``). The obstacle
    policies read the swept ranges; a network's input stays the sensor's ranges it was trained on,
    unless ``for_network``: then the direction source reads the swept ranges too, exact to the
    sensor's range (``network_ranges``), the world as the body's centre sees it (configuration
    space), so that a learned planner's guidance points where the body fits. ``margin_m`` is
    extra clearance for the obstacle policies alone (a tracking margin: the body strays from
    the reference by the tracking error, median 0.026 m in full realism on sphere_box:120); the
    network still reads ``radius_m``'s ranges, the configuration space it was trained on.
    ``near_field_m`` > 0 confines the body to the obstacle policies' near field: they read the swept
    range where it is below ``near_field_m`` and the sensor's range beyond (``near_field_ranges``),
    so the far field's repulsion, which shapes the reactive planner's local minima, stays the
    point robot's while the barrier at contact is the body's. ``near_field_brakes`` keeps the
    policies' damping (braking on the closing speed) on the swept ranges everywhere: only the
    speed-independent repulsion and weight, which shape the local minima, read the blend.
    ``reexpress`` reads a frame cast from elsewhere (``Observation.ray_origin_m``, the pose the
    loop stamps on it) from the planner's own position: the hits move by the offset between the
    two, exactly for the swept ranges of the points, to first order for the sensor's ranges
    (``reexpressed_ranges``), so that the obstacle policies and the network see the world from the
    state the planner integrates rather than from the body that lags it. ``lead_s`` > 0 reads the
    obstacle policies' ranges that long ahead along the planner's velocity (``led_ranges``): a
    phase lead over the vehicle's acceleration lag, so that the barrier answers where the body
    will be when the command takes hold (the quadrotor's attitude loop and rotors, about 0.15 s;
    0 for the point mass, which answers at once). The network's input is not led.
    """

    radius_m: float = 0.0
    for_network: bool = later_field(False)   # fourteenth session; off: every recorded hash stands
    margin_m: float = later_field(0.0)       # twenty-second session; 0: every recorded hash stands
    near_field_m: float = later_field(0.0)   # thirtieth session; 0: the swept ranges everywhere
    near_field_brakes: bool = later_field(False)  # thirtieth session; off: the damping reads the blend
    reexpress: bool = later_field(False)     # thirty-first session; off: a frame reads as cast from here
    lead_s: float = later_field(0.0)         # thirty-second session; 0: the policies read the present

    @property
    def obstacle_radius_m(self) -> float:
        """The sphere (m) the obstacle policies keep clear: the body and its tracking margin."""
        return self.radius_m + self.margin_m

    @property
    def brakes_on_swept(self) -> bool:
        """Whether the policies' damping reads the swept ranges under a near field (``near_field_brakes``)."""
        return self.near_field_m > 0 and self.near_field_brakes

    @property
    def obstacles_read_network_ranges(self) -> bool:
        """Whether the obstacle policies read the network's swept ranges (``for_network``, no margin)."""
        return self.for_network and self.margin_m <= 0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.radius_m) and self.radius_m >= 0):
            raise ValueError(f"BodyConfig.radius_m must be finite and >= 0, got {self.radius_m}")
        if not (np.isfinite(self.margin_m) and self.margin_m >= 0):
            raise ValueError(f"BodyConfig.margin_m must be finite and >= 0, got {self.margin_m}")
        if not (np.isfinite(self.near_field_m) and self.near_field_m >= 0):
            raise ValueError(f"BodyConfig.near_field_m must be finite and >= 0, got {self.near_field_m}")
        if not (np.isfinite(self.lead_s) and self.lead_s >= 0):
            raise ValueError(f"BodyConfig.lead_s must be finite and >= 0, got {self.lead_s}")
        if not isinstance(self.near_field_brakes, bool):
            raise ValueError(f"BodyConfig.near_field_brakes must be a bool, got {self.near_field_brakes!r}")
        if not isinstance(self.reexpress, bool):
            raise ValueError(f"BodyConfig.reexpress must be a bool, got {self.reexpress!r}")
        if not isinstance(self.for_network, bool):
            raise ValueError(f"BodyConfig.for_network must be a bool, got {self.for_network!r}")


DEFAULT_BODY = BodyConfig()


@njit(cache=True)
def _near_points(ray_dirs, ray_distance_m, max_range_m, reach_m):  # pragma: no cover - compiled
    """Hit points (K, 3) m relative to the sensor, with |P| < ``reach_m`` and a hit (d < range)."""
    n = len(ray_distance_m)
    pts, k = np.empty((n, 3)), 0
    for j in range(n):
        d = ray_distance_m[j]
        if d < max_range_m and d < reach_m:
            pts[k, 0], pts[k, 1], pts[k, 2] = d * ray_dirs[j, 0], d * ray_dirs[j, 1], d * ray_dirs[j, 2]
            k += 1
    return pts[:k]


@njit(cache=True)
def _sweep(ray_dirs, ray_distance_m, pts, radius_m, cutoff_m):  # pragma: no cover - compiled
    """Per ray the first touch over the points, visited nearest first: a point at |P| gives
    ``t >= |P| - R`` (the head-on case), so the visit stops once that reaches the ray's best so far
    (or ``cutoff_m``, past which the range need not be exact)."""
    n, r2 = len(ray_distance_m), radius_m * radius_m
    out = ray_distance_m.copy()
    norms2 = (pts * pts).sum(axis=1)
    order = np.argsort(norms2)
    pts, norms2 = pts[order], norms2[order]
    norms = np.sqrt(norms2)
    for i in range(n):
        u0, u1, u2, best = ray_dirs[i, 0], ray_dirs[i, 1], ray_dirs[i, 2], out[i]
        for j in range(len(pts)):
            if norms[j] - radius_m >= min(best, cutoff_m):
                break
            s = pts[j, 0] * u0 + pts[j, 1] * u1 + pts[j, 2] * u2
            if s <= 0.0:
                continue
            gap2 = r2 - (norms2[j] - s * s)
            if gap2 > 0.0:
                t = max(s - np.sqrt(gap2), 0.0)
                if t < best:
                    best = t
        out[i] = best
    return out


def swept_sphere_ranges(ray_dirs: np.ndarray, ray_distance_m: np.ndarray, radius_m: float,
                        max_range_m: float = np.inf, cutoff_m: float = np.inf,
                        offset_m: np.ndarray | None = None) -> np.ndarray:
    """Configuration-space ranges (N,) m of a sphere of ``radius_m`` (module doc).

    ray_dirs (N, 3) unit directions (world frame); ray_distance_m (N,) ranges, a miss reads
    ``max_range_m`` or inf; ``cutoff_m``: ranges at or beyond it need not be exact (the obstacle
    policy's radius ``r``), only >= ``cutoff_m``. ``radius_m`` 0 returns the ranges unchanged.
    ``offset_m`` (3,) m, world frame: the sphere's centre sits at the sensor minus it (the sensor's
    origin less the planner's position), so every hit moves by ``offset_m`` and each ray's own
    range is its first-order value (``reexpressed_ranges``), exact for the points.
    """
    dist = np.ascontiguousarray(ray_distance_m, dtype=np.float64)
    cap = dist if offset_m is None else reexpressed_ranges(ray_dirs, dist, offset_m, max_range_m)
    if radius_m <= 0:
        return cap
    dirs = np.ascontiguousarray(ray_dirs, dtype=np.float64)
    reach = cutoff_m + 2.0 * radius_m if np.isfinite(cutoff_m) else np.inf
    if offset_m is None:
        pts = _near_points(dirs, dist, float(max_range_m), float(reach))
    else:  # the hits as seen from the planner; gather the few that move within reach
        offset = np.asarray(offset_m, dtype=np.float64)
        pts = _near_points(dirs, dist, float(max_range_m), float(reach + np.linalg.norm(offset))) + offset
    return _sweep(dirs, cap, pts, float(radius_m), float(cutoff_m))


def reexpressed_ranges(ray_dirs: np.ndarray, ray_distance_m: np.ndarray, offset_m: np.ndarray,
                       max_range_m: float) -> np.ndarray:
    """The sensor's ranges (N,) m read from a point ``offset_m`` (3,) m behind the sensor (world
    frame; the sensor's origin less that point): a hit's range grows by ``offset_m . r_i`` (exact
    for a surface facing the ray head-on), held to [0, ``max_range_m``]; a miss (or NaN) stays."""
    d = np.asarray(ray_distance_m, dtype=np.float64)
    shift = np.asarray(ray_dirs, dtype=np.float64) @ np.asarray(offset_m, dtype=np.float64)
    shifted = np.clip(d + shift, 0.0, max_range_m)
    return np.where(d < max_range_m, shifted, d)


def network_ranges(ray_dirs: np.ndarray, ray_distance_m: np.ndarray, body: BodyConfig,
                   max_range_m: float, offset_m: np.ndarray | None = None) -> np.ndarray:
    """The ranges (N,) m a direction source reads: the sensor's, or with ``body.for_network`` (and
    a radius) the swept-sphere ranges without a cutoff, exact to ``max_range_m``; both read from
    ``offset_m`` behind the sensor when given (``swept_sphere_ranges``)."""
    if not (body.for_network and body.radius_m > 0):
        return ray_distance_m if offset_m is None else reexpressed_ranges(
            ray_dirs, ray_distance_m, offset_m, max_range_m)
    return swept_sphere_ranges(ray_dirs, ray_distance_m, body.radius_m, max_range_m, offset_m=offset_m)


def near_field_ranges(point_m: np.ndarray, swept_m: np.ndarray, near_field_m: float,
                      cutoff_m: float) -> np.ndarray:
    """The ranges (..., N) m the obstacle policies read with the body in their near field alone.

    ``point_m`` the sensor's ranges d, ``swept_m`` the body's swept-sphere ranges t (same shape;
    t <= d); both clipped at ``cutoff_m`` (the policy's radius, past which a ray is ignored), so a
    miss is finite. Reads ``t + (d - t) * min(t / near_field_m, 1)``: t at contact (the body's
    barrier), d once t reaches ``near_field_m``, linear between (continuous, >= t). A NaN reading
    stays NaN for the policy's check. ``near_field_m`` 0 returns ``swept_m`` unchanged.
    """
    if near_field_m <= 0:
        return swept_m
    d, t = np.minimum(point_m, cutoff_m), np.minimum(swept_m, cutoff_m)
    return t + (d - t) * np.minimum(t / near_field_m, 1.0)


def led_ranges(ray_dirs: np.ndarray, ray_distance_m: np.ndarray, velocity_mps: np.ndarray,
               lead_s: float, cutoff_m: float) -> np.ndarray:
    """The obstacle policies' ranges (..., N) m read ``lead_s`` ahead along ``velocity_mps`` (..., 3)
    m/s (world frame, ``ray_dirs`` (N, 3) unit): a hit's range falls by ``lead_s * v . r_i`` (its
    closing over the lead; exact for a surface facing the ray head-on), held to [0, ``cutoff_m``];
    a range at or past ``cutoff_m`` (the policy's radius: ignored) or NaN stays. ``lead_s`` 0
    returns the ranges unchanged."""
    if lead_s <= 0:
        return ray_distance_m
    d = np.asarray(ray_distance_m, dtype=np.float64)
    closing = np.asarray(velocity_mps, dtype=np.float64) @ np.asarray(ray_dirs, dtype=np.float64).T
    return np.where(d < cutoff_m, np.clip(d - lead_s * closing, 0.0, cutoff_m), d)


def policy_ranges(ray_dirs: np.ndarray, point_m: np.ndarray, swept_m: np.ndarray, velocity_mps: np.ndarray,
                  body: BodyConfig, cutoff_m: float) -> tuple[np.ndarray, np.ndarray | None]:
    """(the ranges (..., N) m the obstacle policies read, those their damping term reads; None: the
    same) for ``body``: the sensor's ranges ``point_m`` and the body's swept ones ``swept_m`` blended
    in the near field (``near_field_ranges``), the damping on the swept ranges with the near
    field's brakes, both led along ``velocity_mps`` (..., 3) m/s by ``body.lead_s``
    (``led_ranges``). As ``planner.reactive.RmpPlanner`` steps and ``sim.eval.batch`` batches."""
    dist = near_field_ranges(point_m, swept_m, body.near_field_m, cutoff_m)
    dist = led_ranges(ray_dirs, dist, velocity_mps, body.lead_s, cutoff_m)
    if not body.brakes_on_swept:
        return dist, None
    return dist, led_ranges(ray_dirs, swept_m, velocity_mps, body.lead_s, cutoff_m)
