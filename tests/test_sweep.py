"""Swept-sphere ranges (planner.sweep) against hand-solved and analytic geometry, and the planner
sections that use them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.base import Observation
from planner.policies import obstacle_policy_of, raycast_obstacle_policy
from planner.reactive import RmpPlanner, StraightLineDirection
from planner.registry import make_planner
from planner.sweep import BodyConfig, near_field_ranges, network_ranges, swept_sphere_ranges
from scenes.halton import halton_directions
from sim.config import resolve_config
from sim.configtree import identity_dict

R = 0.1
MISS = 10.0


def _unit(v) -> np.ndarray:
    v = np.asarray(v, float)
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def test_one_point_hand_solved():
    """One return at P = (1, 0, 0): the head-on ray reads |P| - R; a ray at perpendicular offset
    p < R from P reads s - sqrt(R^2 - p^2); rays that pass wider or point away keep their range."""
    theta = math.asin(0.05)                                   # offset 0.05 m at 1 m
    dirs = _unit([[1, 0, 0], [math.cos(theta), math.sin(theta), 0], [0.9, 0.3, 0], [-1, 0, 0]])
    dist = np.array([1.0, MISS, MISS, MISS])
    t = swept_sphere_ranges(dirs, dist, R, max_range_m=MISS)
    expect_1 = math.cos(theta) - math.sqrt(R * R - 0.05 ** 2)
    np.testing.assert_allclose(t, [0.9, expect_1, MISS, MISS], rtol=0, atol=1e-12)


def _brute(dirs: np.ndarray, dist: np.ndarray, radius_m: float) -> np.ndarray:
    """Every ray against every returned point, no culling (the definition in planner.sweep)."""
    pts, out = dirs * dist[:, None], dist.copy()
    for i, u in enumerate(dirs):
        s = pts @ u
        p2 = (pts * pts).sum(axis=1) - s * s
        m = (s > 0) & (p2 < radius_m ** 2) & (dist < MISS)
        if m.any():
            out[i] = min(out[i], np.maximum(s[m] - np.sqrt(radius_m ** 2 - p2[m]), 0.0).min())
    return out


def test_culled_sweep_is_the_brute_force_below_the_cutoff():
    """Nearest-first visiting with early exit changes no range the obstacle policy reads."""
    rng = np.random.default_rng(3)
    dirs = halton_directions(1024)
    dist = np.where(rng.random(1024) < 0.2, MISS, rng.uniform(0.05, 4.0, 1024))
    want, got = _brute(dirs, dist, R), swept_sphere_ranges(dirs, dist, R, MISS, cutoff_m=2.4)
    below = want < 2.4
    assert below.sum() > 300
    np.testing.assert_allclose(got[below], want[below], rtol=0, atol=1e-12)
    assert (got[~below] >= 2.4).all()


def test_radius_zero_and_overlap():
    dirs = _unit([[1, 0, 0], [0, 1, 0], [-1, 0, 0]])
    dist = np.array([0.05, 3.0, MISS])
    np.testing.assert_array_equal(swept_sphere_ranges(dirs, dist, 0.0, MISS), dist)
    t = swept_sphere_ranges(dirs, dist, R, MISS)
    # the body already overlaps the point at 0.05 m: no motion towards it; away from it is free
    assert t[0] == 0.0 and t[1] == pytest.approx(2.9) and t[2] == MISS


def _wall(dirs: np.ndarray, clearance_m: float) -> np.ndarray:
    """Ranges to the plane z = -clearance_m (misses read MISS)."""
    down = -dirs[:, 2]
    with np.errstate(divide="ignore"):
        d = np.where(down > 0, clearance_m / down, np.inf)
    return np.minimum(d, MISS)


@pytest.mark.parametrize("clearance_m", [0.15, 0.3])
def test_wall_reads_the_inflated_plane_near_the_body(clearance_m):
    """Against a plane the configuration-space range is (D - R)/cos(theta) for every ray; within
    0.3 m of the body the Halton samples resolve it to ~2 mm on average (the worst ray, between
    samples, by a few cm); the range minus R (``sensor.robot_radius_m``) is off by ten times more."""
    dirs = halton_directions(1024)
    t = swept_sphere_ranges(dirs, _wall(dirs, clearance_m), R, MISS, cutoff_m=2.4)
    exact = _wall(dirs, clearance_m - R)
    near = exact < 0.3
    assert near.sum() > 100
    err = np.abs(t[near] - exact[near])
    assert err.mean() < 0.004 and err.max() < 0.06
    assert (t >= exact - 1e-9).all()                         # samples of the plane: never shorter
    shifted = _wall(dirs, clearance_m) - R
    assert np.abs(shifted[near] - exact[near]).mean() > 5 * err.mean()


def test_sphere_obstacle_reads_the_inflated_sphere():
    """A ball of radius 0.4 m at 0.6 m: rays that see it meet the ball of radius 0.5 m (analytic) to
    ~1 mm; rays past its silhouette would touch its hidden side, which no ray sampled, so they read
    at least the inflated ball's range and at most their own."""
    dirs, c, rs = halton_directions(1024), np.array([0.6, 0.0, 0.0]), 0.4

    def hit(radius):
        b = dirs @ c
        disc = b * b - (c @ c - radius * radius)
        with np.errstate(invalid="ignore"):
            d = np.where((disc >= 0) & (b > 0), b - np.sqrt(disc), np.inf)
        return np.minimum(d, MISS)

    seen = hit(rs)
    t = swept_sphere_ranges(dirs, seen, R, MISS, cutoff_m=2.4)
    exact = hit(rs + R)
    front = (exact < 0.3) & (seen < MISS)
    assert front.sum() > 50 and np.abs(t[front] - exact[front]).mean() < 0.002
    assert (t >= exact - 1e-9).all() and (t <= seen).all()


def test_planner_body_section_feeds_only_the_obstacle_policy():
    """``planner.body.radius_m`` resolves into the config tree (and leaves the default's identity
    alone); the planner's obstacle term is the policy on the swept ranges."""
    base = resolve_config([("planner.name", "baseline")])
    body = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1")])
    assert body.planner.body == BodyConfig(0.1) and body.identity_hash() != base.identity_hash()
    assert "body" not in identity_dict(base)["planner"]
    expert = resolve_config([("planner.name", "expert"), ("planner.body.radius_m", "0.1")])
    assert expert.planner.body == BodyConfig(0.1)          # the privileged expert carries it too
    assert make_planner("expert", body=BodyConfig(0.1)).body_cfg == BodyConfig(0.1)
    dirs = halton_directions(1024)
    obs = Observation(np.zeros(3), np.array([0.0, 0.0, -0.3]), dirs, _wall(dirs, 0.2), MISS)
    planner = make_planner("baseline", body=BodyConfig(0.1))
    planner.reset(None, np.array([0.0, 0.0, -5.0]))
    got = planner.step(obs).terms[0]
    want = raycast_obstacle_policy(dirs, swept_sphere_ranges(dirs, obs.ray_distance_m, R, MISS, 2.4),
                                   obs.velocity_mps, planner.obstacle_cfg, MISS)
    np.testing.assert_allclose(got.A, want.A, rtol=1e-12)
    point = obstacle_policy_of(obs, planner.obstacle_cfg)
    # the wall, inflated by the body, is nearer along every ray: more weight, a stronger push up
    assert np.trace(want.A) > 1.1 * np.trace(point.A) and want.Af[2] > 1.1 * point.Af[2] > 0


def test_body_config_rejects_bad_radius():
    with pytest.raises(ValueError, match="radius_m"):
        BodyConfig(-0.1)


@pytest.mark.parametrize("bad", [np.nan, -0.5])
def test_bad_readings_are_rejected_through_the_sweep(bad):
    """The sweep keeps a NaN or negative reading in its ray, so the obstacle policy rejects it."""
    dirs = halton_directions(1024)
    dist = np.full(1024, 1.0)
    dist[5] = bad
    obs = Observation(np.zeros(3), np.zeros(3), dirs, dist, MISS)
    with pytest.raises(ValueError, match="bad ray observation"):
        obstacle_policy_of(obs, body_radius_m=R)


class _Recording(StraightLineDirection):
    """The baseline's direction, recording the ranges each call was handed."""

    def __init__(self) -> None:
        super().__init__()
        self.seen: list[np.ndarray] = []

    def direction(self, obs, goal_m):
        self.seen.append(obs.ray_distance_m.copy())
        return super().direction(obs, goal_m)


def test_for_network_hands_the_direction_source_the_uncut_swept_ranges():
    """``BodyConfig.for_network``: the direction source reads the swept ranges to the sensor's range
    (no cutoff: a wall 3 m off reads ~2.9 m along the rays through its inflated plane, not the
    point's 3 m); off, the sensor's ranges. The obstacle term is the same either way (exact below
    the policy's cutoff)."""
    dirs = halton_directions(1024)
    obs = Observation(np.zeros(3), np.zeros(3), dirs, _wall(dirs, 3.0), MISS)
    terms = []
    for body in (BodyConfig(R), BodyConfig(R, for_network=True)):
        src = _Recording()
        planner = RmpPlanner("baseline", src, body=body)
        planner.reset(None, np.array([5.0, 0.0, 0.0]))
        terms.append(planner.step(obs).terms[0])
        got = src.seen[-1]
        if body.for_network:
            want = _brute(dirs, obs.ray_distance_m, R)
            np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
            np.testing.assert_array_equal(got, network_ranges(dirs, obs.ray_distance_m, body, MISS))
            down = obs.ray_distance_m < MISS
            assert (got[down] < obs.ray_distance_m[down] - 0.09).all()
        else:
            np.testing.assert_array_equal(got, obs.ray_distance_m)
    np.testing.assert_allclose(terms[0].A, terms[1].A, rtol=1e-12, atol=1e-15)
    with pytest.raises(ValueError, match="for_network"):
        BodyConfig(R, for_network=1)


def test_margin_widens_only_the_obstacle_policy_sphere():
    """``BodyConfig.margin_m`` (the ``+marginN`` rungs): the obstacle term reads the ranges of the
    sphere of radius + margin (against a plane at 0.3 m, the head-on ray reads 0.3 - 0.13 m, the
    inflated plane's analytic range), while the direction source keeps the body's own swept ranges;
    margin 0 leaves the config's identity and the planner's step as they were."""
    dirs = halton_directions(1024)
    obs = Observation(np.zeros(3), np.zeros(3), dirs, _wall(dirs, 0.3), MISS)
    src = _Recording()
    body = BodyConfig(R, for_network=True, margin_m=0.03)
    planner = RmpPlanner("baseline", src, body=body)
    planner.reset(None, np.array([5.0, 0.0, 0.0]))
    got = planner.step(obs).terms[0]
    wide = swept_sphere_ranges(dirs, obs.ray_distance_m, R + 0.03, MISS, 2.4)
    down = int(np.argmax(-dirs[:, 2]))
    assert wide[down] == pytest.approx(0.3 - 0.13, abs=0.01)
    want = raycast_obstacle_policy(dirs, wide, obs.velocity_mps, planner.obstacle_cfg, MISS)
    np.testing.assert_allclose(got.A, want.A, rtol=1e-12)
    np.testing.assert_allclose(src.seen[-1], _brute(dirs, obs.ray_distance_m, R), rtol=0, atol=1e-12)
    narrow = RmpPlanner("baseline", StraightLineDirection(), body=BodyConfig(R, for_network=True))
    narrow.reset(None, np.array([5.0, 0.0, 0.0]))
    assert np.trace(got.A) > 1.05 * np.trace(narrow.step(obs).terms[0].A)   # nearer: more weight
    plain = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1")])
    zero = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1"),
                           ("planner.body.margin_m", "0")])
    wider = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1"),
                            ("planner.body.margin_m", "0.03")])
    assert zero.identity_hash() == plain.identity_hash() != wider.identity_hash()
    with pytest.raises(ValueError, match="margin_m"):
        BodyConfig(R, margin_m=-0.01)


def test_near_field_ranges_hand_solved():
    """``near_field_ranges``: the swept range at contact, the sensor's once the swept range reaches
    the near field, linear between; clipped at the cutoff (a miss is finite), NaN kept, 0 = off."""
    d = np.array([0.1, 0.3, 0.5, 1.0, MISS, np.nan])
    t = np.array([0.0, 0.2, 0.4, 0.9, 0.35, np.nan])
    got = near_field_ranges(d, t, near_field_m=0.4, cutoff_m=2.4)
    want = [0.0, 0.2 + 0.1 * 0.5, 0.5, 1.0, 0.35 + (2.4 - 0.35) * 0.875]
    np.testing.assert_allclose(got[:5], want, rtol=0, atol=1e-12)
    assert np.isnan(got[5])
    assert near_field_ranges(d, t, 0.0, 2.4) is t
    with pytest.raises(ValueError, match="near_field_m"):
        BodyConfig(R, near_field_m=-0.1)


@pytest.mark.parametrize("for_network", [False, True])
def test_near_field_keeps_the_point_far_and_the_body_near(for_network):
    """With ``near_field_m`` 0.3 the obstacle term against a plane 1 m off is the point robot's
    (every ray's swept range is past 0.3 m, so it reads the sensor's), and against a plane 0.15 m
    off it is the body's lever's on every ray whose swept range is ~0 (a barrier no weaker than
    the full lever's head-on); the config hash changes only when the field is set."""
    dirs = halton_directions(1024)
    body = BodyConfig(R, for_network=for_network, near_field_m=0.3)
    planner = RmpPlanner("baseline", StraightLineDirection(), body=body)
    full = RmpPlanner("baseline", StraightLineDirection(), body=BodyConfig(R, for_network=for_network))
    for p in (planner, full):
        p.reset(None, np.array([5.0, 0.0, 0.0]))
    far = Observation(np.zeros(3), np.zeros(3), dirs, _wall(dirs, 1.0), MISS)
    point = obstacle_policy_of(far, planner.obstacle_cfg)
    np.testing.assert_allclose(planner.step(far).terms[0].A, point.A, rtol=1e-12)
    assert np.trace(full.step(far).terms[0].A) > 1.05 * np.trace(point.A)
    near = Observation(np.zeros(3), np.zeros(3), dirs, _wall(dirs, 0.15), MISS)
    got, lever = planner.step(near).terms[0], full.step(near).terms[0]
    assert np.trace(obstacle_policy_of(near, planner.obstacle_cfg).A) < np.trace(got.A) <= np.trace(lever.A)
    assert got.f[2] == pytest.approx(lever.f[2], rel=0.2)   # the head-on barrier stays the body's
    plain = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1")])
    near_cfg = resolve_config([("planner.name", "baseline"), ("planner.body.radius_m", "0.1"),
                               ("planner.body.near_field_m", "0.3")])
    assert near_cfg.planner.body.near_field_m == 0.3 and near_cfg.identity_hash() != plain.identity_hash()


def test_near_field_brakes_damp_on_the_body_ranges():
    """``near_field_brakes``: closing on a plane 1 m off at 1 m/s, the damping term reads the body's
    swept ranges while the repulsion and weight keep the near field's (the sensor's, out here):
    the push back is the near-field planner's plus exactly the extra damping, by hand per ray; at
    rest (no closing speed) the brakes change nothing."""
    dirs = halton_directions(1024)
    wall = _wall(dirs, 1.0)
    brakes = RmpPlanner("baseline", StraightLineDirection(),
                        body=BodyConfig(R, near_field_m=0.3, near_field_brakes=True))
    near = RmpPlanner("baseline", StraightLineDirection(), body=BodyConfig(R, near_field_m=0.3))
    for p in (brakes, near):
        p.reset(None, np.array([5.0, 0.0, 0.0]))
    cfg = near.obstacle_cfg
    swept = swept_sphere_ranges(dirs, wall, R, MISS, cfg.radius_m)
    moving = Observation(np.zeros(3), np.array([0.0, 0.0, -1.0]), dirs, wall, MISS)
    got = brakes.step(moving).terms[0]
    active = wall < cfg.radius_m
    closing = np.maximum(-dirs[:, 2], 0.0)
    damp = cfg.eta_damp / (swept / cfg.nu_damp_m + cfg.eps_damp) * closing ** 2
    k = cfg.eta_rep * np.exp(-wall / cfg.nu_rep_m) + damp
    h = k + cfg.c_soft * np.log1p(np.exp(-2 * cfg.c_soft * k))
    c = np.where(active, (1 - wall / cfg.radius_m) ** 2 * (k / h) ** 2 / len(dirs), 0.0)
    np.testing.assert_allclose(got.A, np.einsum("i,ij,ik->jk", c, dirs, dirs), rtol=1e-10)
    assert got.f[2] > 1.05 * near.step(moving).terms[0].f[2] > 0   # brakes harder, upwards
    rest = Observation(np.zeros(3), np.zeros(3), dirs, wall, MISS)
    np.testing.assert_allclose(brakes.step(rest).terms[0].A, near.step(rest).terms[0].A, rtol=1e-12)


def test_near_field_with_a_margin_blends_the_wider_sphere():
    """A margin with the near field: the policies read the blend of the body-plus-margin sphere's
    swept ranges (0.13 m) with the sensor's, while the network keeps the body's own (0.1 m)."""
    dirs = halton_directions(1024)
    obs = Observation(np.zeros(3), np.zeros(3), dirs, _wall(dirs, 0.3), MISS)
    src = _Recording()
    body = BodyConfig(R, for_network=True, margin_m=0.03, near_field_m=0.3)
    planner = RmpPlanner("baseline", src, body=body)
    planner.reset(None, np.array([5.0, 0.0, 0.0]))
    got = planner.step(obs).terms[0]
    wide = swept_sphere_ranges(dirs, obs.ray_distance_m, R + 0.03, MISS, 2.4)
    want = raycast_obstacle_policy(dirs, near_field_ranges(obs.ray_distance_m, wide, 0.3, 2.4),
                                   obs.velocity_mps, planner.obstacle_cfg, MISS)
    np.testing.assert_allclose(got.A, want.A, rtol=1e-12)
    np.testing.assert_allclose(src.seen[-1], _brute(dirs, obs.ray_distance_m, R), rtol=0, atol=1e-12)
