"""Planner interfaces: the observation a planner sees, the step it returns, the protocol.

Frames and units: world frame, metres, seconds (z up), as everywhere in this project.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

if TYPE_CHECKING:
    from scenes.fields import GeodesicField
    from scenes.scene import Scene

UNIT_TOL = 1e-6  # |‖ray_dir‖² − 1| allowed for a "unit" ray direction


def _vec3(name: str, v) -> np.ndarray:
    a = np.asarray(v, dtype=np.float64)
    if a.shape != (3,) or not np.isfinite(a).all():
        raise ValueError(f"Observation.{name}: expected a finite (3,) vector, got shape {a.shape}: {a}")
    return a


LATER_KEY = "later_neutral"  # the metadata key of later fields; sim.configtree.later uses it too


def later_field(default):
    """A config field added after results were recorded under its tree's hash: ``sim.configtree.later``
    for the planner package, which cannot import ``sim``. At ``default`` it is no part of a config's
    identity, so every earlier hash stands."""
    return field(default=default, metadata={LATER_KEY: (default, default)})


@dataclass(frozen=True, eq=False)
class Observation:
    """What a reactive planner sees at one instant.

    ``position_m`` (3,), ``velocity_mps`` (3,) of the vehicle; ``ray_dirs`` (N, 3) unit ray
    directions in the world frame; ``ray_distance_m`` (N,) hit distance along each ray, a miss
    reads ``max_range_m`` (``sim.sensing.rays``) or ``inf``, both ignored; NaN or negative readings are
    rejected by the planners (ValueError); ``time_s`` sim time (s). ``ray_origin_m`` (3,) is where
    the rays were cast from, in the planner's own (estimated) frame: a frame older than the
    state (a sensor slower than the planner) was cast from elsewhere; ``None`` = ``position_m``.
    Shapes, finiteness of the state and unit ray directions are checked here.
    """

    position_m: np.ndarray
    velocity_mps: np.ndarray
    ray_dirs: np.ndarray
    ray_distance_m: np.ndarray
    max_range_m: float
    time_s: float = 0.0
    ray_origin_m: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "position_m", _vec3("position_m", self.position_m))
        origin = self.position_m if self.ray_origin_m is None else _vec3("ray_origin_m", self.ray_origin_m)
        object.__setattr__(self, "ray_origin_m", origin)
        object.__setattr__(self, "velocity_mps", _vec3("velocity_mps", self.velocity_mps))
        dirs = np.asarray(self.ray_dirs, dtype=np.float64)
        dist = np.asarray(self.ray_distance_m, dtype=np.float64)
        if dirs.ndim != 2 or dirs.shape[1] != 3 or dist.shape != (dirs.shape[0],):
            raise ValueError(f"Observation: expected ray_dirs (N, 3) and ray_distance_m (N,), "
                             f"got {dirs.shape} and {dist.shape}")
        norm2 = np.einsum("ij,ij->i", dirs, dirs)
        if not (np.abs(norm2 - 1.0) <= UNIT_TOL).all():  # also catches NaN/inf directions
            bad = int((~(np.abs(norm2 - 1.0) <= UNIT_TOL)).sum())
            raise ValueError(f"Observation.ray_dirs: {bad} of {len(dirs)} rays are not finite unit vectors")
        object.__setattr__(self, "ray_dirs", dirs)
        object.__setattr__(self, "ray_distance_m", dist)
        object.__setattr__(self, "max_range_m", float(self.max_range_m))
        object.__setattr__(self, "time_s", float(self.time_s))


@dataclass(frozen=True, eq=False)
class PolicyTerm:
    """One policy's contribution: its ``f`` (3,) m/s², metric ``A`` (3, 3), and ``accel_mps2`` (3,),
    the acceleration that policy alone resolves to (``A⁺ A f``), for logging arrows."""

    name: str
    f: np.ndarray
    A: np.ndarray
    accel_mps2: np.ndarray


@dataclass(frozen=True, eq=False)
class ScalarOutput:
    """A named scalar a planner reports each step (e.g. the LSTM's influence); logged as a series
    on topic ``/planner/<name>`` and collected into ``EpisodeResult.series[name]``."""

    name: str
    value: float


@dataclass(frozen=True, eq=False)
class DistributionOutput:
    """A probability over unit directions, world frame: ``dirs`` (n, 3), ``probs`` (n,) summing to 1
    (a network's output over its Halton directions); logged as a point cloud ``/planner/<name>``."""

    name: str
    dirs: np.ndarray
    probs: np.ndarray


@dataclass(frozen=True, eq=False)
class VectorOutput:
    """A named world-frame vector (3,) drawn as an arrow from the planner's position (e.g. the
    geodesic direction, or the direction of the chosen output mode); topic ``/planner/<name>``."""

    name: str
    vector: np.ndarray


@dataclass(frozen=True, eq=False)
class PathOutput:
    """A planned path ``points_m`` (K, 3) world frame (a map-based planner's plan); logged once as a
    line strip on ``/planner/<name>``."""

    name: str
    points_m: np.ndarray


PlanOutput = ScalarOutput | DistributionOutput | VectorOutput | PathOutput


@dataclass(frozen=True, eq=False)
class PlanStep:
    """A planner's output: commanded ``accel_mps2`` (3,) world frame, the ``terms`` it combined,
    ``query_s`` wall time of the step (``time.perf_counter``), and typed ``outputs`` for the log.

    The loop and the logger handle every ``PlanOutput`` kind generically, so a planner with new
    outputs needs no edit in ``sim``: it reports them as one of these kinds.
    """

    accel_mps2: np.ndarray
    terms: tuple[PolicyTerm, ...]
    query_s: float
    outputs: tuple[PlanOutput, ...] = ()

    def output(self, name: str) -> PlanOutput | None:
        """The output called ``name``, or None."""
        return next((o for o in self.outputs if o.name == name), None)


@runtime_checkable
class Planner(Protocol):
    """A reactive planner: ``reset`` once per episode, then ``step`` once per control tick.

    ``reset(scene, goal_m, geodesic)``: ``geodesic`` is an optional precomputed ``GeodesicField``
    to ``goal_m``; privileged planners compute ``scene.geodesic(goal_m)`` when it is None, the
    others never touch it.
    """

    name: str

    def reset(self, scene: Scene | None, goal_m: np.ndarray, geodesic: GeodesicField | None = None) -> None:
        ...

    def step(self, obs: Observation) -> PlanStep:
        ...
