"""planner.mapbased: RRT* (OMPL) and CHOMP on the full map, against analytic geometry, and flown."""

from __future__ import annotations

import math

import numpy as np
import pytest
from mcap.reader import make_reader

from planner.mapbased import (
    DEFAULT_MAP_PLAN,
    chomp_obstacle_cost,
    densify,
    lookahead_point,
    nearest_cell_validity,
    path_length_m,
    plan_chomp,
    plan_rrt_star,
)
from planner.registry import make_planner
from scenes.fields import Esdf, Grid, compute_esdf
from scenes.generators import boundary_walls
from scenes.registry import WorldSpec
from scenes.scene import Scene
from scenes.world import Box, World
from sim.logs.writer import EpisodeLogger
from sim.loop import EpisodeConfig, Outcome, run_episode
from sim.sensing.rays import RaySensor, SensorConfig
from sim.vehicles import make_vehicle

CENTRE, R = np.array([5.0, 5.0, 5.0]), 1.5
START, GOAL = np.array([1.0, 5.0, 5.0]), np.array([9.0, 5.0, 5.0])


def sphere_distance(points_m: np.ndarray) -> np.ndarray:
    return np.linalg.norm(points_m - CENTRE, axis=-1) - R


@pytest.fixture(scope="module")
def sphere_esdf() -> Esdf:
    """The exact distance to one sphere of radius 1.5 m at the centre of a 10 m box, on 0.1 m cells."""
    grid = Grid(np.zeros(3), 0.1, (101, 101, 101))
    return Esdf(grid, sphere_distance(grid.centers()))


def around_sphere_m(clearance_m: float) -> float:
    """Shortest path START -> GOAL keeping ``clearance_m`` from the sphere: two tangents and an arc."""
    r, d = R + clearance_m, np.linalg.norm(START - CENTRE)
    return 2 * math.sqrt(d * d - r * r) + r * (math.pi - 2 * math.acos(r / d))


def test_chomp_cost_at_its_branch_points():
    eps = 0.5
    c, dc = chomp_obstacle_cost(np.array([-1.0, 0.0, 0.25, eps, 2.0]), eps)
    np.testing.assert_allclose(c, [1.0 + eps / 2, eps / 2, 0.25 ** 2 / (2 * eps), 0.0, 0.0])
    np.testing.assert_allclose(dc, [-1.0, -1.0, -0.5, 0.0, 0.0])  # continuous at 0 and at ε


def test_lookahead_point_hand_case():
    path = np.array([[0.0, 0, 0], [2.0, 0, 0], [2.0, 2, 0]])
    x = np.array([0.5, 0.3, 0.0])                      # projects to (0.5, 0, 0) on the first segment
    p, seg = lookahead_point(path, x, 0, 1.0)
    np.testing.assert_allclose(p, [1.5, 0, 0])
    assert seg == 0
    np.testing.assert_allclose(lookahead_point(path, x, 0, 2.0)[0], [2.0, 0.5, 0])   # turns the corner
    np.testing.assert_allclose(lookahead_point(path, x, 0, 9.0)[0], [2.0, 2.0, 0])   # clamps to the goal
    assert lookahead_point(path, np.array([2.1, 1.0, 0]), 0, 0.5)[1] == 1            # on the second leg


def test_nearest_cell_validity_against_the_sphere(sphere_esdf):
    valid, calls = nearest_cell_validity(sphere_esdf, 0.2)
    assert not valid([5.0, 5.0, 6.6])             # 0.1 m from the surface: closer than 0.2 m
    assert valid([5.0, 5.0, 6.8])                 # 0.3 m from it
    assert not valid([5.0, 5.0, 5.0])             # inside
    assert not valid([-0.2, 5.0, 5.0]) and not valid([5.0, 10.2, 5.0])  # off the grid
    assert calls == [5]


@pytest.mark.parametrize("plan", [plan_rrt_star, plan_chomp])
def test_plans_go_around_the_sphere(sphere_esdf, plan):
    out = plan(sphere_esdf, START, GOAL)
    assert out.found and out.iterations > 0
    np.testing.assert_allclose(out.path_m[0], START)
    np.testing.assert_allclose(out.path_m[-1], GOAL)
    clearance = sphere_distance(densify(out.path_m, 0.01)).min()
    assert clearance >= DEFAULT_MAP_PLAN.clearance_m - 0.1 * math.sqrt(3) / 2   # nearest-cell checks
    # no path with this clearance is shorter than tangents + arc; the straight line (8 m) is blocked
    assert path_length_m(out.path_m) >= around_sphere_m(DEFAULT_MAP_PLAN.clearance_m - 0.09)
    assert path_length_m(out.path_m) <= 1.25 * around_sphere_m(DEFAULT_MAP_PLAN.clearance_m)


def test_rrt_star_repeats_for_a_seed(sphere_esdf):
    a = plan_rrt_star(sphere_esdf, START, GOAL)
    b = plan_rrt_star(sphere_esdf, START, GOAL)
    np.testing.assert_array_equal(a.path_m, b.path_m)


@pytest.mark.parametrize("plan", [plan_rrt_star, plan_chomp])
def test_no_plan_from_inside_an_obstacle(sphere_esdf, plan):
    out = plan(sphere_esdf, CENTRE, GOAL)
    assert not out.found and out.path_m.shape == (0, 3)


def test_rrt_star_planner_flies_around_a_wall_that_traps_the_baseline(tmp_path):
    """The wall of ``test_closed_loop``: the baseline stops in front of it (tested there). The plan
    is logged once, as ``/planner/path``."""
    wall = Box((5.0, 5.0, 5.0), (0.3, 4.0, 4.0))
    world = World("wall", (-0.2,) * 3, (10.2,) * 3, (wall, *boundary_walls(-0.2, 10.2, 0.2)),
                  meta={"n_walls": 6})
    scene = Scene(WorldSpec("mjcf", "wall"), world, (), compute_esdf(world))
    vehicle = make_vehicle("pointmass", scene)
    sensor = RaySensor(vehicle.model, SensorConfig(), exclude_body=vehicle.body_id)
    planner = make_planner("rrt_star")
    with EpisodeLogger(tmp_path / "rrt.mcap", {"planner": "rrt_star"}) as logger:
        r = run_episode(scene, planner, vehicle, sensor, np.array([2.0, 5.0, 5.0]), np.array([8.0, 5.0, 5.0]),
                        EpisodeConfig(max_steps=600), logger=logger)
    assert r.outcome is Outcome.SUCCESS and r.min_clearance_m > 0.0
    assert planner.direction_source.plan.found
    assert r.query_ms_max > 10 * np.median(1e3 * r.query_s)   # the planning step stands out
    with (tmp_path / "rrt.mcap").open("rb") as f:
        plans = list(make_reader(f).iter_messages(topics=["/planner/path"]))
    assert len(plans) == 1
