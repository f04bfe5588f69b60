"""Map-based baselines of the paper's comparison: RRT* (OMPL) and CHOMP, planning on the full map.

Both see the whole world through its ESDF (privileged, like the expert) and plan once, from the
vehicle's first position to the goal; ``PathDirection`` then hands the goal policy of the usual RMP
step the direction to a point ``lookahead_m`` ahead on the path, so the same raycasting obstacle
policy stays the safety layer and the vehicles, loop and evaluation are shared with every other
planner. A plan that fails leaves a zero direction (pure damping: the vehicle stops and times out).
Their "query time" is the planning time (the first step's; ``query_ms_max`` of ``sim.evaluate``)
and their memory the map they need (``PathDirection.memory_bytes``).

- RRT*: OMPL's ``RRTstar`` in R³ over the ESDF's bounds (Karaman & Frazzoli 2011). A state is
  valid where the ESDF's nearest cell is at least the clearance; segments are checked every
  ``check_step_m``. The budget is a number of validity checks, not seconds, so that one seed gives
  one path on any machine (OMPL's RNG is re-seeded before every plan).
- CHOMP (Zucker et al. 2013): covariant functional-gradient descent of a waypoint trajectory from
  the straight line, their obstacle cost c(d) on d = ESDF − clearance (ε = ``chomp_eps_m``)
  weighted by arc length, smoothness ½‖Kξ + e‖² with K the finite differences; each update is
  ``A⁻¹ ∇`` (A = KᵀK) scaled to move no waypoint more than ``chomp_step_m``. It stops at the first
  collision-free iterate. Being local, it fails where the straight line is trapped.
Positions are world-frame metres; paths (K, 3) include start and goal.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from planner.base import PathOutput, PlanOutput, ScalarOutput
from planner.policies import DEFAULT_GOAL, DEFAULT_OBSTACLE, GoalConfig, ObstacleConfig
from planner.reactive import RmpPlanner
from planner.registry import register
from planner.rmp import DEFAULT_RMP, RmpConfig

if TYPE_CHECKING:
    from scenes.fields import Esdf


@dataclass(frozen=True)
class MapPlanConfig:
    """Shared and per-method settings of the map-based planners."""

    clearance_m: float = 0.1         # required ESDF distance along the path: one voxel (point robot);
                                     # the scans have doorways with less than 0.2 m
    check_step_m: float = 0.05       # collision checks along a segment (half the 0.1 m ESDF voxel)
    lookahead_m: float = 1.0         # follower: distance ahead on the path the direction points to
    seed: int = 0                    # RRT*: OMPL RNG seed of every plan
    rrt_checks: int = 100_000        # RRT*: budget of validity checks (about 1 s here)
    chomp_spacing_m: float = 0.25    # CHOMP: waypoint spacing of the initial straight line
    chomp_iterations: int = 400      # CHOMP: at most this many updates
    chomp_eps_m: float = 0.5         # CHOMP: obstacle cost is zero beyond clearance + ε
    chomp_smooth: float = 0.1        # CHOMP: weight of the smoothness gradient against the obstacle one
    chomp_step_m: float = 0.05       # CHOMP: largest waypoint move per update


DEFAULT_MAP_PLAN = MapPlanConfig()


class MapPlan(NamedTuple):
    """A plan: ``path_m`` (K, 3) (start to goal; empty when ``found`` is False), planning wall time
    ``plan_s``, ``iterations`` (RRT*: validity checks, CHOMP: updates)."""

    path_m: np.ndarray
    found: bool
    plan_s: float
    iterations: int


def path_length_m(path_m: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path_m, axis=0), axis=1).sum()) if len(path_m) > 1 else 0.0


def densify(path_m: np.ndarray, step_m: float) -> np.ndarray:
    """The polyline ``path_m`` (K, 3) resampled with at most ``step_m`` between points, ends kept."""
    pts = [path_m[:1]]
    for a, b in zip(path_m[:-1], path_m[1:], strict=True):
        n = max(1, math.ceil(np.linalg.norm(b - a) / step_m))
        pts.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.concatenate(pts)


def path_is_free(esdf: Esdf, path_m: np.ndarray, clearance_m: float, step_m: float) -> bool:
    """Whether the ESDF (trilinear) is at least ``clearance_m`` every ``step_m`` along the path."""
    return len(path_m) > 1 and bool(esdf(densify(path_m, step_m)).min() >= clearance_m)


def clearance_for(esdf: Esdf, start_m: np.ndarray, goal_m: np.ndarray, cfg: MapPlanConfig) -> float:
    """The configured clearance, lowered to what the start and goal themselves have (> 0)."""
    ends = esdf(np.stack([start_m, goal_m]))
    return float(min(cfg.clearance_m, 0.99 * ends.min())) if ends.min() > 0 else float("nan")


# ------------------------------------------------------------------------------------- RRT*

def nearest_cell_validity(esdf: Esdf, clearance_m: float):
    """(``valid(state) -> bool``: the ESDF's nearest cell to the state is at least ``clearance_m``
    (outside the grid is invalid), a one-item list counting its calls). Pure Python on nested lists,
    the fastest lookup from OMPL's callback."""
    free = (esdf.distance_m >= clearance_m).tolist()
    top = [n - 1 for n in esdf.distance_m.shape]
    (o0, o1, o2), inv, calls = esdf.grid.origin_m.tolist(), 1.0 / esdf.grid.voxel_m, [0]

    def valid(s) -> bool:
        calls[0] += 1
        i, j, k = round((s[0] - o0) * inv), round((s[1] - o1) * inv), round((s[2] - o2) * inv)
        return 0 <= i <= top[0] and 0 <= j <= top[1] and 0 <= k <= top[2] and free[i][j][k]

    return valid, calls


def _ompl_setup(esdf: Esdf, valid, start_m: np.ndarray, goal_m: np.ndarray, check_step_m: float):
    """An OMPL ``SimpleSetup`` in R³ over the ESDF grid's bounds, with start, goal and checker."""
    from ompl import base as ob
    from ompl import geometric as og

    space, bounds = ob.RealVectorStateSpace(3), ob.RealVectorBounds(3)
    lo = esdf.grid.origin_m
    hi = lo + esdf.grid.voxel_m * (np.array(esdf.distance_m.shape) - 1)
    for a in range(3):
        bounds.setLow(a, float(lo[a]))
        bounds.setHigh(a, float(hi[a]))
    space.setBounds(bounds)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(valid)
    ss.getSpaceInformation().setStateValidityCheckingResolution(check_step_m / space.getMaximumExtent())
    start, goal = space.allocState(), space.allocState()
    for a in range(3):
        start[a], goal[a] = float(start_m[a]), float(goal_m[a])
    ss.setStartAndGoalStates(start, goal)
    return ss


def plan_rrt_star(esdf: Esdf, start_m: np.ndarray, goal_m: np.ndarray,
                  cfg: MapPlanConfig = DEFAULT_MAP_PLAN) -> MapPlan:
    """OMPL RRT* from ``start_m`` to ``goal_m`` (3,) within ``cfg.rrt_checks`` validity checks."""
    from ompl import base as ob  # OMPL loads only for the map-based planners
    from ompl import geometric as og
    from ompl import util as ou

    t0 = time.perf_counter()
    clearance = clearance_for(esdf, start_m, goal_m, cfg)
    if not clearance > 0:
        return MapPlan(np.zeros((0, 3)), False, time.perf_counter() - t0, 0)
    valid, checks = nearest_cell_validity(esdf, clearance)
    ss = _ompl_setup(esdf, valid, start_m, goal_m, cfg.check_step_m)
    ou.setLogLevel(ou.LogLevel.LOG_NONE)  # re-seeding logs an error but takes effect (tested)
    ou.RNG.setSeed(cfg.seed + 1)           # OMPL ignores a zero seed
    ss.setPlanner(og.RRTstar(ss.getSpaceInformation()))
    ss.solve(ob.PlannerTerminationCondition(lambda: checks[0] >= cfg.rrt_checks))
    if not ss.haveExactSolutionPath():
        return MapPlan(np.zeros((0, 3)), False, time.perf_counter() - t0, checks[0])
    sol = ss.getSolutionPath()
    path = np.array([[sol.getState(k)[a] for a in range(3)] for k in range(sol.getStateCount())])
    return MapPlan(path, True, time.perf_counter() - t0, checks[0])


# ------------------------------------------------------------------------------------- CHOMP

def chomp_obstacle_cost(d_m: np.ndarray, eps_m: float) -> tuple[np.ndarray, np.ndarray]:
    """CHOMP's cost c(d) and its derivative c'(d) at signed clearances d (N,) (Zucker et al. 2013):
    −d + ε/2 for d < 0, (d − ε)²/(2ε) for 0 ≤ d ≤ ε, 0 beyond."""
    inside, band = d_m < 0, (d_m >= 0) & (d_m <= eps_m)
    c = np.where(inside, -d_m + 0.5 * eps_m, np.where(band, (d_m - eps_m) ** 2 / (2 * eps_m), 0.0))
    dc = np.where(inside, -1.0, np.where(band, (d_m - eps_m) / eps_m, 0.0))
    return c, dc


def esdf_gradient(esdf: Esdf, points_m: np.ndarray, h_m: float = 0.05) -> tuple[np.ndarray, np.ndarray]:
    """(ESDF (N,), its central-difference gradient (N, 3)) at points (N, 3)."""
    offsets = np.concatenate([np.eye(3), -np.eye(3)]) * h_m
    d = esdf(np.concatenate([points_m, (points_m[:, None, :] + offsets).reshape(-1, 3)]))
    n = len(points_m)
    around = d[n:].reshape(n, 6)
    return d[:n], (around[:, :3] - around[:, 3:]) / (2 * h_m)


def _chomp_obstacle_gradient(esdf: Esdf, xi: np.ndarray, ends: tuple[np.ndarray, np.ndarray],
                             clearance_m: float, eps_m: float) -> np.ndarray:
    """Functional gradient (N, 3) of Σ c(x)‖x'‖ at the interior waypoints ``xi`` (N, 3)."""
    full = np.concatenate([ends[0][None], xi, ends[1][None]])
    vel = 0.5 * (full[2:] - full[:-2])
    acc = full[2:] - 2 * full[1:-1] + full[:-2]
    speed = np.linalg.norm(vel, axis=1, keepdims=True).clip(1e-9)
    unit = vel / speed
    d, grad_d = esdf_gradient(esdf, xi)
    c, dc = chomp_obstacle_cost(d - clearance_m, eps_m)
    grad_c = dc[:, None] * grad_d
    project = lambda v: v - unit * np.sum(unit * v, axis=1, keepdims=True)  # noqa: E731  (I − x̂'x̂'ᵀ) v
    curvature = project(acc) / speed ** 2
    return speed * (project(grad_c) - c[:, None] * curvature)


def chomp_iterates(esdf: Esdf, start_m: np.ndarray, goal_m: np.ndarray, clearance_m: float,
                   cfg: MapPlanConfig = DEFAULT_MAP_PLAN):
    """CHOMP's paths (K, 3), start to goal: the straight line with waypoints every
    ``chomp_spacing_m``, then each covariant update's result, ``chomp_iterations`` in all."""
    n = max(2, math.ceil(np.linalg.norm(goal_m - start_m) / cfg.chomp_spacing_m)) - 1  # interior points
    xi = start_m + np.outer(np.arange(1, n + 1) / (n + 1), goal_m - start_m)
    K = np.eye(n + 1, n, k=-1) * -1.0 + np.eye(n + 1, n)  # rows: x_1 − x_0, ..., x_{n+1} − x_n
    e = np.zeros((n + 1, 3))
    e[0], e[-1] = -start_m, goal_m
    A_inv = np.linalg.inv(K.T @ K)
    for _ in range(cfg.chomp_iterations):
        yield np.concatenate([start_m[None], xi, goal_m[None]])
        grad = (_chomp_obstacle_gradient(esdf, xi, (start_m, goal_m), clearance_m, cfg.chomp_eps_m)
                + cfg.chomp_smooth * (K.T @ (K @ xi + e)))
        step = A_inv @ grad
        xi = xi - step * (cfg.chomp_step_m / max(np.linalg.norm(step, axis=1).max(), 1e-12))


def plan_chomp(esdf: Esdf, start_m: np.ndarray, goal_m: np.ndarray,
               cfg: MapPlanConfig = DEFAULT_MAP_PLAN) -> MapPlan:
    """CHOMP from the straight line ``start_m`` -> ``goal_m`` (3,); no randomness. The plan is the
    first iterate (``chomp_iterates``) with the clearance all along it."""
    t0 = time.perf_counter()
    clearance = clearance_for(esdf, start_m, goal_m, cfg)
    if not clearance > 0:
        return MapPlan(np.zeros((0, 3)), False, time.perf_counter() - t0, 0)
    for it, path in enumerate(chomp_iterates(esdf, start_m, goal_m, clearance, cfg)):
        if path_is_free(esdf, path, clearance, cfg.check_step_m):
            return MapPlan(path, True, time.perf_counter() - t0, it)
    return MapPlan(np.zeros((0, 3)), False, time.perf_counter() - t0, cfg.chomp_iterations)


MAP_PLANNERS = {"rrt_star": plan_rrt_star, "chomp": plan_chomp}


# ------------------------------------------------------------------------------------- following

def lookahead_point(path_m: np.ndarray, position_m: np.ndarray, progress: int,
                    lookahead_m: float) -> tuple[np.ndarray, int]:
    """(the point ``lookahead_m`` along ``path_m`` (K, 3) after the projection of ``position_m`` on
    its segments from index ``progress`` on, the segment index of that projection)."""
    a, b = path_m[progress:-1], path_m[progress + 1:]
    ab = b - a
    t = np.clip(np.sum((position_m - a) * ab, axis=1) / np.maximum(np.sum(ab * ab, axis=1), 1e-12), 0, 1)
    k = int(np.argmin(np.linalg.norm(a + t[:, None] * ab - position_m, axis=1)))
    seg = progress + k
    point, left = a[k] + t[k] * ab[k], lookahead_m
    for j in range(seg, len(path_m) - 1):
        to_end = float(np.linalg.norm(path_m[j + 1] - point))
        if to_end >= left:
            return point + (path_m[j + 1] - point) * (left / max(to_end, 1e-12)), seg
        point, left = path_m[j + 1], left - to_end
    return path_m[-1], seg


class PathDirection:
    """``DirectionSource`` of the map-based planners: plans on the scene's ESDF at the first step,
    then points to ``lookahead_point``. Extras at the planning step: ``plan_found``, ``plan_s`` and
    ``plan_path_m`` (K, 3) (logged as ``/planner/path``)."""

    needs_geodesic = False

    def __init__(self, method: str, cfg: MapPlanConfig = DEFAULT_MAP_PLAN) -> None:
        self.plan_fn, self.cfg = MAP_PLANNERS[method], cfg
        self.esdf: Esdf | None = None
        self.plan: MapPlan | None = None
        self._progress = 0

    def reset(self, scene, goal_m, geodesic) -> None:
        if scene is None:
            raise ValueError("map-based planners plan on the scene's map: reset() needs a scene")
        self.esdf, self.plan, self._progress = scene.esdf, None, 0

    def direction(self, obs, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[PlanOutput, ...]]:
        if self.esdf is None:
            raise RuntimeError("PathDirection: call reset() before direction()")
        outputs: tuple[PlanOutput, ...] = ()
        if self.plan is None:
            start, goal = np.asarray(obs.position_m, float), np.asarray(goal_m, float)
            self.plan = self.plan_fn(self.esdf, start, goal, self.cfg)
            outputs = (ScalarOutput("plan_found", float(self.plan.found)),
                       ScalarOutput("plan_s", float(self.plan.plan_s)), PathOutput("path", self.plan.path_m))
        if not self.plan.found:
            return np.zeros(3), outputs
        target, self._progress = lookahead_point(self.plan.path_m, obs.position_m, self._progress,
                                                 self.cfg.lookahead_m)
        rel = target - obs.position_m
        n = float(np.linalg.norm(rel))
        return (rel / n if n > 1e-9 else np.zeros(3)), outputs


    def memory_bytes(self) -> int:
        """The map it plans on: the ESDF grid as held (float64, 0.1 m cells)."""
        return 0 if self.esdf is None else self.esdf.distance_m.nbytes


def _map_planner(method: str):
    def factory(map_plan: MapPlanConfig = DEFAULT_MAP_PLAN, obstacle: ObstacleConfig = DEFAULT_OBSTACLE,
                goal: GoalConfig = DEFAULT_GOAL, rmp: RmpConfig = DEFAULT_RMP) -> RmpPlanner:
        return RmpPlanner(method, PathDirection(method, map_plan), obstacle, goal, rmp)

    factory.__doc__ = f"{method}: plans once on the full ESDF ({MAP_PLANNERS[method].__doc__.split(';')[0]})."
    return factory


for _method in MAP_PLANNERS:
    register(_method)(_map_planner(_method))
