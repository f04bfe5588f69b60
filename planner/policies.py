"""Leaf policies: raycasting obstacle avoidance, goal attraction, and the goal direction sources.

Obstacle policy: one RMP per ray that hits within ``r``, as ethz-asl/reactive_avoidance
``raycasting_CUDA.cu`` (Pantic et al. ICRA 2023) and rmp_dl ``rays_avoidance_policy.py``.
Goal policy: ``f = α·s(x_g − x) − β·ẋ``, ``A = I`` (rmp_dl ``SimpleTarget``). Guided goal
policies (expert, learned) replace ``x_g − x`` by ``‖x_g − x‖·ŷ`` for a direction ``ŷ`` from a
pluggable ``DirectionSource`` (rmp_dl ``expert.py``/``learned_ray_policy.py``).
All vectors are world frame; distances m, velocities m/s, accelerations m/s².
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from planner.base import Observation
from planner.rmp import soft_norm_h

if TYPE_CHECKING:
    from scenes.fields import GeodesicField
    from scenes.scene import Scene

IDENTITY3 = np.eye(3)
IDENTITY3.flags.writeable = False


@dataclass(frozen=True)
class ObstacleConfig:
    """Raycasting obstacle policy gains; defaults = rmp_dl ``general_config.yml``
    ``raycasting_avoidance`` (the paper's baseline evaluation)."""

    eta_rep: float = 88.0     # repulsion gain η_rep (m/s²)
    eta_damp: float = 140.0   # damping gain η_damp (1/m): multiplies a squared speed
    nu_rep_m: float = 1.2     # repulsion length scale ν_rep
    nu_damp_m: float = 1.2    # damping length scale ν_damp
    eps_damp: float = 0.1     # ε_damp, keeps α_damp finite at contact
    c_soft: float = 0.2       # soft-norm constant c_softmax_obstacle (m/s²)
    radius_m: float = 2.4     # r: rays hitting at d ≥ r are ignored; w(r) = 0


DEFAULT_OBSTACLE = ObstacleConfig()
# rmp_dl ``raycasting_avoidance_geodesic``: the avoidance used alongside the expert.
EXPERT_OBSTACLE = ObstacleConfig(eta_rep=68.0, eta_damp=160.0, nu_rep_m=1.0, nu_damp_m=1.4)


@dataclass(frozen=True)
class GoalConfig:
    """Goal attractor; defaults = rmp_dl ``policies.target`` / ``policies.learned``."""

    alpha: float = 10.0            # attraction gain α (m/s²)
    beta: float = 15.0             # velocity damping β (1/s)
    c_soft: float = 0.2            # soft-norm constant c_softmax (m)
    direct_radius_m: float = 0.4   # within this of the goal, guided policies use x_g − x (rmp_dl)


DEFAULT_GOAL = GoalConfig()


# ---------------------------------------------------------------- obstacle policy (per ray)

def alpha_rep(d_m: np.ndarray, cfg: ObstacleConfig) -> np.ndarray:
    """Repulsion magnitude ``η_rep·exp(−d/ν_rep)`` (m/s²) at hit distances d (K,)."""
    return cfg.eta_rep * np.exp(d_m * (-1.0 / cfg.nu_rep_m))


def alpha_damp(d_m: np.ndarray, cfg: ObstacleConfig) -> np.ndarray:
    """Damping gain ``η_damp / (d/ν_damp + ε)`` (1/m) at hit distances d (K,)."""
    return cfg.eta_damp / (d_m * (1.0 / cfg.nu_damp_m) + cfg.eps_damp)


def ray_weight(d_m: np.ndarray, radius_m: float) -> np.ndarray:
    """Metric weight ``w(d) = d²/r² − 2d/r + 1 = (1 − d/r)²`` for d ≤ r, 0 beyond; d (K,)."""
    x = 1.0 - np.minimum(d_m, radius_m) / radius_m  # r/r == 1 exactly: w(d ≥ r) == 0
    return x * x


def ray_force_gain(d_m: np.ndarray, closing_mps: np.ndarray, cfg: ObstacleConfig) -> np.ndarray:
    """``k = α_rep(d) + α_damp(d)·max(0, −vᵀd̂)²`` (K,): per-ray ``f = f_rep + f_damp = k·d̂``.

    ``closing_mps`` (K,) is ``−vᵀd̂ = vᵀr`` (speed towards the hit, r the unit ray direction).
    """
    closing = np.maximum(closing_mps, 0.0)
    return alpha_rep(d_m, cfg) + alpha_damp(d_m, cfg) * (closing * closing)


@dataclass(frozen=True, eq=False)
class RayTerms:
    """Per-ray introspection of the K active rays: ``index`` (K,) into the input rays, ``f`` (K, 3),
    ``A`` (K, 3, 3) (already divided by N), ``w`` (K,)."""

    index: np.ndarray
    f: np.ndarray
    A: np.ndarray
    w: np.ndarray


@dataclass(frozen=True, eq=False)
class ObstacleRmp:
    """Summed ray policies in natural form: ``Af`` = Σ A_i f_i (3,), ``A`` = Σ A_i (3, 3)."""

    Af: np.ndarray
    A: np.ndarray
    n_active: int
    per_ray: RayTerms | None = None


def check_rays(ray_dirs: np.ndarray, ray_distance_m: np.ndarray) -> None:
    """Raise ``ValueError`` (one line) on NaN/inf directions or NaN/negative distances."""
    dmin = ray_distance_m.min() if ray_distance_m.size else 0.0
    if dmin >= 0.0 and np.isfinite(ray_dirs.sum()):  # NaN propagates through min and sum
        return
    n_nan = int(np.isnan(ray_distance_m).sum())
    n_neg = int((ray_distance_m < 0).sum())
    n_dir = int((~np.isfinite(ray_dirs)).any(axis=-1).sum())
    raise ValueError(f"bad ray observation: {n_nan} NaN distances, {n_neg} negative distances, "
                     f"{n_dir} non-finite directions out of {len(ray_distance_m)} rays")


def raycast_obstacle_policy(ray_dirs: np.ndarray, ray_distance_m: np.ndarray, velocity_mps: np.ndarray,
                            cfg: ObstacleConfig = DEFAULT_OBSTACLE, max_range_m: float = np.inf,
                            per_ray: bool = False) -> ObstacleRmp:
    """Sum of the per-ray obstacle RMPs (natural form), vectorised over rays.

    ray_dirs (N, 3) unit world-frame directions r_i; ray_distance_m (N,) hit distances (inf = no
    hit); velocity_mps (3,). Ray i is active iff d_i < min(r, max_range_m). With d̂ = −r_i,
    ``f_i = k_i·d̂`` (``ray_force_gain``), ``s_i = s(f_i)``, ``A_i = w(d_i)·s_i s_iᵀ / N``.
    As |r_i| = 1, |f_i| = k_i and ``A_i = c_i r_i r_iᵀ`` with ``c_i = w_i (k_i/h(k_i))² / N``.
    Inactive rays get w = 0 exactly, so they drop out of the sums without a gather/compaction.
    """
    check_rays(ray_dirs, ray_distance_m)
    n = len(ray_distance_m)
    cutoff = min(cfg.radius_m, max_range_m)
    w = ray_weight(ray_distance_m, cfg.radius_m)  # 0 for d ≥ r; d = inf gives k = 0 below, no NaN
    if cutoff < cfg.radius_m:  # readings at/after the sensor range are misses
        w[ray_distance_m >= cutoff] = 0.0
    rt = np.ascontiguousarray(ray_dirs.T)  # (3, N): contiguous rows make the products below ~2× faster
    k = ray_force_gain(ray_distance_m, velocity_mps @ rt, cfg)
    g = k / soft_norm_h(k, cfg.c_soft)  # |s(f_i)|
    c = w * (g * g) * (1.0 / max(n, 1))
    A = (rt * c) @ rt.T
    Af = rt @ (c * -k)  # A_i f_i = c_i r_i (r_iᵀ (−k_i r_i)) = −c_i k_i r_i
    active = np.flatnonzero(w > 0.0) if per_ray else None
    terms = None if active is None else _ray_terms(active, ray_dirs[active], k[active], c[active], w[active])
    return ObstacleRmp(Af, A, int(np.count_nonzero(w)), terms)


def _ray_terms(index: np.ndarray, r: np.ndarray, k: np.ndarray, c: np.ndarray, w: np.ndarray) -> RayTerms:
    """Per-ray f_i = −k_i r_i (K, 3) and A_i = c_i r_i r_iᵀ (K, 3, 3) of the active rays."""
    return RayTerms(index, -k[:, None] * r, c[:, None, None] * (r[:, :, None] * r[:, None, :]), w)


def obstacle_policy_of(obs: Observation, cfg: ObstacleConfig = DEFAULT_OBSTACLE,
                       per_ray: bool = False) -> ObstacleRmp:
    """``raycast_obstacle_policy`` on an ``Observation``."""
    return raycast_obstacle_policy(obs.ray_dirs, obs.ray_distance_m, obs.velocity_mps, cfg,
                                   obs.max_range_m, per_ray)


# ---------------------------------------------------------------- goal policy

def goal_target_vector(position_m: np.ndarray, goal_m: np.ndarray, direction: np.ndarray | None,
                       cfg: GoalConfig = DEFAULT_GOAL) -> np.ndarray:
    """The vector the goal policy soft-normalises (3,): ``‖x_g − x‖·ŷ``, or ``x_g − x`` when
    ``direction`` is None or within ``cfg.direct_radius_m`` of the goal (rmp_dl ``expert.py``).

    ``direction`` (3,) is renormalised here; a zero direction (undefined, e.g. an unreachable
    cell of the geodesic field) gives a zero vector, i.e. pure damping.
    """
    rel = goal_m - position_m
    dist = math.sqrt(rel @ rel)
    if direction is None or dist < cfg.direct_radius_m:
        return rel
    n = math.sqrt(direction @ direction)
    return direction * (dist / n) if n > 1e-9 else np.zeros(3)


def goal_policy(position_m: np.ndarray, velocity_mps: np.ndarray, goal_m: np.ndarray,
                cfg: GoalConfig = DEFAULT_GOAL, direction: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Goal RMP ``(f = α·s(target) − β·ẋ (3,), A = I (3, 3))``; target from ``goal_target_vector``."""
    target = goal_target_vector(position_m, goal_m, direction, cfg)
    z = math.sqrt(target @ target)
    return target * (cfg.alpha / soft_norm_h(z, cfg.c_soft)) - cfg.beta * velocity_mps, IDENTITY3


# ---------------------------------------------------------------- direction sources

class DirectionSource(Protocol):
    """Supplies the goal direction ŷ of a guided goal policy (expert: geodesic; learned: network).

    ``needs_geodesic``: the planner passes a ``GeodesicField`` to ``reset`` (computing it if
    needed) only when True. ``direction`` returns ŷ (3,) (unit, or zero when undefined) and extras
    for logging (``PlanStep.extras``). It is called every step, also near the goal, so stateful
    sources (RNN) keep their state in sync.
    """

    needs_geodesic: bool

    def reset(self, scene: Scene | None, goal_m: np.ndarray, geodesic: GeodesicField | None) -> None:
        ...

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        ...


class StraightLineDirection:
    """ŷ = (x_g − x)/‖x_g − x‖: the plain goal policy of the baseline."""

    needs_geodesic = False

    def reset(self, scene, goal_m, geodesic) -> None:
        pass

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        rel = goal_m - obs.position_m
        n = float(np.sqrt(rel @ rel))
        return (rel / n if n > 1e-12 else np.zeros(3)), {}


class GeodesicDirection:
    """ŷ = geodesic field direction at x (privileged: expert only); extras ``geodesic_direction``."""

    needs_geodesic = True

    def __init__(self) -> None:
        self._field: GeodesicField | None = None

    def reset(self, scene, goal_m, geodesic) -> None:
        if geodesic is None:
            raise ValueError("GeodesicDirection.reset needs a geodesic field")
        self._field = geodesic

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        if self._field is None:
            raise RuntimeError("GeodesicDirection: call reset() before direction()")
        y = self._field.direction_at(obs.position_m[None])[0]
        return y, {"geodesic_direction": y}
