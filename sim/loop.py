"""The closed loop: sense -> plan -> act -> log, one episode.

Success, collision and timeout follow the paper's code (ethz-asl/rmp_dl): success within 0.30 m of
the goal, failure on collision, timeout after ``max_steps`` planner steps of 0.04 s. rmp_dl's
evaluation runs the default ``general_config.yml`` (``max_length: 2000``); its training config has
1000, which every figure committed before the transfer study used (their scripts pass
``--max-steps 1000``). Long routes (a 40 m building) can scale the budget with the route:
``steps_per_geodesic_m`` > 0 gives ``max(max_steps, ceil(steps_per_geodesic_m * geodesic start-goal
distance))`` steps.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.base import Observation, Planner, ScalarOutput
from scenes.fields import GeodesicField
from scenes.scene import Scene
from sim.sensing.rays import RaySensor
from sim.vehicles.base import Vehicle, VehicleState

if TYPE_CHECKING:
    from sim.logs.writer import EpisodeLogger


class Outcome(enum.StrEnum):
    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"


@dataclass(frozen=True)
class EpisodeConfig:
    max_steps: int = 2000            # rmp_dl configs/default general_config.yml planner.max_length
    steps_per_geodesic_m: float = 0.0  # > 0: budget grows with the route (about 50 steps/m at 0.5 m/s)
    goal_tolerance_m: float = 0.30   # rmp_dl: success radius
    log_rays_every: int = 1          # decimation of the heavy /rays topic
    log_trajectory_every: int = 5


@dataclass(frozen=True, eq=False)
class EpisodeResult:
    """One episode: ``positions_m`` (T+1, 3) world frame, ``query_s`` (T,) planner wall times, and
    ``series``: each scalar the planner reported (``ScalarOutput``), in step order."""

    outcome: Outcome
    steps: int
    sim_time_s: float
    path_length_m: float
    min_clearance_m: float
    positions_m: np.ndarray
    query_s: np.ndarray
    series: dict[str, np.ndarray] = field(default_factory=dict)  # ScalarOutput name -> (k,) per step

    @property
    def query_ms_mean(self) -> float:
        return float(1e3 * self.query_s.mean()) if len(self.query_s) else float("nan")

    @property
    def query_ms_p95(self) -> float:
        return float(1e3 * np.percentile(self.query_s, 95)) if len(self.query_s) else float("nan")

    @property
    def query_ms_max(self) -> float:
        """The slowest query: a map-based planner's planning step."""
        return float(1e3 * self.query_s.max()) if len(self.query_s) else float("nan")


def _observe(sensor: RaySensor, vehicle: Vehicle, state: VehicleState, rng) -> tuple[Observation, np.ndarray]:
    """The planner's observation (rays cast from the body) and the rays' origin (3,)."""
    reading = sensor.read(state.position_m, rng=rng)
    position, velocity = vehicle.planner_state(state)
    obs = Observation(position_m=position, velocity_mps=velocity,
                      ray_dirs=reading.dirs, ray_distance_m=reading.distance_m,
                      max_range_m=sensor.cfg.max_range_m, time_s=state.time_s)
    return obs, reading.origin_m


def _log_step(logger: EpisodeLogger, k: int, cfg: EpisodeConfig, obs: Observation, ray_origin_m, plan,
              state, path: list, metrics: dict) -> None:
    t = state.time_s
    logger.log_state(t, state.position_m, state.quat_wxyz)
    if k % cfg.log_rays_every == 0:
        logger.log_rays(t, ray_origin_m, obs.ray_dirs, obs.ray_distance_m, obs.max_range_m)
    terms = [(term.name, term.accel_mps2) for term in plan.terms] + [("resolved", plan.accel_mps2)]
    logger.log_rmp(t, obs.position_m, terms)
    from sim.logs.outputs import log_output  # the writer's stack loads only when logging

    for output in plan.outputs:  # typed planner outputs (planner.base.PlanOutput), one topic each
        log_output(logger, t, obs.position_m, output)
    if k % cfg.log_trajectory_every == 0:
        logger.log_trajectory(t, np.asarray(path))
    logger.log_metrics(t, metrics)


def step_budget(cfg: EpisodeConfig, scene: Scene, start_m: np.ndarray, goal_m: np.ndarray,
                geodesic: GeodesicField | None) -> int:
    """Planner steps before a timeout: ``cfg.max_steps``, or more on a long route (module docstring)."""
    if cfg.steps_per_geodesic_m <= 0:
        return cfg.max_steps
    field = geodesic if geodesic is not None else scene.geodesic(goal_m)
    route_m = float(field.distance(start_m[None])[0])
    if not np.isfinite(route_m):
        return cfg.max_steps
    return max(cfg.max_steps, int(np.ceil(cfg.steps_per_geodesic_m * route_m)))


def run_episode(scene: Scene, planner: Planner, vehicle: Vehicle, sensor: RaySensor, start_m, goal_m,
                cfg: EpisodeConfig = EpisodeConfig(), rng: np.random.Generator | None = None,
                logger: EpisodeLogger | None = None, geodesic: GeodesicField | None = None) -> EpisodeResult:
    """Fly one episode from ``start_m`` to ``goal_m`` (3,) m and report what happened."""
    goal = np.asarray(goal_m, float)
    max_steps = step_budget(cfg, scene, np.asarray(start_m, float), goal, geodesic)
    state = vehicle.reset(np.asarray(start_m, float))
    planner.reset(scene, goal, geodesic=geodesic)
    path, query, clearances = [state.position_m.copy()], [], []
    outcome, series = Outcome.TIMEOUT, {}
    for k in range(max_steps):
        obs, ray_origin = _observe(sensor, vehicle, state, rng)
        plan = planner.step(obs)
        state = vehicle.step(plan.accel_mps2)
        path.append(state.position_m.copy())
        query.append(plan.query_s)
        clearances.append(float(scene.esdf(state.position_m[None])[0]))
        for output in plan.outputs:
            if isinstance(output, ScalarOutput):
                series.setdefault(output.name, []).append(float(output.value))
        if state.collided:
            outcome = Outcome.COLLISION
        elif np.linalg.norm(state.position_m - goal) < cfg.goal_tolerance_m:
            outcome = Outcome.SUCCESS
        done = outcome is not Outcome.TIMEOUT
        if logger is not None:
            metrics = {"step": k, "query_time_ms": 1e3 * plan.query_s, "clearance_m": clearances[-1],
                       "speed_mps": float(np.linalg.norm(state.velocity_mps)),
                       "goal_distance_m": float(np.linalg.norm(state.position_m - goal)),
                       "outcome": outcome.value if done or k == max_steps - 1 else "running"}
            _log_step(logger, k, cfg, obs, ray_origin, plan, state, path, metrics)
        if done:
            break
    positions = np.asarray(path)
    if logger is not None:
        logger.log_trajectory(state.time_s, positions)
    return EpisodeResult(outcome=outcome, steps=len(query), sim_time_s=float(state.time_s),
                         path_length_m=float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()),
                         min_clearance_m=float(min(clearances)) if clearances else float("nan"),
                         positions_m=positions, query_s=np.asarray(query),
                         series={name: np.asarray(v) for name, v in series.items()})
