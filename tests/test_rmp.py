"""RMP core, leaf policies, baseline/expert planners and the planner registry (hand-solved oracles)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from planner.base import Observation, Planner, PlanStep
from planner.policies import (
    DEFAULT_GOAL,
    DEFAULT_OBSTACLE,
    EXPERT_OBSTACLE,
    IDENTITY3,
    GoalConfig,
    ObstacleConfig,
    goal_policy,
    raycast_obstacle_policy,
    turn_toward,
)
from planner.registry import (
    AVAILABLE,
    PLANNERS,
    UnknownPlannerError,
    available_planners,
    best_available_planner,
    make_planner,
    register,
)
from planner.rmp import combine, pinv_sym, resolve, soft_norm_h, soft_normalize, sum_natural

C = 0.2


def h_ref(z: float, c: float = C) -> float:
    return z + c * math.log(1.0 + math.exp(-2.0 * c * z))


def obs(pos=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), dirs=((1.0, 0.0, 0.0),), dist=(np.inf,), rng_m=10.0):
    return Observation(np.array(pos, float), np.array(vel, float), np.array(dirs, float),
                       np.array(dist, float), rng_m, 0.0)


# ------------------------------------------------------------------ RMP core

def test_sum_two_policies_hand_pinv():
    # A1 = u uᵀ, u = (1, 1, 0) (rank 1), f1 = (1, 0, 0) -> A1 f1 = (1, 1, 0)
    # A2 = diag(0, 0, 2), f2 = (0, 0, 3)             -> A2 f2 = (0, 0, 6)
    # ΣA⁺ = [[1/4, 1/4, 0], [1/4, 1/4, 0], [0, 0, 1/2]]  ->  a = (1/2, 1/2, 3)
    A = np.array([[[1, 1, 0], [1, 1, 0], [0, 0, 0]], [[0, 0, 0], [0, 0, 0], [0, 0, 2]]], float)
    f = np.array([[1, 0, 0], [0, 0, 3]], float)
    a, A_sum = combine(f, A)
    np.testing.assert_allclose(a, [0.5, 0.5, 3.0], atol=1e-12)
    np.testing.assert_allclose(A_sum, A.sum(0))
    np.testing.assert_allclose(pinv_sym(A_sum), [[.25, .25, 0], [.25, .25, 0], [0, 0, .5]], atol=1e-12)


def test_sum_full_rank_matches_solve():
    A = np.array([np.diag([1.0, 2.0, 4.0]), np.eye(3)])
    f = np.array([[2.0, 2.0, 2.0], [1.0, -1.0, 0.0]])
    a, _ = combine(f, A)  # (ΣA)^-1 ΣAf = diag(2,3,5)^-1 (3, 3, 8)
    np.testing.assert_allclose(a, [1.5, 1.0, 1.6], atol=1e-12)


def test_zero_metric_gives_zero_accel():
    a = resolve(np.zeros(3), np.zeros((3, 3)))
    assert np.all(np.isfinite(a)) and np.all(a == 0)
    a, A = combine(np.array([[5.0, -3.0, 1.0]]), np.zeros((1, 3, 3)))
    assert np.all(a == 0) and np.all(A == 0)
    a, _ = combine(np.zeros((0, 3)), np.zeros((0, 3, 3)))  # no policies at all
    assert np.all(a == 0)


def test_singular_rank1_metric_projects():
    u = np.array([0.0, 3.0, 4.0]) / 5.0
    A = 2.0 * np.outer(u, u)
    f = np.array([1.0, 2.0, -1.0])
    a, _ = combine(f[None], A[None])
    np.testing.assert_allclose(a, u * (u @ f), atol=1e-12)  # A⁺A = u uᵀ
    Af, A_sum = sum_natural(f[None], A[None])
    np.testing.assert_allclose(Af, A @ f)


def test_soft_norm_values():
    assert soft_norm_h(0.0, C) == pytest.approx(C * math.log(2.0), rel=1e-15)
    assert soft_norm_h(1e6, C) == pytest.approx(1e6, rel=1e-15)
    for z in (0.1, 1.0, 5.0):
        assert soft_norm_h(z, C) == pytest.approx(h_ref(z), rel=1e-14)
    np.testing.assert_allclose(soft_normalize(np.zeros(3), C), 0.0)
    v = np.array([[3.0, 0.0, 4.0], [0.0, 0.0, 1e-3]])
    np.testing.assert_allclose(soft_normalize(v, C), v / np.array([[h_ref(5.0)], [h_ref(1e-3)]]), rtol=1e-13)


# ------------------------------------------------------------------ obstacle policy

def test_obstacle_single_ray_hand():
    # Ray +x hits at d = 1 m; v = (2, 0.5, 0) m/s towards it. d̂ = (−1, 0, 0), −vᵀd̂ = 2.
    cfg, d, n = DEFAULT_OBSTACLE, 1.0, 4
    a_rep = 88.0 * math.exp(-1.0 / 1.2)
    a_damp = 140.0 / (1.0 / 1.2 + 0.1)
    f_rep = a_rep * np.array([-1.0, 0, 0])
    f_damp = a_damp * 2.0 ** 2 * np.array([-1.0, 0, 0])
    f = f_rep + f_damp
    w = 1.0 / 2.4 ** 2 - 2.0 / 2.4 + 1.0
    s = f / h_ref(np.linalg.norm(f))
    A = w * np.outer(s, s) / n
    dirs = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0, -1, 0]]  # three misses: N = 4 counts them
    out = raycast_obstacle_policy(np.array(dirs, float), np.array([d, np.inf, np.inf, np.inf]),
                                  np.array([2.0, 0.5, 0.0]), cfg, per_ray=True)
    assert out.n_active == 1
    np.testing.assert_allclose(out.per_ray.f[0], f, rtol=1e-13)
    np.testing.assert_allclose(out.per_ray.w[0], w, rtol=1e-13)
    np.testing.assert_allclose(out.per_ray.A[0], A, rtol=1e-13)
    np.testing.assert_allclose(out.A, A, rtol=1e-13)
    np.testing.assert_allclose(out.Af, A @ f, rtol=1e-13)
    np.testing.assert_allclose(resolve(out.Af, out.A), f, rtol=1e-9)


def test_obstacle_no_damping_when_receding():
    out = raycast_obstacle_policy(np.array([[0.0, 0.0, 1.0]]), np.array([1.0]), np.array([0.0, 3.0, -1.0]),
                                  per_ray=True)
    np.testing.assert_allclose(out.per_ray.f[0], [0, 0, -88.0 * math.exp(-1.0 / 1.2)], rtol=1e-13)


def test_obstacle_rays_beyond_radius_ignored():
    dirs = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0]])
    v = np.array([1.0, 1.0, 1.0])
    one = raycast_obstacle_policy(dirs, np.array([1.0, np.inf, np.inf]), v)
    far = raycast_obstacle_policy(dirs, np.array([1.0, 2.4, 7.0]), v)
    assert far.n_active == 1
    np.testing.assert_array_equal(one.A, far.A)
    np.testing.assert_array_equal(one.Af, far.Af)
    none = raycast_obstacle_policy(dirs, np.array([2.4, 3.0, np.inf]), v)
    assert none.n_active == 0 and np.all(none.A == 0) and np.all(none.Af == 0)
    capped = raycast_obstacle_policy(dirs, np.array([1.0, 1.5, np.inf]), v, max_range_m=1.5)
    assert capped.n_active == 1  # a reading at max range is a miss


def test_obstacle_vectorised_matches_loop():
    rng = np.random.default_rng(0)
    dirs = rng.normal(size=(64, 3))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    dist = rng.uniform(0.05, 4.0, 64)
    v = np.array([0.7, -0.4, 0.2])
    out = raycast_obstacle_policy(dirs, dist, v, EXPERT_OBSTACLE)
    cfg, A_sum, Af_sum = EXPERT_OBSTACLE, np.zeros((3, 3)), np.zeros(3)
    for r, d in zip(dirs, dist, strict=True):
        if d >= cfg.radius_m:
            continue
        dh = -r
        f = cfg.eta_rep * math.exp(-d / cfg.nu_rep_m) * dh
        f += cfg.eta_damp / (d / cfg.nu_damp_m + cfg.eps_damp) * max(0.0, -v @ dh) ** 2 * dh
        s = f / h_ref(np.linalg.norm(f))
        A = (d ** 2 / cfg.radius_m ** 2 - 2 * d / cfg.radius_m + 1) * np.outer(s, s) / len(dirs)
        A_sum += A
        Af_sum += A @ f
    np.testing.assert_allclose(out.A, A_sum, rtol=1e-12)
    np.testing.assert_allclose(out.Af, Af_sum, rtol=1e-12)


@pytest.mark.parametrize("dist", [[np.nan, 1.0], [1.0, -1.0]])
def test_bad_ray_distances_raise(dist):
    with pytest.raises(ValueError, match="bad ray observation"):
        raycast_obstacle_policy(np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array(dist), np.zeros(3))


def test_non_finite_ray_direction_raises():  # also a direction of an inactive (far) ray
    dirs = np.array([[1.0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(ValueError, match="1 non-finite directions"):
        raycast_obstacle_policy(dirs, np.array([1.0, np.inf]), np.zeros(3))


def test_nan_rays_raise_in_planner():
    p = make_planner("baseline")
    p.reset(None, np.array([5.0, 0, 0]))
    with pytest.raises(ValueError):
        p.step(obs(dist=(np.nan,)))
    with pytest.raises(ValueError):
        obs(dirs=((np.nan, 0.0, 0.0),))


# ------------------------------------------------------------------ goal policy

def test_goal_policy_hand():
    x, v, g = np.array([1.0, 2.0, 3.0]), np.array([0.5, 0.0, -1.0]), np.array([4.0, 6.0, 3.0])
    f, A = goal_policy(x, v, g)  # x_g − x = (3, 4, 0), |·| = 5
    np.testing.assert_allclose(f, 10.0 * np.array([3.0, 4.0, 0.0]) / h_ref(5.0) - 15.0 * v, rtol=1e-13)
    np.testing.assert_array_equal(A, np.eye(3))
    f0, _ = goal_policy(g, v, g)  # at the goal: pure damping, no NaN
    np.testing.assert_allclose(f0, -15.0 * v)


def test_guided_goal_policy_uses_direction_and_switches_near_goal():
    x, v, g = np.zeros(3), np.zeros(3), np.array([3.0, 0.0, 0.0])
    f, _ = goal_policy(x, v, g, DEFAULT_GOAL, np.array([0.0, 2.0, 0.0]))  # ŷ renormalised, ×3 m
    np.testing.assert_allclose(f, [0.0, 10.0 * 3.0 / h_ref(3.0), 0.0], rtol=1e-13)
    near = np.array([2.7, 0.0, 0.0])  # 0.3 m < 0.4 m: straight to the goal
    f, _ = goal_policy(near, v, g, DEFAULT_GOAL, np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(f, [10.0 * 0.3 / h_ref(0.3), 0.0, 0.0], rtol=1e-13)


def test_turn_toward_hand_cases():
    x, y = np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])
    np.testing.assert_allclose(turn_toward(x, y, 0.1), [math.cos(0.1), math.sin(0.1), 0.0], rtol=1e-12)
    np.testing.assert_allclose(turn_toward(x, y, math.pi / 2), [0.0, 1.0, 0.0], atol=1e-12)  # within: ŷ
    back = turn_toward(x, -x, 0.3)  # opposite: about the horizontal normal x × e_z = -e_y
    np.testing.assert_allclose(back, [math.cos(0.3), -math.sin(0.3), 0.0], rtol=1e-12)
    up = np.array([0.0, 0.0, 1.0])  # vertical: about up × e_x = +e_y
    np.testing.assert_allclose(turn_toward(up, -up, 0.3), [0.0, math.sin(0.3), math.cos(0.3)], rtol=1e-12)
    np.testing.assert_array_equal(turn_toward(x, np.zeros(3), 0.1), np.zeros(3))  # undefined: unchanged


class ScriptedDirection:
    """A direction source replaying ``dirs`` (3,) one per step (the network's mode switches)."""

    needs_geodesic = False

    def __init__(self, dirs):
        self.dirs, self.k = [np.asarray(d, float) for d in dirs], 0

    def reset(self, scene, goal_m, geodesic) -> None:
        self.k = 0

    def direction(self, obs, goal_m):
        self.k += 1
        return self.dirs[self.k - 1], ()

    def memory_bytes(self) -> int:
        return 0


def test_turn_rate_limit_bounds_the_goal_direction_per_step():
    from planner.reactive import RmpPlanner

    def at(t):  # at rest at the origin, no ray hit: the goal term alone, f = α 5 ŷ / h(5)
        return Observation(np.zeros(3), np.zeros(3), np.array([[1.0, 0.0, 0.0]]), np.array([np.inf]), 10.0, t)

    goal, scale = np.array([5.0, 0.0, 0.0]), 10.0 * 5.0 / h_ref(5.0)
    flips = [(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)]
    limited = RmpPlanner("t", ScriptedDirection(flips), goal=GoalConfig(turn_rate_max_radps=2.0))
    free = RmpPlanner("f", ScriptedDirection(flips))
    for p in (limited, free):
        p.reset(None, goal)
    times = (0.0, 0.04, 1.64)  # 2 rad/s x 0.04 s = 0.08 rad; then 3.2 rad >= the pi - 0.08 left
    lim, fr = ([p.step(at(t)).accel_mps2 for t in times] for p in (limited, free))
    np.testing.assert_allclose(lim[0], [scale, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(lim[1], scale * np.array([math.cos(0.08), -math.sin(0.08), 0.0]), rtol=1e-12)
    np.testing.assert_allclose(lim[2], [-scale, 0, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fr[1], [-scale, 0, 0], rtol=1e-12)  # rate 0: the flip in one step
    limited.reset(None, goal)  # a new episode starts from its source's first direction
    np.testing.assert_allclose(limited.step(at(5.0)).accel_mps2, [scale, 0, 0], rtol=1e-12)
    with pytest.raises(ValueError, match="turn_rate_max_radps"):
        GoalConfig(turn_rate_max_radps=-1.0)


# ------------------------------------------------------------------ planners

@pytest.fixture(scope="module")
def wall_geodesic():
    """4×4×2 m box; a wall x ∈ [1.9, 2.1], y ∈ [0, 2.8] separates start (1,1,1) and goal (3,1,1)."""
    from scenes.fields import FieldConfig, compute_esdf, compute_geodesic
    from scenes.world import Box, World

    world = World("wall", (0, 0, 0), (4, 4, 2), primitives=(Box((2.0, 1.4, 1.0), (0.2, 2.8, 2.0)),))
    cfg = FieldConfig(voxel_m=0.1)
    return compute_geodesic(compute_esdf(world, cfg), [3.0, 1.0, 1.0], cfg)


class FakeScene:
    def __init__(self, field=None):
        self.field, self.calls = field, 0

    def geodesic(self, goal_m):
        self.calls += 1
        if self.field is None:
            raise AssertionError("this planner must not compute the geodesic field")
        return self.field


def test_expert_follows_geodesic(wall_geodesic):
    start, goal = np.array([1.0, 1.0, 1.0]), np.array([3.0, 1.0, 1.0])
    scene = FakeScene(wall_geodesic)
    p = make_planner("expert")
    p.reset(scene, goal)
    assert scene.calls == 1 and p.obstacle_cfg == EXPERT_OBSTACLE
    step = p.step(obs(pos=start))  # no ray hits: accel = goal term
    y = wall_geodesic.direction_at(start[None])[0]
    assert y[1] > 0.5  # around the wall's open end (+y), not straight through it (+x)
    expected = 10.0 * 2.0 * y / h_ref(2.0)
    np.testing.assert_allclose(step.accel_mps2, expected, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(step.output("geodesic_direction").vector, y)
    base = make_planner("baseline")
    base.reset(FakeScene(None), goal)  # must not compute the field
    straight = base.step(obs(pos=start)).accel_mps2
    np.testing.assert_allclose(straight, [10 * 2.0 / h_ref(2.0), 0, 0], rtol=1e-12)


def test_expert_precomputed_geodesic_and_goal_mismatch(wall_geodesic):
    p = make_planner("expert")
    p.reset(FakeScene(None), np.array([3.0, 1.0, 1.0]), wall_geodesic)
    with pytest.raises(ValueError, match="geodesic field is for goal"):
        p.reset(None, np.array([3.0, 3.0, 1.0]), wall_geodesic)


def test_planner_step_contract():
    p = make_planner("baseline", obstacle=ObstacleConfig(radius_m=3.0))
    assert isinstance(p, Planner) and p.obstacle_cfg.radius_m == 3.0
    with pytest.raises(RuntimeError):
        p.step(obs())
    p.reset(None, [5.0, 0.0, 0.0])
    s = p.step(obs(vel=(1.0, 0, 0), dist=(1.0,)))
    assert isinstance(s, PlanStep) and s.accel_mps2.shape == (3,) and 0 < s.query_s < 1
    assert [t.name for t in s.terms] == ["obstacle", "goal"]
    ob, go = s.terms
    total = np.linalg.pinv(ob.A + go.A) @ (ob.A @ ob.f + go.f)
    np.testing.assert_allclose(s.accel_mps2, total, rtol=1e-10)
    assert s.accel_mps2[0] < 0  # 1 m from a wall, closing at 1 m/s: brake despite the goal ahead


def test_shared_eigh_resolve_matches_generic():
    p = make_planner("baseline")
    rng = np.random.default_rng(1)
    u, v, f_goal = rng.normal(size=(3, 3))
    A_obs = 2.0 * np.outer(u, u) + np.outer(v, v)  # rank 2: singular on its own
    Af = A_obs @ rng.normal(size=3)
    fast = p._resolve(Af, A_obs, f_goal, IDENTITY3)
    slow = p._resolve(Af, A_obs, f_goal, np.eye(3))
    np.testing.assert_allclose(fast[0], np.linalg.pinv(A_obs, rcond=1e-10) @ Af, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(fast[1], np.linalg.solve(A_obs + np.eye(3), Af + f_goal), rtol=1e-12)
    np.testing.assert_allclose(fast, slow, rtol=1e-12, atol=1e-12)


def test_observation_validates_shapes_and_unit_rays():
    with pytest.raises(ValueError, match="not finite unit"):
        obs(dirs=((2.0, 0.0, 0.0),))
    with pytest.raises(ValueError, match="expected ray_dirs"):
        obs(dist=(1.0, 2.0))
    with pytest.raises(ValueError, match="position_m"):
        obs(pos=(0.0, np.inf, 0.0))


# ------------------------------------------------------------------ registry

def test_registry_round_trip_and_unknown():
    assert {"baseline", "expert"} <= set(available_planners())
    assert make_planner("baseline").name == "baseline"
    with pytest.raises(UnknownPlannerError) as e:
        make_planner("nope")
    msg = str(e.value)
    assert "\n" not in msg and "baseline" in msg and "expert" in msg
    assert isinstance(e.value, KeyError) and isinstance(e.value, ValueError)


def test_registry_register_and_best_available():
    order = ("test_rnn", "test_ffn", "baseline")
    assert best_available_planner(order) == "baseline"

    @register("test_ffn", available=lambda: True)
    def _ffn(**kw):
        return make_planner("baseline", **kw)

    @register("test_rnn", available=lambda: False)  # e.g. weights file missing
    def _rnn(**kw):
        return make_planner("baseline", **kw)

    try:
        assert best_available_planner(order) == "test_ffn"
        assert {"test_ffn", "test_rnn", "ffn", "sffn", "rnn"} <= set(available_planners())
        with pytest.raises(ValueError, match="already registered"):
            register("test_ffn")(lambda **kw: None)
    finally:
        for name in ("test_ffn", "test_rnn"):
            del PLANNERS[name], AVAILABLE[name]
