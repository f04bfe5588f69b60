"""Leaf policies: raycasting obstacle avoidance, goal attraction, and the goal direction sources.

Obstacle policy: one RMP per ray that hits within ``r``, as ethz-asl/reactive_avoidance
``raycasting_CUDA.cu`` (Pantic et al. ICRA 2023) and rmp_dl ``rays_avoidance_policy.py``.
Goal policy: ``f = α·s(x_g − x) − β·ẋ``, ``A = I`` (rmp_dl ``SimpleTarget``). Guided goal
policies (expert, learned) replace ``x_g − x`` by ``‖x_g − x‖·ŷ`` for a direction ``ŷ`` from a
pluggable ``DirectionSource`` (rmp_dl ``expert.py``/``learned_ray_policy.py``).
All vectors are world frame; distances m, velocities m/s, accelerations m/s².
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, Protocol

import numpy as np
from numba import njit

from planner.base import Observation, PlanOutput, VectorOutput, later_field
from planner.rmp import soft_norm_h
from planner.sweep import swept_sphere_ranges

if TYPE_CHECKING:
    from scenes.fields import GeodesicField
    from scenes.scene import Scene

IDENTITY3 = np.eye(3)
IDENTITY3.flags.writeable = False


def check_finite_fields(cfg, positive: tuple[str, ...] = ()) -> None:
    """Every float field of ``cfg`` finite and >= 0, those in ``positive`` > 0; else ``ValueError``."""
    for f in fields(cfg):
        v = getattr(cfg, f.name)
        if not isinstance(v, float | int):
            continue
        if not (np.isfinite(v) and v >= 0 and (v > 0 or f.name not in positive)):
            raise ValueError(f"{type(cfg).__name__}.{f.name} must be finite and "
                             f"{'> 0' if f.name in positive else '>= 0'}, got {v}")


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

    def __post_init__(self) -> None:
        check_finite_fields(self, positive=("nu_rep_m", "nu_damp_m", "eps_damp", "c_soft", "radius_m"))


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
    # the fidelity study's turn-rate lever (issue 14, twenty-fourth session; not rmp_dl's): a guided
    # direction ŷ turns toward its source's at most this fast (rad/s; 0 = at once, every recorded hash
    # stands). A network switching modes flips ŷ in one step, so f jumps by up to 2α: a point mass
    # follows, a quadrotor's attitude loop lags and the body leaves its reference (``turn_toward``).
    turn_rate_max_radps: float = later_field(0.0)

    def __post_init__(self) -> None:
        check_finite_fields(self, positive=("c_soft",))


DEFAULT_GOAL = GoalConfig()


# ---------------------------------------------------------------- obstacle policy (per ray)
# Per active ray i (d_i < r), with r_i its unit direction and d̂ = −r_i:
#   w_i = (1 − d_i/r)²                                  metric weight, 0 at d = r
#   k_i = η_rep·exp(−d_i/ν_rep) + η_damp/(d_i/ν_damp + ε)·max(0, vᵀr_i)²   |f_i|, f_i = k_i·d̂ (m/s²)
#   c_i = w_i·(k_i/h(k_i))² / N, h = ``soft_norm_h``    A_i = c_i r_i r_iᵀ,  A_i f_i = −c_i k_i r_i
# Three compiled passes; the two exponentials and the log between them stay NumPy (SIMD), which
# at ~740 active rays is ~2x faster than one compiled loop of scalar exp/log1p.

@njit(cache=True)
def _gather_rays(ray_dirs, ray_distance_m, damp_distance_m, velocity_mps, cutoff_m, radius_m, nu_rep_m,
                 eta_damp, nu_damp_m, eps_damp):  # pragma: no cover - compiled
    """Pass 1 over N rays: index (K,) of those with d < cutoff; per active ray the repulsion exponent
    −d/ν_rep, the damping term η_damp/(d'/ν_damp + ε)·max(0, vᵀr)² (d' = ``damp_distance_m``, d
    itself but for the near-field body's brakes) and w(d), all (K,); and whether every distance is
    ≥ 0 (NaN fails) and every direction finite."""
    n = len(ray_distance_m)
    index, exponent, damp, w = np.empty(n, np.int64), np.empty(n), np.empty(n), np.empty(n)
    k, ok, dir_sum = 0, True, 0.0
    for i in range(n):
        d, r0, r1, r2 = ray_distance_m[i], ray_dirs[i, 0], ray_dirs[i, 1], ray_dirs[i, 2]
        dir_sum += r0 + r1 + r2  # NaN/inf propagate into the sum
        ok = ok and d >= 0.0
        if d < cutoff_m:
            closing = max(velocity_mps[0] * r0 + velocity_mps[1] * r1 + velocity_mps[2] * r2, 0.0)
            x = 1.0 - d / radius_m
            index[k], exponent[k], w[k] = i, d * (-1.0 / nu_rep_m), x * x
            dd = damp_distance_m[i]
            ok = ok and dd >= 0.0
            damp[k] = eta_damp / (dd * (1.0 / nu_damp_m) + eps_damp) * (closing * closing)
            k += 1
    return index[:k], exponent[:k], damp[:k], w[:k], ok and np.isfinite(dir_sum)


@njit(cache=True)
def _ray_gain(exp_rep, damp, eta_rep, c_soft):  # pragma: no cover - compiled
    """Pass 2: k = η_rep·exp(−d/ν_rep) + damping (K,) and the soft-norm exponent −2ck (K,)."""
    k = eta_rep * exp_rep + damp
    return k, (-2.0 * c_soft) * k


@njit(cache=True)
def _sum_rays(ray_dirs, index, k, log_term, w, c_soft, n):  # pragma: no cover - compiled
    """Pass 3: c_i = w_i (k_i/h_i)² / N with h_i = k_i + c·log1p(exp(−2ck_i)) (``log_term``) and
    the sums (Σ A_i f_i (3,), Σ A_i (3, 3), c (K,))."""
    Af, A, c = np.zeros(3), np.zeros((3, 3)), np.empty(len(index))
    for j in range(len(index)):
        g = k[j] / (k[j] + c_soft * log_term[j])
        c[j] = w[j] * (g * g) / max(n, 1)
        r = (ray_dirs[index[j], 0], ray_dirs[index[j], 1], ray_dirs[index[j], 2])
        for a in range(3):
            Af[a] -= c[j] * k[j] * r[a]
            for b in range(a, 3):
                A[a, b] += c[j] * r[a] * r[b]
    for a in range(3):
        for b in range(a):
            A[a, b] = A[b, a]
    return Af, A, c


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
                            per_ray: bool = False, damp_distance_m: np.ndarray | None = None) -> ObstacleRmp:
    """Sum of the per-ray obstacle RMPs (natural form) over the active rays.

    ray_dirs (N, 3) unit world-frame directions r_i; ray_distance_m (N,) hit distances (inf = no
    hit); velocity_mps (3,). Ray i is active iff d_i < min(r, max_range_m). With d̂ = −r_i,
    ``f_i = k_i·d̂`` (gain k_i above), ``s_i = s(f_i)``, ``A_i = w(d_i)·s_i s_iᵀ / N``.
    As |r_i| = 1, |f_i| = k_i and ``A_i = c_i r_i r_iᵀ`` with ``c_i = w_i (k_i/h(k_i))² / N``.
    Inactive rays never enter the sums. ``damp_distance_m`` (N,), if given, is the range the damping
    term reads in place of d_i (the near-field body's brakes, ``planner.sweep.BodyConfig``); the
    activity, repulsion and weight keep d_i. Raises ``ValueError`` (``check_rays``) on NaN input.
    """
    dirs = np.ascontiguousarray(ray_dirs, dtype=np.float64)
    dist = np.ascontiguousarray(ray_distance_m, dtype=np.float64)
    dd = dist if damp_distance_m is None else np.ascontiguousarray(damp_distance_m, dtype=np.float64)
    v = np.ascontiguousarray(velocity_mps, dtype=np.float64)
    index, exp_rep, damp, w, ok = _gather_rays(dirs, dist, dd, v, min(cfg.radius_m, max_range_m),
                                               cfg.radius_m, cfg.nu_rep_m, cfg.eta_damp, cfg.nu_damp_m,
                                               cfg.eps_damp)
    if not ok:
        check_rays(dirs, dist)
        check_rays(dirs, dd)
    np.exp(exp_rep, out=exp_rep)
    k, soft = _ray_gain(exp_rep, damp, cfg.eta_rep, cfg.c_soft)
    np.log1p(np.exp(soft, out=soft), out=soft)
    Af, A, c = _sum_rays(dirs, index, k, soft, w, cfg.c_soft, len(dist))
    terms = _ray_terms(index, dirs[index], k, c, w) if per_ray else None
    return ObstacleRmp(Af, A, len(index), terms)


def _ray_terms(index: np.ndarray, r: np.ndarray, k: np.ndarray, c: np.ndarray, w: np.ndarray) -> RayTerms:
    """Per-ray f_i = −k_i r_i (K, 3) and A_i = c_i r_i r_iᵀ (K, 3, 3) of the active rays."""
    return RayTerms(index, -k[:, None] * r, c[:, None, None] * (r[:, :, None] * r[:, None, :]), w)


def obstacle_policy_of(obs: Observation, cfg: ObstacleConfig = DEFAULT_OBSTACLE,
                       per_ray: bool = False, body_radius_m: float = 0.0) -> ObstacleRmp:
    """``raycast_obstacle_policy`` on an ``Observation``; with ``body_radius_m`` > 0 on the ranges
    a sphere of that radius can travel (``planner.sweep.swept_sphere_ranges``, which keeps a NaN or
    negative reading where it was, so the policy's own check rejects it)."""
    dist = obs.ray_distance_m
    if body_radius_m > 0:
        dist = swept_sphere_ranges(obs.ray_dirs, dist, body_radius_m, obs.max_range_m,
                                   min(cfg.radius_m, obs.max_range_m))
    return raycast_obstacle_policy(obs.ray_dirs, dist, obs.velocity_mps, cfg, obs.max_range_m, per_ray)


# ---------------------------------------------------------------- goal policy

@njit(cache=True)
def _goal_target(position_m, goal_m, direction, guided, direct_radius_m):  # pragma: no cover - compiled
    rel = goal_m - position_m
    dist = np.sqrt(np.sum(rel * rel))
    if not guided or dist < direct_radius_m:
        return rel
    n = np.sqrt(np.sum(direction * direction))
    return direction * (dist / n) if n > 1e-9 else np.zeros(3)


@njit(cache=True)
def _goal_accel(position_m, velocity_mps, goal_m, direction, guided, alpha, beta, c_soft,
                direct_radius_m):  # pragma: no cover - compiled
    target = _goal_target(position_m, goal_m, direction, guided, direct_radius_m)
    z = np.sqrt(np.sum(target * target))
    return target * (alpha / soft_norm_h(z, c_soft)) - beta * velocity_mps


def _vec3(v: np.ndarray | None) -> np.ndarray:
    return np.zeros(3) if v is None else np.ascontiguousarray(v, dtype=np.float64)


def goal_target_vector(position_m: np.ndarray, goal_m: np.ndarray, direction: np.ndarray | None,
                       cfg: GoalConfig = DEFAULT_GOAL) -> np.ndarray:
    """The vector the goal policy soft-normalises (3,): ``‖x_g − x‖·ŷ``, or ``x_g − x`` when
    ``direction`` is None or within ``cfg.direct_radius_m`` of the goal (rmp_dl ``expert.py``).

    ``direction`` (3,) is renormalised here; a zero direction (undefined, e.g. an unreachable
    cell of the geodesic field) gives a zero vector, i.e. pure damping.
    """
    return _goal_target(_vec3(position_m), _vec3(goal_m), _vec3(direction), direction is not None,
                        cfg.direct_radius_m)


def goal_policy(position_m: np.ndarray, velocity_mps: np.ndarray, goal_m: np.ndarray,
                cfg: GoalConfig = DEFAULT_GOAL, direction: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
    """Goal RMP ``(f = α·s(target) − β·ẋ (3,), A = I (3, 3))``; target from ``goal_target_vector``,
    s the soft normalisation with ``soft_norm_h``. One compiled call per control tick."""
    f = _goal_accel(_vec3(position_m), _vec3(velocity_mps), _vec3(goal_m), _vec3(direction),
                    direction is not None, cfg.alpha, cfg.beta, cfg.c_soft, cfg.direct_radius_m)
    return f, IDENTITY3


def turn_toward(previous: np.ndarray, direction: np.ndarray, max_angle_rad: float) -> np.ndarray:
    """The unit vector (3,) ``previous`` (unit, 3,) turned toward ``direction`` (3,) by at most
    ``max_angle_rad``, in the plane the two span: ``direction`` normalised when it lies within the
    angle. A zero ``direction`` (undefined: pure damping) passes through unchanged; an exactly
    opposite one turns about the horizontal axis normal to ``previous`` (about x for a vertical one).
    """
    n = float(np.linalg.norm(direction))
    if n < 1e-9:
        return np.asarray(direction, float)
    u = np.asarray(direction, float) / n
    c = float(np.clip(previous @ u, -1.0, 1.0))
    if np.arccos(c) <= max_angle_rad:
        return u
    w = u - c * previous
    if float(np.linalg.norm(w)) < 1e-9:  # opposite: any normal turns it; pick a deterministic one
        w = np.cross(previous, [0.0, 0.0, 1.0])
        w = w if float(np.linalg.norm(w)) > 1e-9 else np.cross(previous, [1.0, 0.0, 0.0])
    w = w / np.linalg.norm(w)
    return np.cos(max_angle_rad) * previous + np.sin(max_angle_rad) * w


# ---------------------------------------------------------------- direction sources

class DirectionSource(Protocol):
    """Supplies the goal direction ŷ of a guided goal policy (expert: geodesic; learned: network).

    ``needs_geodesic``: the planner passes a ``GeodesicField`` to ``reset`` (computing it if
    needed) only when True. ``direction`` returns ŷ (3,) (unit, or zero when undefined) and typed
    outputs for the log (``PlanStep.outputs``, ``planner.base.PlanOutput``). It is called every
    step, also near the goal, so stateful sources (RNN) keep their state in sync.
    """

    needs_geodesic: bool

    def reset(self, scene: Scene | None, goal_m: np.ndarray, geodesic: GeodesicField | None) -> None:
        ...

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[PlanOutput, ...]]:
        ...

    def memory_bytes(self) -> int:
        """Bytes held beyond the current reading: network weights or the map (after ``reset``)."""
        ...


class StraightLineDirection:
    """ŷ = (x_g − x)/‖x_g − x‖: the plain goal policy of the baseline."""

    needs_geodesic = False

    def reset(self, scene, goal_m, geodesic) -> None:
        pass

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[PlanOutput, ...]]:
        rel = goal_m - obs.position_m
        # summed term by term, not by ``rel @ rel`` (BLAS may fuse or reorder it): the batch loop's
        # ``sim.eval.batch.straight_line_batch`` sums in this order and must match to the bit
        n = float(np.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2]))
        return (rel / n if n > 1e-12 else np.zeros(3)), ()

    def memory_bytes(self) -> int:
        return 0


class GeodesicDirection:
    """ŷ = geodesic field direction at x (privileged: expert only); output ``geodesic_direction``."""

    needs_geodesic = True

    def __init__(self) -> None:
        self._field: GeodesicField | None = None

    def reset(self, scene, goal_m, geodesic) -> None:
        if geodesic is None:
            raise ValueError("GeodesicDirection.reset needs a geodesic field")
        self._field = geodesic

    def direction(self, obs: Observation, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[PlanOutput, ...]]:
        if self._field is None:
            raise RuntimeError("GeodesicDirection: call reset() before direction()")
        y = self._field.direction_at(obs.position_m[None])[0]
        return y, (VectorOutput("geodesic_direction", y),)

    def memory_bytes(self) -> int:
        f = self._field
        return 0 if f is None else f.distance_m.nbytes + f.direction.nbytes
