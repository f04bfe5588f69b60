"""The closed loop: sense -> plan -> act -> log, one episode.

Success, collision and timeout follow the paper's code (ethz-asl/rmp_dl): success within 0.30 m of
the goal, failure on collision, timeout after ``max_steps`` planner steps of 0.04 s (and, ours, a
failure when the planner's own state runs away, ``Outcome.DIVERGED``). rmp_dl's
evaluation runs the default ``general_config.yml`` (``max_length: 2000``); its training config has
1000, which every figure committed before the transfer study used (their scripts pass
``--max-steps 1000``). Long routes (a 40 m building) can scale the budget with the route:
``steps_per_geodesic_m`` > 0 gives ``max(max_steps, ceil(steps_per_geodesic_m * geodesic start-goal
distance))`` steps.

The fidelity study (issue 14, ``sim.fidelity``) adds what a real vehicle's loop has, each off by
default (the paper's loop): ``sensor_rate_hz`` below the planner rate (the planner reuses the last
frame, cast from where the vehicle was), ``latency_steps`` planner periods from sensing to the
command taking effect, and noise on the state the planner sees (``StateNoiseConfig``). A turning
sensor pattern (the depth camera) looks along the horizontal velocity the planner sees, and
along the start-goal direction until the vehicle moves.
"""

from __future__ import annotations

import collections
import enum
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from planner.base import Observation, Planner, ScalarOutput
from scenes.fields import GeodesicField
from scenes.scene import Scene
from sim.configtree import later
from sim.sensing.rays import RaySensor, Reading
from sim.vehicles.base import Vehicle, VehicleState, trapezoid_step

if TYPE_CHECKING:
    from sim.logs.writer import EpisodeLogger


class Outcome(enum.StrEnum):
    SUCCESS = "success"
    COLLISION = "collision"
    TIMEOUT = "timeout"
    DIVERGED = "diverged"  # the planner's state left every physical range (``plausible_state``): a failure


# Faster than any MAV flies by two orders of magnitude: a planner state beyond it has run away (the
# quadrotor's reference, integrating ever larger commands near a wall, reached 1e250 m/s within
# 0.3 s on bundlefusion_apt0; twenty-first session), and the loop ends the episode there.
MAX_PLANNER_SPEED_MPS = 1e3


def plausible_state(obs: Observation) -> bool:
    """Whether the planner's position and velocity (3,) are finite and its speed below
    ``MAX_PLANNER_SPEED_MPS``."""
    v = np.asarray(obs.velocity_mps, float)
    return bool(np.isfinite(obs.position_m).all() and np.isfinite(v).all()
                and float(v @ v) < MAX_PLANNER_SPEED_MPS ** 2)


@dataclass(frozen=True)
class StateNoiseConfig:
    """Gaussian noise (per axis, per planner step) on the body state the estimator measures (world
    frame). It reaches the planner where the planner plans from the body: the point mass, and the
    quadrotor with ``plan_from = "state"``; a planner that plans from the reference never sees it."""

    position_std_m: float = 0.0      # issue 14: 0.05 m, typical of visual-inertial odometry
    velocity_std_mps: float = 0.0    # issue 14: 0.05 m/s

    def __post_init__(self) -> None:
        if not (self.position_std_m >= 0 and self.velocity_std_mps >= 0):
            raise ValueError("state noise standard deviations must be >= 0")


# Where a frame says it was cast from (``Observation.ray_origin_m``, thirty-first session): "planner",
# the planner's own state when it was cast (the paper's loop, where the two are one); "estimate",
# the body's position as the estimator measured it then (``StateNoiseConfig``'s noise), the pose a
# real point cloud is registered with; "true", the body's true position, a diagnostic bound no
# vehicle has. A planner with ``BodyConfig.reexpress`` reads the frame from its own position.
FRAME_ORIGINS = ("planner", "estimate", "true")


@dataclass(frozen=True)
class EpisodeConfig:
    max_steps: int = 2000            # rmp_dl configs/default general_config.yml planner.max_length
    steps_per_geodesic_m: float = 0.0  # > 0: budget grows with the route (about 50 steps/m at 0.5 m/s)
    goal_tolerance_m: float = 0.30   # rmp_dl: success radius
    log_rays_every: int = 1          # decimation of the heavy /rays topic
    log_trajectory_every: int = 5
    sensor_rate_hz: float = later(0.0)    # 0: a frame every planner step (the paper); issue 14: 10 Hz
    latency_steps: int = later(0)         # planner periods from sensing to command; issue 14: 1 (40 ms)
    state_noise: StateNoiseConfig = later(default_factory=StateNoiseConfig)
    heading_rate_max_radps: float = later(0.0)  # turning sensor's yaw-rate cap; 0 = none (PX4: 45 deg/s)
    predict_latency: bool = later(False)  # plan from the state the pending commands lead to (Smith predictor)
    frame_origin: str = later("planner")  # the pose a frame is stamped with (FRAME_ORIGINS)

    def __post_init__(self) -> None:
        if self.sensor_rate_hz < 0 or self.latency_steps < 0 or self.heading_rate_max_radps < 0:
            raise ValueError("sensor_rate_hz, latency_steps and heading_rate_max_radps must be >= 0")
        if self.frame_origin not in FRAME_ORIGINS:
            raise ValueError(f"frame_origin must be one of {FRAME_ORIGINS}, got {self.frame_origin!r}")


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
    tracking_rms_m: float = 0.0      # RMS body-to-reference distance (VehicleState.tracking_error_m)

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


def initial_heading(start_m: np.ndarray, goal_m: np.ndarray) -> float:
    """Heading (rad about +z) from start to goal; 0 when they are stacked vertically."""
    d = np.asarray(goal_m, float) - np.asarray(start_m, float)
    return math.atan2(d[1], d[0]) if math.hypot(d[0], d[1]) > 1e-9 else 0.0


class Senses:
    """What the planner receives and when its commands act: frames at ``cfg.sensor_rate_hz``, the
    state with ``cfg.state_noise``, commands ``cfg.latency_steps`` periods late (module doc).

    ``rng`` draws the sensor noise; state noise draws from a child stream of it
    (``Generator.spawn``), so switching it on leaves the sensor's draws unchanged.
    """

    MIN_TURN_SPEED_MPS = 0.1  # below this horizontal speed a turning sensor keeps its heading

    def __init__(self, sensor: RaySensor, cfg: EpisodeConfig, rng: np.random.Generator | None,
                 heading_rad: float, dt_s: float):
        self.sensor, self.cfg, self.rng, self.heading, self.dt_s = sensor, cfg, rng, heading_rad, dt_s
        noisy = cfg.state_noise.position_std_m > 0 or cfg.state_noise.velocity_std_mps > 0
        if noisy and rng is None:
            raise ValueError("state noise needs an np.random.Generator (rng=...)")
        self.state_rng = rng.spawn(1)[0] if noisy else None
        self.frame: tuple[int, Reading, np.ndarray] | None = None  # (frame index, reading, origin estimate)
        self.pending = collections.deque(np.zeros(3) for _ in range(cfg.latency_steps))
        self.applied = np.zeros(3)  # the command acting this period (the vehicle's trapezoid's a0)
        self.measured_m: np.ndarray | None = None  # the body's measured position this period (estimate)

    def estimate(self, vehicle: Vehicle, state: VehicleState) -> tuple[np.ndarray, np.ndarray]:
        """The planner's position (3,) m and velocity (3,) m/s: ``vehicle.planner_state`` given the
        body's state as the estimator measures it (the true state plus noise). Keeps the measured
        position (``measured_m``) for a frame's pose (``EpisodeConfig.frame_origin``)."""
        if self.state_rng is None:
            self.measured_m = np.asarray(state.position_m, float)
            return self.predict(*vehicle.planner_state(state))
        n = self.cfg.state_noise
        measured = (state.position_m + n.position_std_m * self.state_rng.standard_normal(3),
                    state.velocity_mps + n.velocity_std_mps * self.state_rng.standard_normal(3))
        self.measured_m = measured[0]
        return self.predict(*vehicle.planner_state(state, measured))

    def frame_pose(self, planner_m: np.ndarray, state: VehicleState) -> np.ndarray:
        """The origin (3,) m a new frame is stamped with (``EpisodeConfig.frame_origin``)."""
        origin = self.cfg.frame_origin
        if origin == "estimate":
            return self.measured_m.copy()
        return np.array(state.position_m, float) if origin == "true" else planner_m

    def predict(self, position_m: np.ndarray, velocity_mps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """With ``cfg.predict_latency``: the planner's state (3,), (3,) carried through the commands
        still in flight, each period a trapezoid as the vehicles integrate it, i.e. the state when
        the next command starts to act (a Smith predictor; the autopilot knows its own delay). Off,
        or without latency: the state unchanged."""
        if not (self.cfg.predict_latency and self.pending):
            return position_m, velocity_mps
        x, v, a0 = np.asarray(position_m, float), np.asarray(velocity_mps, float), self.applied
        for a1 in self.pending:
            x, v = trapezoid_step(x, v, a0, a1, self.dt_s)
            a0 = a1
        return x, v

    def _turn(self, velocity_mps: np.ndarray) -> None:
        """Turn the heading toward the horizontal velocity, at most ``heading_rate_max_radps``."""
        if math.hypot(velocity_mps[0], velocity_mps[1]) <= self.MIN_TURN_SPEED_MPS:
            return
        delta = math.atan2(velocity_mps[1], velocity_mps[0]) - self.heading
        delta = (delta + math.pi) % (2.0 * math.pi) - math.pi
        cap = self.cfg.heading_rate_max_radps * self.dt_s
        self.heading += delta if cap <= 0 else max(-cap, min(cap, delta))

    def _frame_index(self, time_s: float, step: int) -> int:
        rate = self.cfg.sensor_rate_hz
        return step if rate <= 0 else int(math.floor(time_s * rate + 1e-9))

    def observe(self, vehicle: Vehicle, state: VehicleState, step: int) -> tuple[Observation, np.ndarray]:
        """The observation at ``state`` and the true origin (3,) of the rays it holds."""
        position, velocity = self.estimate(vehicle, state)
        self._turn(velocity)
        index = self._frame_index(state.time_s, step)
        if self.frame is None or self.frame[0] != index:
            reading = self.sensor.read(state.position_m, rng=self.rng, heading_rad=self.heading)
            self.frame = (index, reading, self.frame_pose(position, state))
        _, reading, origin_estimate = self.frame
        obs = Observation(position_m=position, velocity_mps=velocity, ray_dirs=reading.dirs,
                          ray_distance_m=reading.distance_m, max_range_m=self.sensor.cfg.max_range_m,
                          time_s=state.time_s, ray_origin_m=origin_estimate)
        return obs, reading.origin_m

    def command(self, accel_mps2: np.ndarray) -> np.ndarray:
        """The command (3,) that acts this period: ``accel_mps2`` itself, or one ``latency_steps`` old."""
        if not self.pending:
            return accel_mps2
        self.pending.append(np.asarray(accel_mps2, float))
        self.applied = self.pending.popleft()
        return self.applied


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
    """Fly one episode from ``start_m`` to ``goal_m`` (3,) m and report what happened.

    ``rng`` draws the sensor's noise and dropouts and, through child streams, the state noise
    and the vehicle's disturbances (``Vehicle.reset``)."""
    goal, start = np.asarray(goal_m, float), np.asarray(start_m, float)
    max_steps = step_budget(cfg, scene, start, goal, geodesic)
    state = vehicle.reset(start, rng=None if rng is None else rng.spawn(2)[1])
    planner.reset(scene, goal, geodesic=geodesic)
    senses = Senses(sensor, cfg, rng, initial_heading(start, goal), vehicle.dt_s)
    path, query, clearances, track = [state.position_m.copy()], [], [], []
    outcome, series = Outcome.TIMEOUT, {}
    for k in range(max_steps):
        obs, ray_origin = senses.observe(vehicle, state, k)
        if not plausible_state(obs):
            outcome = Outcome.DIVERGED
            break
        plan = planner.step(obs)
        state = vehicle.step(senses.command(plan.accel_mps2))
        path.append(state.position_m.copy())
        query.append(plan.query_s)
        clearances.append(float(scene.esdf(state.position_m[None])[0]))
        track.append(state.tracking_error_m)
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
                       "tracking_error_m": state.tracking_error_m,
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
                         series={name: np.asarray(v) for name, v in series.items()},
                         tracking_rms_m=float(np.sqrt(np.mean(np.square(track)))) if track else 0.0)
