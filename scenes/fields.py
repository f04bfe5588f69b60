"""Distance fields on a regular grid: the ESDF, the geodesic and the clearance (travel-time) fields.

The geodesic field follows the paper's code (ethz-asl/rmp_dl): a 0.1 m grid, ``skfmm.travel_time``
with speed 1 in free space and 0 inside (optionally inflated) obstacles, a goal zero contour of
0.2 m radius, first order. Grid cell ``[i, j, k]`` has its centre at ``origin_m + (i, j, k) * voxel_m``
(world frame).

The clearance field (issue 12 §3) is the same FMM with a speed that falls near obstacles
(``clearance_speed``), so its direction prefers progress through open space to the shortest path
through a narrow opening. Both are privileged: they use the full map and serve only the experts and
training.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import skfmm
from scipy import ndimage

from scenes.geometry import quat_to_mat, sdf_primitive
from scenes.world import Box, World


@dataclass(frozen=True)
class FieldConfig:
    voxel_m: float = 0.1            # rmp_dl geodesic/ESDF voxel size
    goal_radius_m: float = 0.2      # zero contour of the FMM around the goal
    inflation_m: float = 0.0        # obstacles grown by this much for the geodesic field
    fmm_order: int = 1              # first-order FMM, as rmp_dl
    analytic_band_m: float = 1.0    # exact primitive SDF within this band; EDT beyond
    # Geodesic nodes within this many voxels of a surface are blocked (a voxel the surface crosses is
    # occupied), so surfaces thinner than a voxel -- mesh and scan shells -- stay watertight for the FMM.
    surface_closure_vox: float = 0.5


DEFAULT_FIELD = FieldConfig()


@dataclass(frozen=True)
class ClearanceFieldConfig:
    """Speed map of the clearance field: ``speed = clip(esdf_m / saturation_m, min_speed, 1)``.

    Unitless speed (1 = the geodesic field's speed) as a function of the ESDF (m, the geometric one,
    not inflated by ``FieldConfig.inflation_m``): 1 at a clearance of ``saturation_m`` or more,
    falling linearly towards obstacles, never below ``min_speed`` (so every free node stays reachable).
    With the defaults an opening narrower than 1 m costs extra (a node 0.2 m from a surface costs 2.5
    times its length, one at the 0.05 m surface-closure layer 10 times), while the middle 1.5-2 m of
    a 2.5-3 m storey keeps full speed. (With 1.0 m, the expert avoidance's repulsion length, floor
    and ceiling alone slow nearly all of a storey: in an open ``traps`` hall (one world, 1024 positions)
    the clearance label then turns a median 37 degrees from the geodesic one, mostly vertically,
    against 15 degrees at 0.5 m.)
    """

    saturation_m: float = 0.5   # clearance (m) beyond which the speed is 1 (the geodesic field's)
    min_speed: float = 0.1      # floor of the speed, at clearances <= min_speed * saturation_m

    def __post_init__(self) -> None:
        if not self.saturation_m > 0:
            raise ValueError(f"saturation_m must be > 0, got {self.saturation_m}")
        if not 0 < self.min_speed <= 1:
            raise ValueError(f"min_speed must be in (0, 1], got {self.min_speed}")


DEFAULT_CLEARANCE = ClearanceFieldConfig()


@dataclass(frozen=True, eq=False)
class Grid:
    """A regular grid: ``origin_m`` (3,) centre of cell 0, ``voxel_m``, ``shape`` (3,)."""

    origin_m: np.ndarray
    voxel_m: float
    shape: tuple[int, int, int]

    @staticmethod
    def covering(lo_m, hi_m, voxel_m: float) -> Grid:
        lo, hi = np.asarray(lo_m, float), np.asarray(hi_m, float)
        shape = tuple(int(s) for s in np.ceil((hi - lo) / voxel_m).astype(int) + 1)
        return Grid(lo, voxel_m, shape)

    def centers(self) -> np.ndarray:
        """Cell centres (nx, ny, nz, 3) in metres."""
        axes = [self.origin_m[a] + self.voxel_m * np.arange(self.shape[a]) for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def to_index(self, points_m: np.ndarray) -> np.ndarray:
        """Continuous cell coordinates (N, 3) of world points (N, 3)."""
        return (np.atleast_2d(points_m) - self.origin_m) / self.voxel_m


def trilinear(values: np.ndarray, grid: Grid, points_m: np.ndarray) -> np.ndarray:
    """Trilinearly interpolate ``values`` (nx, ny, nz, ...) at points (N, 3); clamps to the grid."""
    idx = grid.to_index(points_m)
    hi = np.asarray(grid.shape) - 1
    idx = np.clip(idx, 0, hi)
    i0 = np.minimum(np.floor(idx).astype(int), np.maximum(hi - 1, 0))
    t = idx - i0
    out = 0.0
    for corner in range(8):
        bits = np.array([(corner >> a) & 1 for a in range(3)])
        w = np.prod(np.where(bits, t, 1 - t), axis=-1)
        ijk = np.minimum(i0 + bits, hi)
        v = values[ijk[:, 0], ijk[:, 1], ijk[:, 2]]
        out = out + (w.reshape(w.shape + (1,) * (v.ndim - 1)) * v)
    return out


@dataclass(frozen=True, eq=False)
class Esdf:
    """Euclidean signed distance (m) on ``grid``: positive in free space, negative inside."""

    grid: Grid
    distance_m: np.ndarray

    def __call__(self, points_m: np.ndarray) -> np.ndarray:
        """Signed distance (N,) at world points (N, 3), trilinear."""
        return trilinear(self.distance_m, self.grid, points_m)

    def free_mask(self, margin_m: float = 0.0) -> np.ndarray:
        return self.distance_m > margin_m


def field_grid(world: World, voxel_m: float) -> Grid:
    return Grid.covering(world.bounds_min_m, world.bounds_max_m, voxel_m)


def _edt_signed(occupied: np.ndarray, voxel_m: float) -> np.ndarray:
    """Signed EDT (m) of a boolean grid: + outside, - inside, measured between cell centres."""
    outside = ndimage.distance_transform_edt(~occupied, sampling=voxel_m)
    inside = ndimage.distance_transform_edt(occupied, sampling=voxel_m)
    return np.where(occupied, -inside + 0.5 * voxel_m, outside - 0.5 * voxel_m)


def _primitive_window(p, grid: Grid, band_m: float) -> tuple[slice, ...]:
    """Index window of the grid around a primitive's world AABB, grown by ``band_m``."""
    if isinstance(p, Box):
        half = np.abs(quat_to_mat(p.quat_wxyz)) @ (0.5 * np.asarray(p.size_m))
    else:
        half = np.full(3, p.radius_m)
    reach = half + band_m
    lo = np.floor(grid.to_index(np.asarray(p.center_m) - reach)[0]).astype(int)
    hi = np.ceil(grid.to_index(np.asarray(p.center_m) + reach)[0]).astype(int) + 1
    lo = np.clip(lo, 0, grid.shape)
    hi = np.clip(hi, 0, grid.shape)
    return tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))


def _primitive_esdf(world: World, grid: Grid, band_m: float) -> np.ndarray:
    """Exact SDF to the primitives within ``band_m``, EDT-based beyond."""
    centers = grid.centers()
    occupied = np.zeros(grid.shape, bool)
    exact = np.full(grid.shape, np.inf)
    for p in world.primitives:
        win = _primitive_window(p, grid, band_m)
        pts = centers[win]
        d = sdf_primitive(pts.reshape(-1, 3), p).reshape(pts.shape[:3])
        exact[win] = np.minimum(exact[win], d)
        occupied[win] |= d < 0
    far = _edt_signed(occupied, grid.voxel_m)
    return np.where(np.abs(exact) <= band_m, exact, far)


def _occupancy_esdf(world: World, grid: Grid) -> np.ndarray:
    """Signed distance from the scan occupancy (unobserved counts as occupied), sampled onto ``grid``."""
    occ = world.occupancy
    native = Grid(np.asarray(occ.origin_m, float), occ.voxel_m, occ.occupied.shape)
    # Pad with occupied cells so the map's border (unknown beyond) is an obstacle.
    padded = np.pad(occ.occupied, 1, constant_values=True)
    sd = _edt_signed(padded, occ.voxel_m)[1:-1, 1:-1, 1:-1]
    return trilinear(sd, native, grid.centers().reshape(-1, 3)).reshape(grid.shape)


def compute_esdf(world: World, cfg: FieldConfig = DEFAULT_FIELD) -> Esdf:
    """ESDF (m) of a world on a ``cfg.voxel_m`` grid over its bounds.

    Primitives use their analytic signed distance; scans use the EDT of their occupancy grid, so
    unobserved space is never free. Space outside the bounds is treated as occupied.
    """
    grid = field_grid(world, cfg.voxel_m)
    dist = np.full(grid.shape, np.inf)
    if world.primitives:
        dist = np.minimum(dist, _primitive_esdf(world, grid, cfg.analytic_band_m))
    if world.occupancy is not None:
        dist = np.minimum(dist, _occupancy_esdf(world, grid))
    if not np.isfinite(dist).any():
        dist = _bounds_distance(grid)
    return Esdf(grid, np.minimum(dist, _bounds_distance(grid)))


def _bounds_distance(grid: Grid) -> np.ndarray:
    """Distance (m) of each cell centre to the grid's outer boundary (walls of an empty box)."""
    out = np.full(grid.shape, np.inf)
    for a in range(3):  # per axis on a broadcast 1-D array: no (nx, ny, nz, 3) temporary
        x = grid.voxel_m * np.arange(grid.shape[a])
        d = np.minimum(x, x[-1] - x).reshape([-1 if b == a else 1 for b in range(3)])
        np.minimum(out, d, out=out)
    return out


@dataclass(frozen=True, eq=False)
class GeodesicField:
    """Travel time (= geodesic distance, m) to ``goal_m`` through free space, and its direction.

    ``distance_m`` is ``inf`` in obstacles and in free space the goal cannot be reached from.
    ``direction`` (nx, ny, nz, 3) is the unit negative gradient (zero where undefined).
    """

    grid: Grid
    goal_m: np.ndarray
    distance_m: np.ndarray
    direction: np.ndarray

    @property
    def reachable(self) -> np.ndarray:
        return np.isfinite(self.distance_m)

    def distance(self, points_m: np.ndarray) -> np.ndarray:
        """Geodesic distance (N,) at world points, trilinear; inf if a corner of nonzero weight is
        unreachable (never nan)."""
        finite = self.reachable
        d = trilinear(np.where(finite, self.distance_m, 0.0), self.grid, points_m)
        ok = trilinear(finite.astype(np.float64), self.grid, points_m) > 1.0 - 1e-9
        return np.where(ok, d, np.inf)

    def direction_at(self, points_m: np.ndarray) -> np.ndarray:
        """Unit geodesic direction (N, 3) at world points (trilinear, renormalised)."""
        d = trilinear(self.direction, self.grid, points_m)
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        return np.divide(d, n, out=np.zeros_like(d), where=n > 1e-9)


def _one_sided_gradient(t: np.ndarray, valid: np.ndarray, voxel_m: float) -> np.ndarray:
    """Gradient (nx, ny, nz, 3) of ``t`` using only valid neighbours (central where both exist)."""
    grad = np.zeros(t.shape + (3,))
    for a in range(3):
        fwd = np.full(t.shape, np.nan)
        bwd = np.full(t.shape, np.nan)
        sl_lo = [slice(None)] * 3
        sl_hi = [slice(None)] * 3
        sl_lo[a], sl_hi[a] = slice(0, -1), slice(1, None)
        both = valid[tuple(sl_lo)] & valid[tuple(sl_hi)]
        with np.errstate(invalid="ignore"):
            diff = np.where(both, t[tuple(sl_hi)] - t[tuple(sl_lo)], np.nan) / voxel_m
        fwd[tuple(sl_lo)] = diff
        bwd[tuple(sl_hi)] = diff
        g = np.where(np.isnan(fwd), bwd, np.where(np.isnan(bwd), fwd, 0.5 * (fwd + bwd)))
        grad[..., a] = np.nan_to_num(g)
    return grad


def geodesic_blocked(esdf: Esdf, cfg: FieldConfig = DEFAULT_FIELD) -> np.ndarray:
    """Nodes (nx, ny, nz) the FMM treats as obstacle: ESDF <= inflation + surface closure."""
    return esdf.distance_m <= cfg.inflation_m + cfg.surface_closure_vox * esdf.grid.voxel_m


def _goal_contour(grid: Grid, goal: np.ndarray, cfg: FieldConfig) -> np.ndarray:
    """Level set (nx, ny, nz) of the goal ball of ``cfg.goal_radius_m``: negative inside; at least
    the goal's nearest cell is inside."""
    phi = np.linalg.norm(grid.centers() - goal, axis=-1) - cfg.goal_radius_m
    if not (phi < 0).any():  # the goal contour must cover at least one cell
        phi[tuple(np.clip(np.round(grid.to_index(goal)[0]).astype(int), 0, np.asarray(grid.shape) - 1))] = -1
    return phi


def _travel_time_field(esdf: Esdf, goal_m, cfg: FieldConfig, speed: np.ndarray) -> GeodesicField:
    """``skfmm.travel_time`` (s at the given unitless ``speed`` (nx, ny, nz) > 0, i.e. metres of
    equivalent length) from the goal ball through the nodes not ``geodesic_blocked``."""
    grid = esdf.grid
    goal = np.asarray(goal_m, dtype=float)
    obstacle = geodesic_blocked(esdf, cfg)
    phi = np.ma.MaskedArray(_goal_contour(grid, goal, cfg), mask=obstacle)
    if (~obstacle & (phi.data < 0)).any():
        tt = skfmm.travel_time(phi, speed, dx=grid.voxel_m, order=cfg.fmm_order)
        t = np.ma.filled(tt.astype(float), np.inf)
    else:  # goal inside an obstacle: nothing is reachable
        t = np.full(grid.shape, np.inf)
    # skfmm's travel time is unsigned (it grows again inside the goal contour): sign it so the
    # direction keeps pointing at the goal inside the goal ball; the distance itself is clamped at 0.
    t = np.where(obstacle, np.inf, np.where(phi.data < 0, -t, t))
    grad = _one_sided_gradient(t, np.isfinite(t), grid.voxel_m)
    norm = np.linalg.norm(grad, axis=-1, keepdims=True)
    direction = np.divide(-grad, norm, out=np.zeros_like(grad), where=norm > 1e-9)
    return GeodesicField(grid, goal, np.maximum(t, 0.0), direction)


def compute_geodesic(esdf: Esdf, goal_m, cfg: FieldConfig = DEFAULT_FIELD) -> GeodesicField:
    """Geodesic field to ``goal_m`` (3,) with ``skfmm.travel_time`` (speed 1 free, 0 obstacles)."""
    return _travel_time_field(esdf, goal_m, cfg, np.ones(esdf.grid.shape))


def clearance_speed(esdf_m: np.ndarray, cfg: ClearanceFieldConfig = DEFAULT_CLEARANCE) -> np.ndarray:
    """Unitless FMM speed ``clip(esdf_m / saturation_m, min_speed, 1)`` of ESDF values (m); non-
    decreasing in the ESDF."""
    return np.clip(np.asarray(esdf_m, float) / cfg.saturation_m, cfg.min_speed, 1.0)


def compute_clearance(esdf: Esdf, goal_m, cfg: FieldConfig = DEFAULT_FIELD,
                      clearance: ClearanceFieldConfig = DEFAULT_CLEARANCE) -> GeodesicField:
    """Clearance field to ``goal_m`` (3,): the geodesic field's FMM (same goal contour, same blocked
    nodes, hence the same reachable set) at the speed ``clearance_speed(esdf)``.

    ``distance_m`` is the travel time in seconds at a maximum speed of 1 m/s, i.e. metres of
    equivalent length (>= the geodesic distance; equal where every path stays ``saturation_m`` clear);
    ``direction`` is its unit negative gradient, usable wherever a geodesic field is.
    """
    return _travel_time_field(esdf, goal_m, cfg, clearance_speed(esdf.distance_m, clearance))


def reachable_fraction(esdf: Esdf, geo: GeodesicField, cfg: FieldConfig = DEFAULT_FIELD) -> float:
    """Fraction of free cells from which the goal is reachable. Free: ESDF beyond the surface-closure
    layer (``cfg.surface_closure_vox`` voxels), i.e. not blocked by the surface itself; cells blocked
    only by ``cfg.inflation_m`` still count as free (and unreachable)."""
    free = esdf.distance_m > cfg.surface_closure_vox * esdf.grid.voxel_m
    return float((geo.reachable & free).sum() / max(free.sum(), 1))
