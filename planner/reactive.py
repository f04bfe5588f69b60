"""Reactive RMP planners: raycasting obstacle avoidance + a (guided) goal policy.

``RmpPlanner`` is the one planner class: the baseline (Pantic et al. ICRA 2023) uses a straight
line to the goal, the expert (Meijer et al.) the privileged geodesic direction, ``expert_clearance``
the privileged clearance-field direction (issue 12 §3: progress towards open space), and the learned
planners (``planner.learned``) a network's direction, all through a ``DirectionSource``. Per step:
``accel = (A_obs + I)⁺ (Σ A_i f_i + f_goal)`` (rmp_dl: avoidance and goal RMPs summed).
"""

from __future__ import annotations

import dataclasses
import functools
import time
from typing import TYPE_CHECKING

import numpy as np

from planner.base import Observation, PlanStep, PolicyTerm, VectorOutput
from planner.policies import (
    DEFAULT_GOAL,
    DEFAULT_OBSTACLE,
    EXPERT_OBSTACLE,
    IDENTITY3,
    DirectionSource,
    GeodesicDirection,
    GoalConfig,
    ObstacleConfig,
    StraightLineDirection,
    goal_policy,
    raycast_obstacle_policy,
    turn_toward,
)
from planner.raymemory import DEFAULT_MEMORY, RayMemory, RayMemoryConfig
from planner.registry import register
from planner.rmp import DEFAULT_RMP, RmpConfig, resolve, resolve_with_identity
from planner.sweep import (
    DEFAULT_BODY,
    BodyConfig,
    network_ranges,
    policy_ranges,
    reexpressed_ranges,
    swept_sphere_ranges,
)
from scenes.constants import N_RAYS
from scenes.halton import halton_directions

if TYPE_CHECKING:
    from scenes.fields import ClearanceFieldConfig, GeodesicField
    from scenes.scene import Scene

GOAL_MATCH_TOL_M = 1e-6  # a passed geodesic field must have been computed for this goal


@functools.cache
def compile_step_kernels() -> None:
    """Compile (or load from numba's on-disk cache) the step's kernels once per process, so that no
    timed step pays for it (about 10 s on the first run after an install, well under 1 s after)."""
    one_ray = np.array([[1.0, 0.0, 0.0]])
    ob = raycast_obstacle_policy(one_ray, np.array([1.0]), np.zeros(3))
    one_ray.flags.writeable = False  # the sensor's directions are read-only: numba types them apart
    raycast_obstacle_policy(one_ray, np.array([1.0]), np.zeros(3))
    f_goal, _ = goal_policy(np.zeros(3), np.zeros(3), np.ones(3), DEFAULT_GOAL, np.ones(3))
    resolve_with_identity(ob.Af, ob.A, f_goal, DEFAULT_RMP.rtol, DEFAULT_RMP.atol)


def frame_offset(obs: Observation) -> np.ndarray | None:
    """Where the frame was cast from, less where the planner is (3,) m, world frame
    (``Observation.ray_origin_m - position_m``); None when they coincide."""
    offset = obs.ray_origin_m - obs.position_m
    return offset if offset.any() else None


class RmpPlanner:
    """Obstacle RMP (rays) + goal RMP whose direction comes from ``direction_source``."""

    def __init__(self, name: str, direction_source: DirectionSource,
                 obstacle: ObstacleConfig = DEFAULT_OBSTACLE, goal: GoalConfig = DEFAULT_GOAL,
                 rmp: RmpConfig = DEFAULT_RMP, memory: RayMemoryConfig = DEFAULT_MEMORY,
                 body: BodyConfig = DEFAULT_BODY) -> None:
        self.name = name
        self.body_cfg = body  # the sphere the obstacle policies keep clear (planner.sweep)
        # with memory.for_obstacles the whole planner reads the binned full-sphere view
        self.view = RayMemory(halton_directions(N_RAYS), memory) if memory.for_obstacles else None
        self.direction_source = direction_source
        self.obstacle_cfg = obstacle
        self.goal_cfg = goal
        self.rmp_cfg = rmp
        self._goal_m: np.ndarray | None = None
        self._turned: tuple[float, np.ndarray] | None = None  # (time s, ŷ (3,)) of the last step
        compile_step_kernels()

    def reset(self, scene: Scene | None, goal_m, geodesic: GeodesicField | None = None) -> None:
        """Start an episode towards ``goal_m`` (3,); the geodesic is used/computed only if needed."""
        goal = np.asarray(goal_m, dtype=np.float64)
        if goal.shape != (3,) or not np.isfinite(goal).all():
            raise ValueError(f"{self.name}: goal_m must be a finite (3,) vector, got {goal_m!r}")
        if self.direction_source.needs_geodesic:
            geodesic = self._geodesic_for(scene, goal, geodesic)
        else:
            geodesic = None
        self.direction_source.reset(scene, goal, geodesic)
        if self.view is not None:
            self.view.reset()
        self._goal_m = goal
        self._turned = None

    def memory_bytes(self) -> int:
        """What the planner holds beyond a reading (weights or map; ``DirectionSource.memory_bytes``)."""
        return self.direction_source.memory_bytes()

    def _geodesic_for(self, scene, goal: np.ndarray, geodesic):
        if geodesic is None:
            if scene is None:
                raise ValueError(f"{self.name}: needs a scene or a precomputed geodesic field")
            return scene.geodesic(goal)
        if np.linalg.norm(np.asarray(geodesic.goal_m) - goal) > GOAL_MATCH_TOL_M:
            raise ValueError(f"{self.name}: geodesic field is for goal {geodesic.goal_m}, not {goal}")
        return geodesic

    def step(self, obs: Observation) -> PlanStep:
        """One control tick: commanded acceleration (3,) m/s² and its terms; times itself."""
        t0 = time.perf_counter()
        if self._goal_m is None:
            raise RuntimeError(f"{self.name}: call reset() before step()")
        if self.view is not None:
            obs = self.view.view(obs)
        frame, offset = obs, (frame_offset(obs) if self.body_cfg.reexpress else None)
        sensed, obs = self._readings(frame, offset)
        ob = self._obstacles(frame, sensed, obs, offset)
        y, outputs = self.direction_source.direction(obs, self._goal_m)
        y = self._turn_limited(y, obs.time_s)
        f_goal, A_goal = goal_policy(obs.position_m, obs.velocity_mps, self._goal_m, self.goal_cfg, y)
        accel_obs, accel = self._resolve(ob.Af, ob.A, f_goal, A_goal)
        terms = (PolicyTerm("obstacle", accel_obs, ob.A, accel_obs),
                 PolicyTerm("goal", f_goal, A_goal, f_goal))  # A_goal = I: resolves to f_goal
        return PlanStep(accel, terms, time.perf_counter() - t0, outputs)

    def _readings(self, frame: Observation, offset: np.ndarray | None) -> tuple[Observation, Observation]:
        """(the frame read from the planner's position: ``frame`` itself unless ``offset``, the
        direction source's reading: that, or with ``for_network`` the body's swept ranges)."""
        d, L = frame.ray_distance_m, frame.max_range_m
        sensed = frame if offset is None else dataclasses.replace(
            frame, ray_origin_m=frame.position_m,
            ray_distance_m=reexpressed_ranges(frame.ray_dirs, d, offset, L))
        if not self.body_cfg.for_network:
            return sensed, sensed
        return sensed, dataclasses.replace(sensed, ray_distance_m=network_ranges(  # as sim.eval.batch
            frame.ray_dirs, d, self.body_cfg, L, offset))

    def _obstacles(self, frame: Observation, sensed: Observation, obs: Observation,
                   offset: np.ndarray | None):
        """The summed obstacle RMP on the sensor's reading, for the body (and its margin) of
        ``body_cfg``: ``frame`` as cast, ``sensed`` that reading from the planner's position (the
        frame itself unless ``reexpress``, ``offset`` (3,) m the frame's origin less that
        position), ``obs`` the direction source's reading (the swept ranges with ``for_network``,
        which then serve the policies too). A near field (``near_field_m``) blends the swept ranges
        back to the sensor's beyond it (``planner.sweep.near_field_ranges``); with
        ``near_field_brakes`` the damping term keeps the swept ranges; ``lead_s`` reads both ahead
        along the planner's velocity (``planner.sweep.led_ranges``)."""
        body, cfg = self.body_cfg, self.obstacle_cfg
        cutoff = min(cfg.radius_m, sensed.max_range_m)
        swept = obs.ray_distance_m if body.obstacles_read_network_ranges else swept_sphere_ranges(
            frame.ray_dirs, frame.ray_distance_m, body.obstacle_radius_m, frame.max_range_m, cutoff, offset)
        dist, damp = policy_ranges(sensed.ray_dirs, sensed.ray_distance_m, swept, sensed.velocity_mps, body,
                                   cutoff)
        return raycast_obstacle_policy(sensed.ray_dirs, dist, sensed.velocity_mps, cfg, sensed.max_range_m,
                                       damp_distance_m=damp)

    def _turn_limited(self, y: np.ndarray | None, time_s: float) -> np.ndarray | None:
        """The guided direction ``y`` (3,) turned from the last step's by at most
        ``goal.turn_rate_max_radps`` times the time since (``policies.turn_toward``); unchanged with
        the rate 0, an unguided (None) or undefined (zero) direction, or on an episode's first step."""
        rate = self.goal_cfg.turn_rate_max_radps
        if rate <= 0 or y is None or float(np.linalg.norm(y)) < 1e-9:
            return y
        if self._turned is not None and time_s > self._turned[0]:
            y = turn_toward(self._turned[1], y, rate * (time_s - self._turned[0]))
        self._turned = (time_s, y / np.linalg.norm(y))
        return y

    def _resolve(self, Af_obs: np.ndarray, A_obs: np.ndarray, f_goal: np.ndarray,
                 A_goal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(obstacle-alone acceleration A_obs⁺ Af_obs, combined (A_obs + A_goal)⁺ (Af_obs + A_goal f_goal)).

        With A_goal = I (``IDENTITY3``) one compiled eigen-decomposition serves both
        (``resolve_with_identity``); otherwise two generic resolves.
        """
        if A_goal is IDENTITY3:
            return resolve_with_identity(Af_obs, A_obs, f_goal, self.rmp_cfg.rtol, self.rmp_cfg.atol)
        return (resolve(Af_obs, A_obs, self.rmp_cfg),
                resolve(Af_obs + A_goal @ f_goal, A_obs + A_goal, self.rmp_cfg))


@register("baseline")
def baseline_planner(obstacle: ObstacleConfig = DEFAULT_OBSTACLE, goal: GoalConfig = DEFAULT_GOAL,
                     rmp: RmpConfig = DEFAULT_RMP, memory: RayMemoryConfig = DEFAULT_MEMORY,
                     body: BodyConfig = DEFAULT_BODY) -> RmpPlanner:
    """Pantic et al. 2023: raycasting avoidance + straight-line goal attractor (``memory``: the
    fidelity study's binned view of other sensors, ``planner.raymemory``; ``body``: the sphere the
    obstacle policies keep clear, ``planner.sweep``)."""
    return RmpPlanner("baseline", StraightLineDirection(), obstacle, goal, rmp, memory, body)


@register("expert")
def expert_planner(obstacle: ObstacleConfig = EXPERT_OBSTACLE, goal: GoalConfig = DEFAULT_GOAL,
                   rmp: RmpConfig = DEFAULT_RMP, body: BodyConfig = DEFAULT_BODY) -> RmpPlanner:
    """Privileged expert: geodesic-guided goal policy + its own avoidance gains (rmp_dl); ``body``:
    the sphere its obstacle policies keep clear (``planner.sweep``; the fidelity study)."""
    return RmpPlanner("expert", GeodesicDirection(), obstacle, goal, rmp, body=body)


class ClearanceDirection(GeodesicDirection):
    """ŷ = clearance-field direction at x (``scenes.fields.compute_clearance`` on the scene's ESDF,
    computed at ``reset``; privileged: the clearance label's oracle in closed loop); output
    ``clearance_direction``."""

    needs_geodesic = False  # it computes its own field from the scene

    def __init__(self, clearance: ClearanceFieldConfig | None = None) -> None:
        super().__init__()
        self.clearance = clearance  # None: scenes.fields.DEFAULT_CLEARANCE

    def reset(self, scene, goal_m, geodesic) -> None:
        from scenes.fields import DEFAULT_CLEARANCE, compute_clearance

        if scene is None:
            raise ValueError("expert_clearance needs the scene (its ESDF) to compute its field")
        field = compute_clearance(scene.esdf, goal_m, scene.field_cfg, self.clearance or DEFAULT_CLEARANCE)
        super().reset(scene, goal_m, field)

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[VectorOutput, ...]]:
        y, _ = super().direction(obs, goal_m)
        return y, (VectorOutput("clearance_direction", y),)


@register("expert_clearance")
def expert_clearance_planner(obstacle: ObstacleConfig = EXPERT_OBSTACLE, goal: GoalConfig = DEFAULT_GOAL,
                             rmp: RmpConfig = DEFAULT_RMP,
                             clearance: ClearanceFieldConfig | None = None) -> RmpPlanner:
    """Privileged expert on the clearance field (prefers wide openings to the shortest path); the
    expert's avoidance gains."""
    return RmpPlanner("expert_clearance", ClearanceDirection(clearance), obstacle, goal, rmp)
