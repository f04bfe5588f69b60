"""The clearance field (scenes.fields.compute_clearance) against oracles, and the label choice."""

from __future__ import annotations

import numpy as np
import pytest

from scenes.fields import (
    DEFAULT_CLEARANCE,
    DEFAULT_FIELD,
    ClearanceFieldConfig,
    clearance_speed,
    compute_clearance,
    compute_esdf,
    compute_geodesic,
)
from scenes.geometry import sdf_primitives
from scenes.world import Box, World

VOXEL = DEFAULT_FIELD.voxel_m
GOAL_R = DEFAULT_FIELD.goal_radius_m


def test_speed_map_is_monotone_and_saturates():
    cfg = ClearanceFieldConfig(saturation_m=0.8, min_speed=0.25)
    d = np.sort(np.random.default_rng(0).uniform(-1.0, 3.0, 5000))
    s = clearance_speed(d, cfg)
    assert (np.diff(s) >= 0).all() and s.min() == 0.25 and s.max() == 1.0
    assert np.allclose(s[d >= 0.8], 1.0) and np.allclose(s[d <= 0.2], 0.25)
    mid = (d > 0.2) & (d < 0.8)
    assert np.allclose(s[mid], d[mid] / 0.8)
    for bad in ({"saturation_m": 0.0}, {"min_speed": 0.0}, {"min_speed": 1.5}):
        with pytest.raises(ValueError):
            ClearanceFieldConfig(**bad)


def test_empty_box_far_from_walls_is_the_straight_line():
    """Speed 1 everywhere beyond ``saturation_m`` of the walls: within 1.5 m of the bounds of an 8 m
    box around its centre every straight path stays > 1 m clear, so the travel time is the Euclidean
    distance (the geodesic field's, node for node) and the direction the straight line."""
    esdf = compute_esdf(World("empty", (0.0, 0.0, 0.0), (8.0, 8.0, 8.0)))
    goal = np.array([4.0, 4.0, 4.0])
    cl, geo = compute_clearance(esdf, goal), compute_geodesic(esdf, goal)
    assert DEFAULT_CLEARANCE.saturation_m <= 1.0
    pts = goal + np.random.default_rng(1).uniform(-2.5, 2.5, (4000, 3))
    r = np.linalg.norm(pts - goal, axis=1)
    pts, r = pts[(r > 0.5) & (r < 2.5)], r[(r > 0.5) & (r < 2.5)]
    assert len(pts) > 1000
    assert np.abs(cl.distance(pts) - (r - GOAL_R)).max() < 2 * VOXEL
    assert np.allclose(cl.distance(pts), geo.distance(pts), atol=1e-9)
    cos = np.sum(cl.direction_at(pts) * (goal - pts) / r[:, None], axis=1)
    assert (cos > 0.95).all()
    # Near the walls the speed falls: never faster than the geodesic, same reachable set.
    assert np.array_equal(cl.reachable, geo.reachable)
    both = geo.reachable
    assert (cl.distance_m[both] >= geo.distance_m[both] - 1e-9).all()
    # 0.2 m from three walls: the clearance grows at most 1 m per metre, so reaching 0.5 m costs at
    # least the integral of (0.5 / d - 1) over d in [0.2, 0.5] = 0.16 m more than the geodesic.
    corner = np.array([[0.2, 0.2, 0.2]])
    assert cl.distance(corner)[0] > geo.distance(corner)[0] + 0.1


# ---------------------------------------------------------------- a wall with two gaps

H = 2.4                                     # room height: 1.2 m clear of floor and ceiling mid-height
START, GOAL = np.array([2.0, 4.0, 1.2]), np.array([6.0, 4.0, 1.2])
WALL_T = 0.4                                # the wall x in [3.8, 4.2]
NARROW, WIDE = (3.8, 4.2), (4.6, 6.6)       # its gaps (y, m): 0.4 m on the straight line, 2 m beside


def _slab(y0: float, y1: float) -> Box:
    return Box((4.0, 0.5 * (y0 + y1), H / 2), (WALL_T, y1 - y0, H + 2.0))


GAP_PRIMS = (_slab(-1.0, NARROW[0]), _slab(NARROW[1], WIDE[0]), _slab(WIDE[1], 9.0))
NARROW_ROUTE = [START, GOAL]                                           # straight, 4.0 m
# Through the wide gap, DEFAULT_CLEARANCE.saturation_m (0.5 m) clear of the wall and its jambs.
_Y, _X = WIDE[0] + 0.5, 4.0 - WALL_T / 2 - 0.5
WIDE_ROUTE = [START, np.array([_X, _Y, 1.2]), np.array([8.0 - _X, _Y, 1.2]), GOAL]
SHORTEST_WIDE_M = 2 * np.hypot(2.0 - WALL_T / 2, WIDE[0] - 4.0) + WALL_T  # round the near jambs


@pytest.fixture(scope="module")
def gap_fields():
    esdf = compute_esdf(World("gaps", (0.0, 0.0, 0.0), (8.0, 8.0, H), GAP_PRIMS))
    return compute_geodesic(esdf, GOAL), compute_clearance(esdf, GOAL)


def _route_cost(route, n: int = 4000) -> tuple[float, float]:
    """(length m, clearance travel time s) along a polyline, from the analytic SDF (walls and bounds)."""
    length = cost = 0.0
    for a, b in zip(route[:-1], route[1:], strict=True):
        p = a + (b - a) * ((np.arange(n) + 0.5) / n)[:, None]
        sdf = np.minimum(sdf_primitives(p, GAP_PRIMS), np.minimum(p, np.array([8.0, 8.0, H]) - p).min(-1))
        seg = float(np.linalg.norm(b - a))
        length, cost = length + seg, cost + float(np.sum(seg / n / clearance_speed(sdf)))
    return length, cost


def _wall_crossing_y(field, step_m: float = 0.05) -> float:
    """y where the path that follows ``field``'s direction from START crosses the wall's mid-plane."""
    p = START.copy()
    for _ in range(2000):
        q = p + step_m * field.direction_at(p[None])[0]
        if (p[0] - 4.0) * (q[0] - 4.0) <= 0:
            return float(q[1])
        p = q
    raise AssertionError("the path never crossed the wall")


def test_two_gaps_analytic_route_costs():
    """The oracle (default speed map): the narrow gap is the shorter route (4.0 m against >= 4.19 m
    round the wide gap's near jambs, a 5 % detour) but the costlier one at the clearance speed: its
    centreline is at most 0.2 m clear (speed <= 0.4) through the 0.4 m thick wall and < 0.5 m clear
    for ~1 m more, while the wide route stays 0.5 m clear (cost = length, 4.81 m)."""
    assert DEFAULT_CLEARANCE.saturation_m == 0.5
    n_len, n_cost = _route_cost(NARROW_ROUTE)
    w_len, w_cost = _route_cost(WIDE_ROUTE)
    assert n_len == pytest.approx(4.0) and n_len < SHORTEST_WIDE_M - 0.15 and SHORTEST_WIDE_M < w_len
    assert n_cost > n_len + WALL_T * (1 / 0.4 - 1)  # the wall crossing alone, at speed <= 0.4
    assert w_cost == pytest.approx(w_len, abs=1e-6) and w_cost < n_cost - 0.4


def test_geodesic_takes_the_narrow_gap_clearance_the_wide_one(gap_fields):
    geo, cl = gap_fields
    _, w_cost = _route_cost(WIDE_ROUTE)
    assert geo.distance(START[None])[0] == pytest.approx(4.0 - GOAL_R, abs=2 * VOXEL)
    assert NARROW[0] < _wall_crossing_y(geo) < NARROW[1]
    assert WIDE[0] < _wall_crossing_y(cl) < WIDE[1]
    # The FMM's clearance time (to the goal ball) is at most the wide route's cost (an upper bound
    # on the optimum) plus first-order FMM's overestimate (as test_fields: two cells + 0.5 %), below
    # the narrow centreline's, and above the shortest wide-gap path's length (speed <= 1).
    t = cl.distance(START[None])[0]
    _, n_cost = _route_cost(NARROW_ROUTE)
    assert SHORTEST_WIDE_M - GOAL_R - VOXEL < t < w_cost - GOAL_R + 2 * VOXEL + 0.005 * w_cost
    assert t < n_cost - GOAL_R - 0.3
    assert geo.direction_at(START[None])[0] @ np.array([1.0, 0.0, 0.0]) > 0.99
    assert cl.direction_at(START[None])[0][1] > 0.5  # heads for the wide gap (+y)


# ---------------------------------------------------------------- the clearance expert

def test_expert_clearance_follows_its_own_field(gap_fields):
    from types import SimpleNamespace

    from planner.base import Observation
    from planner.policies import EXPERT_OBSTACLE
    from planner.registry import make_planner

    _, cl = gap_fields
    esdf = compute_esdf(World("gaps", (0.0, 0.0, 0.0), (8.0, 8.0, H), GAP_PRIMS))

    def no_geodesic(goal_m):
        raise AssertionError("expert_clearance must not ask for the geodesic field")

    scene = SimpleNamespace(esdf=esdf, field_cfg=DEFAULT_FIELD, geodesic=no_geodesic)
    p = make_planner("expert_clearance")
    assert p.obstacle_cfg == EXPERT_OBSTACLE
    p.reset(scene, GOAL)
    step = p.step(Observation(START, np.zeros(3), np.array([[1.0, 0.0, 0.0]]), np.array([10.0]), 10.0))
    y = step.output("clearance_direction").vector
    np.testing.assert_allclose(y, cl.direction_at(START[None])[0], atol=1e-12)
    assert y[1] > 0.5
    with pytest.raises(ValueError, match="needs the scene"):
        p.reset(None, GOAL)


# ---------------------------------------------------------------- label choice and dataset worlds

def test_label_config_names_the_array():
    from training.labels import DEFAULT_LABEL, LABEL_KINDS, LabelConfig

    assert LABEL_KINDS == ("geodesic", "clearance") and DEFAULT_LABEL.kind == "geodesic"
    assert LabelConfig().array == "label_dir" and LabelConfig("clearance").array == "label_dir_clearance"
    with pytest.raises(ValueError, match="label kind"):
        LabelConfig("shortest")


def test_dataset_clearance_defaults_match_the_field_config():
    from training.dataset import DatasetConfig

    assert DatasetConfig().clearance == DEFAULT_CLEARANCE


def test_training_world_seeds_are_never_evaluation_seeds():
    """Evaluation worlds ``kind:n:S0`` fly seeds S0 + i (small integers): every dataset world's
    generator seed is >= EVAL_SEED_LIMIT, for every kind, at the paper's 200 seeds and beyond."""
    from training.dataset import DatasetConfig
    from training.worlds import ALL_KINDS, EVAL_SEED_LIMIT, WorldJob, hash_int, world_jobs, world_seed

    cfg = DatasetConfig(seeds=400, kinds=ALL_KINDS)
    seeds = [world_seed(j) for j in world_jobs(cfg)]
    assert len(seeds) > 20000 and min(seeds) >= EVAL_SEED_LIMIT and max(seeds) < 2**31
    # The one committed-set world whose plain hash was small is rehashed; the others keep theirs.
    assert hash_int("dense/sphere_box:190:10") % 2**31 == 5981
    assert world_seed(WorldJob("sphere_box", 190, 10)) >= EVAL_SEED_LIMIT
    assert world_seed(WorldJob("sphere_box", 50, 0)) == hash_int("dense/sphere_box:50:0") % 2**31


def test_structured_training_world_is_no_evaluation_world():
    from scenes.generators import generate
    from training.worlds import WorldJob, world_seed

    for kind in ("rooms", "corridors", "traps"):
        train = generate(kind, 4, world_seed(WorldJob(kind, 4, 0))).primitives
        assert all(generate(kind, 4, s).primitives != train for s in range(16)), kind


def test_dataset_config_mixes_structured_worlds():
    from training.dataset import DatasetConfig, world_jobs

    kinds = ("sphere_box", "planes", "rooms", "corridors", "traps")
    jobs = world_jobs(DatasetConfig(seeds=64, kinds=kinds))
    structured = sum(j.kind not in ("sphere_box", "planes") for j in jobs)
    assert len(jobs) == 3072 and structured * 3 == len(jobs)  # exactly 1/3 at equal seeds
    fewer = world_jobs(DatasetConfig(seeds=64, structured_seeds=10, kinds=kinds))
    assert sum(j.kind == "rooms" for j in fewer) == 10 * len(DatasetConfig().rooms_counts)
    assert DatasetConfig().kinds == ("sphere_box", "planes")  # the paper's default
    with pytest.raises(ValueError, match="unknown world kinds"):
        DatasetConfig(kinds=("sphere_box", "offices"))
    with pytest.raises(ValueError, match="out of range"):
        DatasetConfig(kinds=("traps",), traps_counts=(500,))


def test_structured_world_samples_both_labels():
    """A structured world's shard: goal and positions inside its 10 x 10 x ~3 m free interior, both
    labels unit, the clearance one differing from the geodesic one somewhere."""
    from training.dataset import DatasetConfig, WorldJob, sample_world

    cfg = DatasetConfig(kinds=("rooms",), samples_per_world=48)
    arrays, meta = sample_world(WorldJob("rooms", 4, 0), cfg)
    assert meta["status"] == "ok" and arrays["rays"].shape == (48, 1024)
    pos, goal = arrays["position_m"], arrays["goal_m"]
    assert (pos >= 0).all() and (pos[:, :2] <= 10).all() and (pos[:, 2] <= 3.0).all()
    assert 0.5 <= goal[2] <= 2.5 and (goal[:2] >= 0.5).all() and (goal[:2] <= 9.5).all()
    for key in ("label_dir", "label_dir_clearance"):
        assert np.allclose(np.linalg.norm(arrays[key], axis=1), 1, atol=1e-5), key
    cos = np.sum(arrays["label_dir"] * arrays["label_dir_clearance"], axis=1)
    assert cos.min() < 0.99 and meta["clearance_fallback"] == 0
