"""The dense dataset's worlds: the world list, generator seeds, goals and labelled positions.

A dataset world is a ``WorldJob`` (kind, n, seed): ``kind`` a paper kind (``sphere_box``,
``planes``) or a structured one (``scenes.generators.STRUCTURED_KINDS``), ``n`` its obstacle count
(clutter items or traps for the structured kinds), ``seed`` its index 0 .. S - 1.

Generator seeds are hashed from (kind, n, seed) into ``[EVAL_SEED_LIMIT, 2**31)``: an evaluation
world ``kind:n:S0`` flies generator seeds ``S0 + i`` (``sim.episodes``), small integers, so no
training world is an evaluation world of any kind. (A hash below the limit is rehashed with a salt;
of the paper worlds at 200 seeds that moves 5, among them ``sphere_box:190:10`` of the 32-seed
set, whose seed was 5981.)

Goals (rmp_dl ``PositionSampler``): uniform in the world's bounds less ``goal_margin_m``: the
paper's ``[-0.2, 10.2]^3`` cube, or the structured world's free interior (10 x 10 x 2.5-4 m, as
generated without a goal: its storey heights are drawn first, so the goal does not change them).
The world is then generated with the paper's 0.5 m keep-out around the goal; a structured goal the
generator cannot keep free (inside ``rooms2``'s intermediate slab) is a failed attempt.

Positions: uniform in the world bounds less one voxel (in a structured world: its free interior,
floor to ceiling), valid if free, reachable and with a defined geodesic direction.
"""

from __future__ import annotations

import hashlib
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from scenes.generators import PAPER_KINDS, STRUCTURED_KINDS

if TYPE_CHECKING:
    from training.dataset import DatasetConfig

KINDS = PAPER_KINDS                          # the paper's dense.yml kinds, the default
ALL_KINDS = PAPER_KINDS + STRUCTURED_KINDS
EVAL_SEED_LIMIT = 2**20                      # evaluation worlds fly seeds S0 + i below this


class WorldJob(NamedTuple):
    kind: str
    n: int
    seed: int

    @property
    def key(self) -> str:
        return f"{self.kind}:{self.n}:{self.seed}"

    @property
    def shard(self) -> str:
        return f"{self.kind}_{self.n:03d}_{self.seed:04d}.npz"


def hash_int(text: str) -> int:
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little")


def world_seed(job: WorldJob) -> int:
    """The generator seed of a dataset world, hashed from (kind, n, seed), >= ``EVAL_SEED_LIMIT``."""
    text, salt = f"dense/{job.key}", 0
    while (s := hash_int(text if salt == 0 else f"{text}/{salt}") % 2**31) < EVAL_SEED_LIMIT:
        salt += 1
    return s


def is_validation(job: WorldJob, val_fraction: float) -> bool:
    return is_validation_key(job.key, val_fraction)


def is_validation_key(key: str, val_fraction: float) -> bool:
    """Whether the world named ``key`` is held out: a hash of the key, uniform in [0, 1)."""
    return hash_int(f"split/{key}") / 2**64 < val_fraction


def rollout_worlds(kinds: tuple[str, ...], seed: int, count: int, offset: int) -> list[tuple[str, int]]:
    """Deterministic (world spec, rollout seed) pairs for closed-loop rollouts (DAgger, on-policy
    states), taking ``kinds`` in turn (a kind listed twice comes twice as often).

    Obstacle counts are drawn from the dense dataset's ranges (``DatasetConfig.<kind>_counts``).
    The paper kinds keep their seeds ``100_000 + offset + i``; a structured kind's generator seed is
    hashed (``world_seed``, >= ``EVAL_SEED_LIMIT``), so no rollout world is a development or test
    world of the transfer study.
    """
    from training.dataset import DatasetConfig

    rng, counts = np.random.default_rng([seed, offset]), DatasetConfig()
    out = []
    for i in range(count):
        kind = kinds[i % len(kinds)]
        n = int(rng.choice(np.asarray(counts.counts(kind))))
        world = (100_000 + offset + i if kind in PAPER_KINDS
                 else world_seed(WorldJob(kind, n, 1_000_000 + offset + i)))
        out.append((f"{kind}:{n}:{world}", seed * 1_000_003 + offset + i))
    return out


def world_jobs(cfg: DatasetConfig) -> list[WorldJob]:
    return [WorldJob(k, n, s) for k in cfg.kinds for n in cfg.counts(k) for s in range(cfg.seeds_of(k))]


class PreparedWorld(NamedTuple):
    """A world ready for labelling: its ESDF, the geodesic field to ``goal`` (3,) m, the reachable
    fraction and (once the world is kept) the clearance field."""

    world: object
    esdf: object
    geo: object
    goal: np.ndarray
    reachable: float
    clearance: object = None


def goal_bounds(job: WorldJob, cfg: DatasetConfig) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) (3,) m of the uniform goal draw: the world's bounds less ``cfg.goal_margin_m``."""
    from scenes.generators import DEFAULT_GENERATOR as gen
    from scenes.generators import generate

    if job.kind in PAPER_KINDS:
        lo, hi = np.full(3, gen.limits_min_m), np.full(3, gen.limits_max_m)
    else:
        w = generate(job.kind, job.n, world_seed(job))
        lo, hi = np.asarray(w.bounds_min_m, float), np.asarray(w.bounds_max_m, float)
    return lo + cfg.goal_margin_m, hi - cfg.goal_margin_m


def prepare_world(job: WorldJob, cfg: DatasetConfig, goal: np.ndarray) -> PreparedWorld:
    """Generate the world with a keep-out around ``goal`` (3,) m; ESDF and geodesic field.
    Raises ValueError if a structured generator cannot keep the goal free."""
    from scenes.fields import compute_esdf, compute_geodesic
    from scenes.generators import generate

    world = generate(job.kind, job.n, world_seed(job), goal_m=goal)
    esdf = compute_esdf(world, cfg.field)
    geo = compute_geodesic(esdf, goal, cfg.field)
    return PreparedWorld(world, esdf, geo, goal, _reachable(esdf, geo, cfg))


def _reachable(esdf, geo, cfg: DatasetConfig) -> float:
    """``scenes.fields.reachable_fraction``; a body-aware set (``body_radius_m`` > 0, rmp_dl's
    inflated worlds) counts free space as the body's centre sees it: the cells the inflated field
    does not block, so that the inflation's shell is not counted as unreachable free space."""
    from scenes.fields import geodesic_blocked, reachable_fraction

    if cfg.body_radius_m <= 0:
        return reachable_fraction(esdf, geo)
    free = ~geodesic_blocked(esdf, cfg.field)
    return float((geo.reachable & free).sum() / max(free.sum(), 1))


def with_clearance(p: PreparedWorld, cfg: DatasetConfig) -> PreparedWorld:
    """``p`` with its clearance field (``scenes.fields.compute_clearance``, ``cfg.clearance``)."""
    from scenes.fields import compute_clearance

    return p._replace(clearance=compute_clearance(p.esdf, p.goal, cfg.field, cfg.clearance))


def _label(field, goal: np.ndarray, pts: np.ndarray, near_goal_m: float) -> np.ndarray:
    """The field's direction (C, 3) at ``pts``; the unit goal vector within ``near_goal_m``."""
    to_goal = goal - pts
    dist = np.linalg.norm(to_goal, axis=1, keepdims=True)
    near = dist[:, 0] < near_goal_m
    return np.where(near[:, None], to_goal / np.maximum(dist, 1e-9), field.direction_at(pts))


def labelled_positions(p: PreparedWorld, cfg: DatasetConfig, rng: np.random.Generator):
    """Uniform candidates (C, 3), their validity (C,) and geodesic label directions (C, 3)."""
    lo = np.asarray(p.world.bounds_min_m) + p.esdf.grid.voxel_m
    hi = np.asarray(p.world.bounds_max_m) - p.esdf.grid.voxel_m
    pts = rng.uniform(lo, hi, (cfg.candidates_per_world, 3))
    label = _label(p.geo, p.goal, pts, cfg.near_goal_m)
    valid = ((p.esdf(pts) > cfg.inflation_m) & np.isfinite(p.geo.distance(pts))
             & (np.linalg.norm(label, axis=1) > 0.5))
    return pts, valid, label


def clearance_labels(p: PreparedWorld, pts: np.ndarray, geodesic: np.ndarray,
                     cfg: DatasetConfig) -> tuple[np.ndarray, int]:
    """Clearance label directions (K, 3) at valid ``pts`` (K, 3) (``p.clearance`` required), and how
    many fell back to the ``geodesic`` label (K, 3) where the clearance direction is undefined (its
    reachable set is the geodesic's, so only at a vanishing gradient)."""
    label = _label(p.clearance, p.goal, pts, cfg.near_goal_m)
    bad = np.linalg.norm(label, axis=1) <= 0.5
    return np.where(bad[:, None], geodesic, label), int(bad.sum())


def world_rays(model, positions_m: np.ndarray, cfg: DatasetConfig) -> np.ndarray:
    """Ray distances (K, n) in metres from the CPU ``RaySensor`` at each position (K, 3); with
    ``cfg.body_radius_m`` > 0 the ranges a sphere of that radius can travel (``planner.sweep``)."""
    from planner.sweep import swept_sphere_ranges
    from sim.sensing.rays import RaySensor, SensorConfig

    sensor = RaySensor(model, SensorConfig(n_rays=cfg.n_rays, max_range_m=cfg.max_range_m))
    return np.stack([swept_sphere_ranges(r.dirs, np.asarray(r.distance_m, np.float64), cfg.body_radius_m,
                                         cfg.max_range_m)
                     for r in map(sensor.read, positions_m)])
