"""ESDF against analytic distances; geodesic field against analytic shortest paths."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.fields import DEFAULT_FIELD, compute_esdf, compute_geodesic, reachable_fraction
from scenes.geometry import sdf_primitives
from scenes.world import Box, Sphere, VoxelGrid, World

VOXEL = DEFAULT_FIELD.voxel_m
GOAL_R = DEFAULT_FIELD.goal_radius_m
BAND = DEFAULT_FIELD.analytic_band_m


def _random_quat(rng) -> tuple[float, ...]:
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


@pytest.fixture(scope="module")
def mixed_world():
    """Spheres and rotated boxes (one large enough to hold points deeper than the analytic band)."""
    rng = np.random.default_rng(1)
    prims = [Box((4.0, 4.0, 4.0), (3.2, 3.0, 3.4), _random_quat(rng))]
    for _ in range(6):
        c = tuple(rng.uniform(1.5, 6.5, 3))
        if rng.random() < 0.5:
            prims.append(Sphere(c, float(rng.uniform(0.3, 0.9))))
        else:
            prims.append(Box(c, tuple(rng.uniform(0.3, 1.5, 3)), _random_quat(rng)))
    w = World("mixed", (0.0, 0.0, 0.0), (8.0, 8.0, 8.0), tuple(prims))
    return w, compute_esdf(w)


def _oracle(w: World, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Analytic SDF to the primitives, and to the primitives plus the (occupied) outside of the bounds."""
    prim = sdf_primitives(pts, w.primitives)
    bounds = np.minimum(pts - w.bounds_min_m, np.asarray(w.bounds_max_m) - pts).min(-1)
    return prim, np.minimum(prim, bounds)


def test_esdf_inside_band_matches_analytic(mixed_world):
    w, esdf = mixed_world
    pts = np.random.default_rng(2).uniform(0.0, 8.0, (20000, 3))
    _, exact = _oracle(w, pts)
    got = esdf(pts)
    band = np.abs(exact) < BAND - 2 * VOXEL  # interpolation stencils fully inside the analytic band
    assert band.sum() > 5000
    assert np.abs(got - exact)[band].max() < 0.05
    clear = np.abs(exact) > 0.05
    assert np.array_equal(np.sign(got[clear]), np.sign(exact[clear]))


def test_esdf_beyond_band_matches_analytic(mixed_world):
    w, esdf = mixed_world
    pts = np.random.default_rng(3).uniform(0.0, 8.0, (40000, 3))
    prim, exact = _oracle(w, pts)
    far_outside = (prim > BAND + 2 * VOXEL) & (prim < exact + 1e-9)  # an obstacle, not the bounds, is nearest
    deep_inside = exact < -(BAND + 2 * VOXEL)
    assert far_outside.sum() > 200 and deep_inside.sum() > 20
    for sel in (far_outside, deep_inside):
        assert np.abs(esdf(pts[sel]) - exact[sel]).max() < 0.15


def test_esdf_grid_points_exact_in_band(mixed_world):
    w, esdf = mixed_world
    centers = esdf.grid.centers().reshape(-1, 3)
    prim, exact = _oracle(w, centers)
    band = np.abs(prim) <= BAND  # the analytic band is around the primitives (the bounds are exact anyway)
    assert np.allclose(esdf.distance_m.reshape(-1)[band], exact[band], atol=1e-9)


# ---------------------------------------------------------------- geodesic

WALL_X, WALL_T, WALL_TOP_Y = 5.0, 0.2, 6.0


@pytest.fixture(scope="module")
def wall_world():
    """A 10 x 10 x 2 m box; a thin wall at x = 5 from below y = 0 up to y = 6, spanning all z."""
    wall = Box((WALL_X, WALL_TOP_Y / 2 - 1.0, 1.0), (WALL_T, WALL_TOP_Y + 2.0, 4.0))
    w = World("wall", (0.0, 0.0, 0.0), (10.0, 10.0, 2.0), (wall,))
    return w, compute_esdf(w)


def _around_wall_m(s: np.ndarray, g: np.ndarray, grow_m: float) -> float:
    """Analytic shortest path from s (x < wall) to the goal ball around g (x > wall) over the wall's top
    edge, with the wall grown by ``grow_m``. The edge is a line along z: unfold it into a plane."""
    e1 = np.array([WALL_X - WALL_T / 2 - grow_m, WALL_TOP_Y + grow_m])
    e2 = np.array([WALL_X + WALL_T / 2 + grow_m, WALL_TOP_Y + grow_m])
    planar = np.linalg.norm(e1 - s[:2]) + (WALL_T + 2 * grow_m) + np.linalg.norm(g[:2] - e2)
    return float(np.hypot(planar, g[2] - s[2])) - GOAL_R


def test_geodesic_around_wall(wall_world):
    """The FMM runs on grid nodes with obstacle nodes masked (incl. the half-voxel surface closure), so
    the free path runs through the nearest free nodes: one voxel outside this grid-aligned wall. Against
    the wall grown by one voxel, first-order FMM (rmp_dl's) only overestimates: by 0.11-0.23 m on these
    7-12 m diffracted paths, so the bound is two cells plus 0.5 % of the path length."""
    _, esdf = wall_world
    goal = np.array([8.0, 2.0, 1.0])
    geo = compute_geodesic(esdf, goal)
    starts = np.random.default_rng(5).uniform([0.3, 0.3, 0.4], [4.5, 5.8, 1.6], (300, 3))
    got = geo.distance(starts)
    grown = np.array([_around_wall_m(s, goal, VOXEL) for s in starts])
    exact = np.array([_around_wall_m(s, goal, 0.0) for s in starts])
    assert (got - grown <= 2 * VOXEL + 0.005 * grown).all()
    assert (got - grown >= -0.5 * VOXEL).all() and (got > exact).all()
    assert (exact > np.linalg.norm(goal - starts, axis=1) - GOAL_R + 0.5).all()  # a real detour
    # The direction points along the first leg, at the wall's top edge.
    edge = np.c_[np.full(len(starts), WALL_X - WALL_T / 2 - VOXEL), np.full(len(starts), WALL_TOP_Y + VOXEL),
                 starts[:, 2]]
    leg = (edge - starts) / np.linalg.norm(edge - starts, axis=1, keepdims=True)
    far = np.linalg.norm(edge - starts, axis=1) > 0.5
    cos = np.sum(geo.direction_at(starts) * leg, axis=1)
    assert far.sum() > 250 and (cos[far] > 0.97).all()


def test_geodesic_free_space_is_euclidean():
    w = World("empty", (0.0, 0.0, 0.0), (6.0, 6.0, 6.0))
    esdf = compute_esdf(w)
    goal = np.array([2.0, 3.0, 2.5])
    geo = compute_geodesic(esdf, goal)
    pts = np.random.default_rng(4).uniform(0.3, 5.7, (3000, 3))
    pts = pts[np.linalg.norm(pts - goal, axis=1) > 0.5]
    expected = np.linalg.norm(pts - goal, axis=1) - GOAL_R
    assert np.abs(geo.distance(pts) - expected).max() < 2 * VOXEL
    toward = (goal - pts) / np.linalg.norm(goal - pts, axis=1, keepdims=True)
    assert (np.sum(geo.direction_at(pts) * toward, axis=1) > 0.95).all()
    # Inside the goal ball the distance is 0 and the direction still points at the goal.
    near = goal + np.array([[0.1, 0.0, 0.0], [0.0, -0.1, 0.05], [0.0, 0.0, 0.15]])
    assert np.allclose(geo.distance(near), 0.0)
    cos = np.sum(geo.direction_at(near) * -(near - goal), axis=1) / np.linalg.norm(near - goal, axis=1)
    assert (cos > 0.9).all()
    assert reachable_fraction(esdf, geo) == 1.0


def _hollow_cube(center: float, inner_half: float, t: float) -> tuple[Box, ...]:
    """Six slabs enclosing the cube |x - center| < inner_half (a sealed pocket)."""
    slabs = []
    for axis in range(3):
        for side in (-1, 1):
            c = [center] * 3
            c[axis] = center + side * (inner_half + t / 2)
            size = [2 * inner_half + 2 * t] * 3
            size[axis] = t
            slabs.append(Box(tuple(c), tuple(size)))
    return tuple(slabs)


def test_enclosed_pocket_is_unreachable():
    w = World("pocket", (0.0, 0.0, 0.0), (8.0, 8.0, 8.0), _hollow_cube(5.0, 1.0, 0.3))
    esdf = compute_esdf(w)
    geo = compute_geodesic(esdf, (2.0, 2.0, 2.0))
    centers = esdf.grid.centers()
    in_pocket = (np.abs(centers - 5.0) <= 1.0 + 1e-9).all(-1)  # incl. cells on the inner faces
    free = esdf.distance_m > DEFAULT_FIELD.surface_closure_vox * VOXEL  # beyond the surface-closure layer
    assert (free & in_pocket).sum() > 1000
    assert not geo.reachable[free & in_pocket].any()
    assert geo.reachable[free & ~in_pocket].all()
    assert reachable_fraction(esdf, geo) == pytest.approx((free & ~in_pocket).sum() / free.sum(), abs=1e-12)
    assert np.isinf(geo.distance(np.array([[5.0, 5.0, 5.0], [5.3, 4.9, 5.05]]))).all()  # inf, never nan
    assert np.isfinite(geo.distance(np.array([[3.0, 3.0, 3.0]]))).all()
    assert not geo.reachable[esdf.distance_m <= 0].any()


def test_goal_inside_obstacle_reaches_nothing():
    w = World("blocked", (0.0, 0.0, 0.0), (4.0, 4.0, 4.0), (Sphere((2.0, 2.0, 2.0), 1.0),))
    esdf = compute_esdf(w)
    geo = compute_geodesic(esdf, (2.0, 2.0, 2.0))
    assert not geo.reachable.any() and reachable_fraction(esdf, geo) == 0.0


@pytest.mark.parametrize("source", ["occupancy", "primitive"])
def test_sub_voxel_wall_still_blocks(source):
    """A wall thinner than a voxel, lying between grid nodes (a scan/mesh shell), must not leak."""
    lo, hi = (0.0, 0.0, 0.0), (4.0, 3.0, 3.0)
    if source == "occupancy":  # one 0.05 m voxel thick shell at x = 2.05, between the 0.1 m nodes
        occ = np.zeros((81, 61, 61), bool)
        occ[41] = True
        w = World("shell", lo, hi, occupancy=VoxelGrid(lo, 0.05, occ))
    else:
        w = World("foil", lo, hi, (Box((2.05, 1.5, 1.5), (0.04, 4.0, 4.0)),))
    esdf = compute_esdf(w)
    assert esdf(np.array([[2.0, 1.5, 1.5], [2.1, 1.5, 1.5]])).min() > 0  # no node lies inside the wall
    geo = compute_geodesic(esdf, (1.0, 1.5, 1.5))
    x = esdf.grid.centers()[..., 0]
    assert geo.reachable[(x < 1.95) & (esdf.distance_m > 0.05)].all()
    assert not geo.reachable[x > 2.05].any()
