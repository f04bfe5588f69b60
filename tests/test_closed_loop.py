"""The closed loop (sim.loop via sim.run.fly): geometry oracles on simple worlds, outcomes,
determinism and the MCAP log of a real run."""

from __future__ import annotations

import json
import math
import time
from dataclasses import replace

import numpy as np
import pytest
from mcap.reader import make_reader

from planner.base import PlanStep
from planner.registry import make_planner
from scenes.fields import compute_esdf
from scenes.generators import boundary_walls
from scenes.geometry import sdf_primitives
from scenes.registry import WorldSpec
from scenes.scene import Scene, load_scene
from scenes.world import Box, World
from sim.config import RunConfig, resolve_config
from sim.episodes import make_episode
from sim.eval.flight import fly
from sim.logs.reader import _Decoder, read_episode
from sim.loop import EpisodeConfig, EpisodeResult, Outcome, run_episode
from sim.sensing.rays import RaySensor, SensorConfig
from sim.vehicles import make_vehicle

EMPTY = "sphere_box:0:0"                                  # the six boundary walls only
START, GOAL = np.array([1.0, 1.0, 1.0]), np.array([9.0, 9.0, 9.0])
WALL_X, WALL_T = 5.0, 0.3                                 # wall plane x = 5, 0.3 m thick
WALL_NEAR, WALL_FAR = WALL_X - WALL_T / 2, WALL_X + WALL_T / 2
WALL_START, WALL_GOAL = np.array([2.0, 5.0, 5.0]), np.array([8.0, 5.0, 5.0])
TOL = EpisodeConfig().goal_tolerance_m


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    """Every test here shares the session scene cache (see conftest.py)."""
    return scene_cache


@pytest.fixture(scope="module")
def empty(scene_cache) -> Scene:
    return load_scene(EMPTY)


@pytest.fixture(scope="module")
def wall_scene() -> Scene:
    """A 4 x 4 m, 0.3 m thick wall across the start -> goal line, centred in the closed 10 m box."""
    wall = Box((WALL_X, 5.0, 5.0), (WALL_T, 4.0, 4.0))
    world = World("wall", (-0.2,) * 3, (10.2,) * 3, (wall, *boundary_walls(-0.2, 10.2, 0.2)),
                  meta={"n_walls": 6})
    return Scene(WorldSpec("mjcf", "wall"), world, (), compute_esdf(world))


class TrackingRecorder:
    """A vehicle wrapper recording the tracked reference position after every reset/step."""

    def __init__(self, vehicle) -> None:
        self.vehicle = vehicle
        self.name, self.dt_s, self.body_id = vehicle.name, vehicle.dt_s, vehicle.body_id
        self.model, self.data = vehicle.model, vehicle.data
        self.references: list[np.ndarray] = []

    def planner_state(self, state, measured=None):
        return self.vehicle.planner_state(state, measured)

    def reset(self, start_m, rng=None):
        state = self.vehicle.reset(start_m, rng)
        self.references = [self.vehicle.reference[0]]
        return state

    def step(self, accel_mps2):
        state = self.vehicle.step(accel_mps2)
        self.references.append(self.vehicle.reference[0])
        return state


class ConstantPush:
    """A planner that ignores every obstacle and commands one constant acceleration."""

    name = "push"

    def __init__(self, accel_mps2) -> None:
        self.accel = np.asarray(accel_mps2, float)

    def reset(self, scene, goal_m, geodesic=None) -> None:
        pass

    def step(self, obs) -> PlanStep:
        return PlanStep(self.accel.copy(), (), 0.0)


def _fly(scene: Scene, planner, dynamics: str, start, goal, max_steps: int = 1000, vehicle=None):
    vehicle = vehicle or make_vehicle(dynamics, scene)
    sensor = RaySensor(vehicle.model, SensorConfig(), exclude_body=vehicle.body_id)
    planner = make_planner(planner) if isinstance(planner, str) else planner
    return run_episode(scene, planner, vehicle, sensor, start, goal, EpisodeConfig(max_steps=max_steps))


def _lateral_m(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (K,) of ``points`` (K, 3) from the line through a and b."""
    u = (b - a) / np.linalg.norm(b - a)
    rel = points - a
    return np.linalg.norm(rel - np.outer(rel @ u, u), axis=1)


@pytest.fixture(scope="module")
def pm_empty(empty) -> EpisodeResult:
    return _fly(empty, "baseline", "pointmass", START, GOAL)


@pytest.fixture(scope="module")
def wall_baseline(wall_scene) -> EpisodeResult:
    return _fly(wall_scene, "baseline", "pointmass", WALL_START, WALL_GOAL, max_steps=300)


@pytest.fixture(scope="module")
def wall_push(wall_scene) -> EpisodeResult:
    return _fly(wall_scene, ConstantPush([4.0, 0.0, 0.0]), "pointmass", WALL_START, WALL_GOAL, max_steps=200)


def test_pointmass_flies_the_straight_line_in_an_empty_world(pm_empty):
    r, dist = pm_empty, float(np.linalg.norm(GOAL - START))
    p = r.positions_m
    assert r.outcome is Outcome.SUCCESS
    assert p.shape == (r.steps + 1, 3) and np.array_equal(p[0], START)
    assert math.isclose(r.sim_time_s, 0.04 * r.steps, rel_tol=1e-9)
    assert _lateral_m(p, START, GOAL).max() < 0.01
    # It stops at the first step inside the goal ball, having flown only along the line.
    d_goal = np.linalg.norm(p - GOAL, axis=1)
    assert d_goal[-1] < TOL and (d_goal[:-1] >= TOL).all()
    chord = float(np.linalg.norm(p[-1] - START))
    assert abs(r.path_length_m / chord - 1.0) < 1e-3       # no back-and-forth along the line
    assert dist - TOL - 0.1 < r.path_length_m <= dist and abs(r.path_length_m / dist - 1) < 0.03
    assert math.isclose(r.min_clearance_m, 1.2, abs_tol=0.01)  # the walls, 1.2 m from (1, 1, 1)


def test_quadrotor_tracks_the_pointmass_path_in_an_empty_world(empty, pm_empty):
    quad = TrackingRecorder(make_vehicle("quadrotor", empty))
    r = _fly(empty, "baseline", "quadrotor", START, GOAL, vehicle=quad)
    assert r.outcome is Outcome.SUCCESS
    ref = np.asarray(quad.references)
    assert ref.shape == r.positions_m.shape
    assert np.linalg.norm(r.positions_m - ref, axis=1).max() < 0.1   # bounded tracking
    n = min(len(r.positions_m), len(pm_empty.positions_m))
    assert np.linalg.norm(r.positions_m[:n] - pm_empty.positions_m[:n], axis=1).max() < 0.3
    assert np.linalg.norm(ref[:n] - pm_empty.positions_m[:n], axis=1).max() < 0.05
    assert abs(r.steps - pm_empty.steps) <= 0.05 * pm_empty.steps
    assert _lateral_m(r.positions_m, START, GOAL).max() < 0.2


def test_baseline_is_stuck_in_front_of_a_wall_and_the_expert_escapes(wall_scene, wall_baseline):
    r = wall_baseline
    x = r.positions_m[:, 0]
    assert r.outcome is Outcome.TIMEOUT and r.steps == 300
    assert x.max() < WALL_NEAR and x[-1] < WALL_NEAR             # never crossed the wall plane
    assert r.min_clearance_m > 0.1
    assert np.linalg.norm(r.positions_m[-1] - r.positions_m[-26]) < 1e-3  # at rest for the last second
    assert np.linalg.norm(r.positions_m[-1] - WALL_GOAL) > 3.0
    e = _fly(wall_scene, "expert", "pointmass", WALL_START, WALL_GOAL, max_steps=450)
    assert e.outcome is Outcome.SUCCESS and e.min_clearance_m > 0.0
    assert e.positions_m[:, 0].max() > WALL_FAR


def test_constant_push_into_the_wall_is_a_collision(wall_push):
    x = wall_push.positions_m[:, 0]
    assert wall_push.outcome is Outcome.COLLISION
    assert x[-2] < WALL_NEAR <= x[-1]          # stopped on the step that crossed the face
    assert (np.diff(x) > 0).all() and wall_push.steps == len(x) - 1 < 200


def test_outcome_words(pm_empty, wall_baseline, wall_push):
    assert [o.value for o in Outcome] == ["success", "collision", "timeout", "diverged"]
    got = [r.outcome for r in (pm_empty, wall_push, wall_baseline)]
    assert got == [Outcome.SUCCESS, Outcome.COLLISION, Outcome.TIMEOUT]
    assert [str(o) for o in got] == ["success", "collision", "timeout"]
    assert all(isinstance(o, Outcome) for o in got)


def _noisy_cfg(seed: int, noise: float = 0.05) -> RunConfig:
    return resolve_config([("world.spec", EMPTY), ("planner.name", "baseline"), ("world.seed", seed),
                           ("sensor.noise_std", noise), ("loop.max_steps", 60)],
                          RunConfig(start_m=tuple(START), goal_m=tuple(GOAL)))


def test_same_seed_gives_identical_positions(empty):
    episode = make_episode(EMPTY, "random", 0, 0, start_m=START, goal_m=GOAL)
    np.random.seed(1)
    a = fly(_noisy_cfg(5), episode).positions_m
    np.random.seed(2)                       # the global state must play no part
    b = fly(_noisy_cfg(5), episode).positions_m
    assert a.shape == (61, 3) and np.array_equal(a, b)
    other_seed = fly(_noisy_cfg(6), episode).positions_m
    noiseless = fly(_noisy_cfg(5, noise=0.0), episode).positions_m
    assert np.abs(other_seed - a).max() > 1e-6 and np.abs(noiseless - a).max() > 1e-6


def _ray_clouds(path) -> list[np.ndarray]:
    """/rays PointClouds as (K, 4) float32 arrays (x, y, z, distance), in log order."""
    out, dec = [], _Decoder()
    with open(path, "rb") as f:
        for schema, _, msg in make_reader(f).iter_messages(topics=["/rays"], log_time_order=True):
            cloud = dec.decode(schema, msg.data)
            assert [fl.name for fl in cloud.fields] == ["x", "y", "z", "distance"]
            assert cloud.point_stride == 16
            out.append(np.frombuffer(cloud.data, np.float32).reshape(-1, 4))
    return out


def test_mcap_log_of_a_quadrotor_run(tmp_path, empty):
    cfg = resolve_config([("world.spec", EMPTY), ("planner.name", "baseline"),
                          ("vehicle.dynamics", "quadrotor"), ("world.seed", 3), ("sensor.n_rays", 256),
                          ("loop.max_steps", 40)],
                         RunConfig(start_m=tuple(START), goal_m=tuple(GOAL)))
    episode = make_episode(EMPTY, "random", 3, 0, start_m=START, goal_m=GOAL)
    path = tmp_path / "run.mcap"
    r = fly(cfg, episode, path)
    log = read_episode(path)
    assert not log.recovered and log.warning is None
    n, foxglove = r.steps, {"/world", "/start", "/goal", "/tf", "/pose", "/trajectory", "/rays", "/rmp"}
    assert n == 40 and foxglove | {"/metrics"} <= set(log.topics)
    for topic in foxglove:
        assert log.topics[topic].schema.startswith("foxglove."), topic
    assert log.topics["/metrics"].schema == "reactive_escape.Metrics"
    counts = {t: log.topics[t].count for t in foxglove | {"/metrics"}}
    assert counts == {"/world": 1, "/start": 1, "/goal": 1, "/tf": n, "/pose": n, "/rays": n, "/rmp": n,
                      "/metrics": n, "/trajectory": n // 5 + 1}
    # The metadata round-trips the config.
    run = log.metadata["run"]
    assert json.loads(run["config"]) == json.loads(json.dumps(cfg.resolved(), default=str))
    assert run["seed"] == "3" and run["world_spec"] == EMPTY
    # The series are the flown ones.
    np.testing.assert_allclose(log.pose_m, r.positions_m[1:], atol=1e-12)
    np.testing.assert_allclose(log.start_m, START) and np.testing.assert_allclose(log.goal_m, GOAL)
    assert log.metrics[-1]["outcome"] == r.outcome.value == "timeout"
    assert [m["outcome"] for m in log.metrics[:-1]] == ["running"] * (n - 1)
    # Ray hits sit on the walls, at the logged distance from the logged body pose (rays are cast from
    # the body, not from the reference the quadrotor tracks, which lags it by up to a few cm).
    clouds = _ray_clouds(path)
    assert len(clouds) == n
    walls = empty.world.primitives
    for k in (0, 5, 10, 20, 39):
        xyz, d = clouds[k][:, :3].astype(float), clouds[k][:, 3].astype(float)
        assert len(xyz) > 100
        assert np.abs(sdf_primitives(xyz, walls)).max() < 1e-3
        # the sensor ray origin is the logged body pose of the step before (obs then step)
        origin = r.positions_m[k]
        np.testing.assert_allclose(np.linalg.norm(xyz - origin, axis=1), d, atol=1e-3)


def test_query_times_are_the_planner_steps():
    """``query_s`` is what each planner step reported; a planner commanding 0 leaves the point at rest."""
    episode_cfg = EpisodeConfig(max_steps=3)
    world = World("void", (0.0,) * 3, (4.0,) * 3, (Box((2.0, 2.0, 0.1), (4.0, 4.0, 0.2)),))
    scene = Scene(WorldSpec("mjcf", "void"), world, (), compute_esdf(world))

    class Slow(ConstantPush):
        def step(self, obs):
            t0 = time.perf_counter()
            time.sleep(0.002)
            return replace(super().step(obs), query_s=time.perf_counter() - t0)

    v = make_vehicle("pointmass", scene)
    r = run_episode(scene, Slow([0.0, 0.0, 0.0]), v, RaySensor(v.model, SensorConfig(n_rays=16)),
                    [2.0, 2.0, 2.0], [3.0, 3.0, 3.0], episode_cfg)
    assert r.outcome is Outcome.TIMEOUT and r.steps == 3 and len(r.query_s) == 3
    assert r.query_ms_mean >= 2.0 and r.query_ms_p95 >= 2.0
    np.testing.assert_array_equal(r.positions_m, np.tile([2.0, 2.0, 2.0], (4, 1)))


@pytest.mark.parametrize("accel", [1e5, 4.9e4])
def test_a_runaway_planner_state_ends_the_episode_as_diverged(accel):
    """A command the point mass integrates to 2 km/s in one 40 ms step (trapezoid: (0 + a) / 2 *
    dt) leaves the planner's next state outside every physical range: the loop ends the episode
    there, one query flown, instead of passing the state to the planner. Just under the bound
    (0.98 km/s) the second query is flown (and the third state diverges)."""
    world = World("void", (0.0,) * 3, (4.0,) * 3, (Box((2.0, 2.0, 0.1), (4.0, 4.0, 0.2)),))
    scene = Scene(WorldSpec("mjcf", "void"), world, (), compute_esdf(world))
    v = make_vehicle("pointmass", scene)
    r = run_episode(scene, ConstantPush([accel, 0.0, 0.0]), v, RaySensor(v.model, SensorConfig(n_rays=16)),
                    [2.0, 2.0, 2.0], [3.0, 3.0, 3.0], EpisodeConfig(max_steps=5))
    assert r.outcome is Outcome.DIVERGED and r.steps == (1 if accel > 5e4 else 2)


U_BACK_X, U_DEPTH_M, U_WIDTH_M = 6.0, 2.0, 3.0           # back wall plane, arm length, opening
U_START, U_GOAL = np.array([U_BACK_X - 1.0, 5.0, 5.0]), np.array([8.5, 5.0, 5.0])


@pytest.fixture(scope="module")
def u_trap() -> Scene:
    """A U-shaped trap: a 3 x 3 m back wall across the start -> goal line and two 2 m side arms
    (0.2 m thick), open towards the start and above and below. The start sits inside the U."""
    c, h, x0, t = 5.0, U_WIDTH_M, U_BACK_X - U_DEPTH_M, 0.2
    prims = (Box((U_BACK_X, c, c), (t, h, h)),
             Box((0.5 * (x0 + U_BACK_X), c - h / 2, c), (U_DEPTH_M, t, h)),
             Box((0.5 * (x0 + U_BACK_X), c + h / 2, c), (U_DEPTH_M, t, h)))
    world = World("u_trap", (-0.2,) * 3, (10.2,) * 3, (*prims, *boundary_walls(-0.2, 10.2, 0.2)),
                  meta={"n_walls": 6})
    return Scene(WorldSpec("mjcf", "u_trap"), world, (), compute_esdf(world))


@pytest.mark.parametrize("learned", ["ffn", "rnn"])
def test_shipped_learned_planner_escapes_a_u_trap_that_stops_the_baseline(u_trap, learned):
    base = _fly(u_trap, "baseline", "pointmass", U_START, U_GOAL, max_steps=600)
    assert base.outcome is Outcome.TIMEOUT
    assert base.positions_m[:, 0].max() < U_BACK_X - 0.1           # pinned against the back wall
    assert np.linalg.norm(base.positions_m[-1] - U_GOAL) > 2.5
    r = _fly(u_trap, learned, "pointmass", U_START, U_GOAL, max_steps=600)
    assert r.outcome is Outcome.SUCCESS and r.min_clearance_m > 0.0
    assert np.linalg.norm(r.positions_m[-1] - U_GOAL) < TOL
    assert np.abs(r.positions_m[:, 1:] - 5.0).max() > U_WIDTH_M / 2   # left the U around an edge
