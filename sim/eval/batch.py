"""Lockstep batch closed loop: B episodes sense, plan and act together, one step at a time (issue 13 §1).

``run_batch(cfg, episodes)`` flies B episodes of one resolved ``RunConfig`` (the point mass and an
``RmpPlanner``; the episodes may lie in different worlds) and returns one ``sim.loop.EpisodeResult``
per episode, the one ``sim.loop.run_episode`` returns. Per step, over the episodes still running:

- sense: one reading per episode, grouped by scene: the episodes of one world share one
  ``RayBackend`` (``sim.sensing.backends``: ``read_batch(origins (B, 3)) -> raw ranges (B, N)``).
  ``cpu`` is the sensor's ``mj_multiRay`` over its octant cull, one origin after another (MuJoCo
  casts from one point per call); ``warp`` casts all B x N rays in one MuJoCo Warp launch over a
  BVH, on the CPU or a GPU (``--ray-backend warp --device gpu``). Each episode's noise comes from its own
  ``noise_rng`` stream, drawn as ``RaySensor.read`` draws it;
- plan: the raycast obstacle RMP, the goal RMP and the resolve ``(A_obs + I)⁺ (Af_obs + f_goal)``
  vectorised over the batch in NumPy (``obstacle_batch``, ``goal_batch``, ``resolve_batch``); the goal
  direction from a batched source: the straight line (baseline), the network (``NetworkDirections``:
  one torch forward of (B, n) rays, LSTM state per episode, each row decoded as ``LearnedDirection``
  decodes), and for every other source (geodesic and clearance experts, map-based, int8) one planner
  per episode, asked episode by episode (``PerEpisodeDirections``). With ``rmp="torch"`` the same
  formulas run as torch tensor ops on the device (``sim.eval.batch_torch.TorchPlan``: baseline and
  top-k networks; sums in torch's order, so close to but not bit-equal with the NumPy plan);
- act: the trapezoidal point mass, its segment (``mj_ray``) and ESDF collision checks.

Finished episodes are masked out. Outcomes are ``sim.loop``'s: collision, else success within
``goal_tolerance_m``, else a timeout after ``step_budget`` steps.

Exactness: the batched kernels do the per-episode kernels' float64 arithmetic in the same order:
the sums over the rays accumulate in ray order (``np.cumsum``; a NumPy reduction would sum
pairwise), and an inactive ray adds a zero, which changes no sum (but the sign of a zero one, made
+0 at the end). So on the CPU the baseline and the experts reproduce ``sim.loop`` to the bit
(``tests/test_batch.py``; the eigen-decomposition is LAPACK's on both sides). The network is the
exception: the shipped planners run batch-1 float32 NumPy (``planner.npnet``), this loop a batched
torch GEMM whose float32 roundings differ (~1e-7 m in the positions after a few hundred steps):
outcomes mostly agree, trajectories are not identical. With ``net_dtype=torch.float64`` the batched
forward matches a float64 batch-1 forward to ~1e-15. The quadrotor and planners other than
``RmpPlanner`` are not batched (``ConfigError``). On the CPU the NumPy kernels cost more per episode
than the compiled per-episode ones (``benchmarks/batch.py``); they are the form a GPU array backend
takes over.

Timing: an episode's ``query_s`` is the batch's planning time of a step over the episodes active in it
(amortised); ``wall_s`` of a row is the batch's wall time over its episodes. ``benchmarks/batch.py``
compares steps/s with the per-episode loop.
"""

from __future__ import annotations

import copy
import functools
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
import torch

from planner.base import Observation, ScalarOutput
from planner.decoding import ModeDecoder
from planner.networks import LearnedDirection
from planner.npnet import decode_topk_one
from planner.policies import GoalConfig, ObstacleConfig, StraightLineDirection, check_rays
from planner.reactive import RmpPlanner
from planner.rmp import soft_norm_h
from planner.sweep import network_ranges, swept_sphere_ranges
from sim.config import RunConfig
from sim.configtree import ConfigError, identity_dict
from sim.episodes import Episode
from sim.eval.batch_torch import RMP_BACKENDS, LaneNetwork, TorchPlan, finalize_torch
from sim.eval.flight import build_planner, episode_of, noise_rng
from sim.loop import EpisodeConfig, EpisodeResult, Outcome, step_budget
from sim.sensing.backends import TORCH_DEVICES, CpuRays, RayBackend, ray_backend
from sim.sensing.rays import RaySensor, SensorConfig, finalize
from sim.vehicles import PointMassConfig, make_vehicle
from sim.vehicles.base import Vehicle, segment_hits_scene, trapezoid_step


class RowStreams:
    """``standard_normal((B, N))`` from B generators, row b from ``rngs[b]``: ``finalize``'s noise of a
    batch drawn as each episode's ``RaySensor.read`` draws its own (N,)."""

    def __init__(self, rngs: list[np.random.Generator]):
        self.rngs = rngs

    def standard_normal(self, shape: tuple[int, int]) -> np.ndarray:
        return np.stack([rng.standard_normal(shape[1:]) for rng in self.rngs])


# ---------------------------------------------------------------- batched RMP math


PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))   # upper triangle of a 3 x 3 metric


def obstacle_batch(dirs: np.ndarray, dist_m: np.ndarray, vel_mps: np.ndarray, cfg: ObstacleConfig,
                   max_range_m: float) -> tuple[np.ndarray, np.ndarray]:
    """The raycast obstacle RMPs of B readings in natural form: ``(Af (B, 3) m/s², A (B, 3, 3))``.

    ``dirs`` (N, 3) world-frame unit rays, ``dist_m`` (B, N) m, ``vel_mps`` (B, 3) world frame.
    ``planner.policies.raycast_obstacle_policy`` term by term, in its order (module docstring): an
    inactive ray's terms are zero, the sums run along the rays (``np.cumsum``), so every row equals
    that kernel's result; a NaN or negative distance raises its ``ValueError``.
    """
    for row in np.flatnonzero(~(dist_m >= 0).all(axis=1)):
        check_rays(dirs, dist_m[row])
    active = dist_m < min(cfg.radius_m, max_range_m)
    d, r = np.where(active, dist_m, 0.0), dirs.T                         # (B, N), (3, N)
    closing = vel_mps[:, 0:1] * r[0] + vel_mps[:, 1:2] * r[1]
    closing += vel_mps[:, 2:3] * r[2]
    np.maximum(closing, 0.0, out=closing)
    x = 1.0 - d / cfg.radius_m
    damp = cfg.eta_damp / (d * (1.0 / cfg.nu_damp_m) + cfg.eps_damp) * (closing * closing)
    k = cfg.eta_rep * np.exp(d * (-1.0 / cfg.nu_rep_m)) + damp
    g = k / (k + cfg.c_soft * np.log1p(np.exp((-2.0 * cfg.c_soft) * k)))
    c = np.where(active, (x * x) * (g * g) / max(dist_m.shape[1], 1), 0.0)
    terms, ck = np.empty((9, *d.shape)), c * k                           # Af (3), A's upper (6)
    for a in range(3):
        np.multiply(ck, r[a], out=terms[a])
    np.negative(terms[:3], out=terms[:3])
    for i, (a, b) in enumerate(PAIRS, start=3):
        np.multiply(c, r[a], out=terms[i])
        terms[i] *= r[b]
    s = np.cumsum(terms, axis=-1, out=terms)[..., -1].T + 0.0           # (B, 9), in ray order
    return s[:, :3].copy(), s[:, [3, 4, 5, 4, 6, 7, 5, 7, 8]].reshape(-1, 3, 3)


def swept_batch(dirs: np.ndarray, dist_m: np.ndarray, radius_m: float, cfg: ObstacleConfig,
                max_range_m: float) -> np.ndarray:
    """The ranges (B, N) m the obstacle policies read: ``dist_m`` for the paper's point robot, each
    row's swept-sphere ranges (``planner.sweep``) for a body of ``radius_m`` > 0."""
    if radius_m <= 0:
        return dist_m  # a NaN or negative reading stays in its ray: ``obstacle_batch`` rejects it
    cutoff = min(cfg.radius_m, max_range_m)
    return np.stack([swept_sphere_ranges(dirs, d, radius_m, max_range_m, cutoff) for d in dist_m])


def _norm(v: np.ndarray) -> np.ndarray:
    """|v| (B,) of v (B, 3), summed in the kernels' order."""
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])


def goal_batch(pos_m: np.ndarray, vel_mps: np.ndarray, goal_m: np.ndarray, direction: np.ndarray,
               cfg: GoalConfig) -> np.ndarray:
    """Guided goal RMPs ``f = α·s(target) − β·ẋ`` (B, 3) m/s² (``A = I``), ``planner.policies.goal_policy``
    row by row: target ``|x_g − x|·ŷ`` for ŷ = ``direction`` (B, 3), ``x_g − x`` within
    ``cfg.direct_radius_m`` of the goal, zero where ŷ is zero. All (B, 3) world frame."""
    rel = goal_m - pos_m
    dist, n = _norm(rel), _norm(direction)
    with np.errstate(divide="ignore", invalid="ignore"):
        guided = np.where((n > 1e-9)[:, None], direction * (dist / n)[:, None], 0.0)
    target = np.where((dist < cfg.direct_radius_m)[:, None], rel, guided)
    h = soft_norm_h(_norm(target), cfg.c_soft)
    return target * (cfg.alpha / h)[:, None] - cfg.beta * vel_mps


def resolve_batch(Af: np.ndarray, A: np.ndarray, f_goal: np.ndarray, rtol: float, atol: float) -> np.ndarray:
    """``(A + I)⁺ (Af + f_goal)`` (B, 3) m/s² of B obstacle RMPs (Af (B, 3), A (B, 3, 3)) with goal RMPs
    (f_goal (B, 3), I): ``planner.rmp.resolve_with_identity``'s acceleration, row by row in its order."""
    lam, vec = np.linalg.eigh(A)
    b = Af + f_goal
    mu = lam + 1.0
    keep = np.abs(mu) > np.maximum(rtol * np.abs(mu).max(axis=1), atol)[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        coef = (vec[:, 0] * b[:, 0:1] + vec[:, 1] * b[:, 1:2] + vec[:, 2] * b[:, 2:3]) / mu   # (B, j)
    t = np.where(keep[:, None, :], vec * coef[:, None, :], -0.0)                            # (B, a, j)
    return (0.0 + t[..., 0]) + t[..., 1] + t[..., 2]


def straight_line_batch(pos_m: np.ndarray, goal_m: np.ndarray) -> np.ndarray:
    """``StraightLineDirection`` of B positions: unit (x_g − x) (B, 3), zero at the goal."""
    rel = goal_m - pos_m
    n = _norm(rel)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where((n > 1e-12)[:, None], rel / n[:, None], 0.0)


# ---------------------------------------------------------------- goal directions of a batch
# A direction source of the batch: (lanes (k,), pos (k, 3), vel (k, 3), rays (k, N), goal (k, 3),
# time (k,)) -> (ŷ (k, 3), {scalar output name: (k,), NaN where a lane reported none}); lanes index
# the batch's episodes; positions, velocities, goals world frame (m, m/s), rays m.


class StraightLineDirections:
    def __call__(self, lanes, pos, vel, dist, goal, time_s) -> tuple[np.ndarray, dict]:
        return straight_line_batch(pos, goal), {}


class NetworkDirections:
    """A ``LearnedDirection``'s network over the batch: one torch forward of (k, n) rays in ``dtype`` on
    ``device``, each episode's LSTM state (h, c) gathered and scattered by lane, and every row decoded
    as ``LearnedDirection`` decodes (``decode_topk_one``; mode selection: one ``ModeDecoder`` per
    episode). Outputs ``lstm_influence`` (RNN), ``mode_count`` and ``mode_switch`` (modes), ``mode_stall``
    (a stall config). An
    ensemble's (``LearnedDirection.members``) logits are the log of its networks' mean softmax, as
    ``planner.npnet.NumpyEnsemble``'s."""

    def __init__(self, source: LearnedDirection, lanes: int, dtype: torch.dtype = torch.float32,
                 device: str = "cpu"):
        self.net, self.k = LaneNetwork(source, lanes, dtype, device), source.top_k
        self.dirs = self.net.dirs
        self.stall_on = source.stall_cfg.window_steps > 0
        decoder = functools.partial(ModeDecoder, source.decode_cfg, self.dirs, source.trail_cfg,
                                    source.stall_cfg)
        self.modes = None if source.decode_cfg.mode == "topk" else [decoder() for _ in range(lanes)]

    def logits(self, lanes, rel_goal_m: np.ndarray, dist: np.ndarray):
        """Logits (k, n) NumPy; carries the lanes' LSTM state; the LSTM influence (k,) or None."""
        logits, infl = self.net(lanes, rel_goal_m, dist)
        return logits.cpu().numpy(), None if infl is None else infl.cpu().numpy().astype(np.float64)

    def __call__(self, lanes, pos, vel, dist, goal, time_s) -> tuple[np.ndarray, dict]:
        logits, infl = self.logits(lanes, goal - pos, dist)
        y, series = np.empty((len(lanes), 3)), {} if infl is None else {"lstm_influence": infl}
        count, switch, stall = np.empty(len(lanes)), np.empty(len(lanes)), np.empty(len(lanes))
        for j, lane in enumerate(lanes):
            y[j], probs = decode_topk_one(logits[j], self.dirs, self.k)
            if self.modes is not None:
                choice = self.modes[lane].decode(probs, pos[j])
                y[j], count[j], switch[j], stall[j] = choice.direction, choice.n_modes, choice.switched, \
                    choice.stalled
        if self.modes is not None:
            series |= {"mode_count": count, "mode_switch": switch}
            if self.stall_on:
                series["mode_stall"] = stall
        return y, series


class PerEpisodeDirections:
    """Any other ``DirectionSource`` (geodesic and clearance experts, map-based, int8 network): a copy
    of the planner per episode, reset as ``sim.loop`` resets it, asked for its direction episode by
    episode."""

    def __init__(self, cfg: RunConfig, planner: RmpPlanner, episodes: list[Episode], dirs: np.ndarray):
        self.dirs, self.max_range_m = dirs, cfg.sensor.max_range_m
        self.planners = [copy.deepcopy(planner) for _ in episodes]
        for planner, ep in zip(self.planners, episodes, strict=True):
            planner.reset(ep.scene, np.asarray(ep.goal_m, float), geodesic=ep.geodesic)

    def __call__(self, lanes, pos, vel, dist, goal, time_s) -> tuple[np.ndarray, dict]:
        y, series = np.empty((len(lanes), 3)), {}
        for j, lane in enumerate(lanes):
            obs = Observation(pos[j], vel[j], self.dirs, dist[j], self.max_range_m, time_s[j])
            y[j], outputs = self.planners[lane].direction_source.direction(obs, goal[j])
            for o in outputs:
                if isinstance(o, ScalarOutput):
                    series.setdefault(o.name, np.full(len(lanes), np.nan))[j] = o.value
        return y, series


def batch_directions(cfg: RunConfig, planner: RmpPlanner, episodes: list[Episode], dirs: np.ndarray,
                     net_dtype: torch.dtype = torch.float32, device: str = "cpu"):
    """The batched direction source of ``planner``'s ``DirectionSource`` (see the classes above)."""
    src = planner.direction_source
    if type(src) is StraightLineDirection:
        return StraightLineDirections()
    if isinstance(src, LearnedDirection) and src.engine in ("numpy", "torch"):
        src._check_range(cfg.sensor.max_range_m)  # the check its first step makes
        return NetworkDirections(src, len(episodes), net_dtype, device)
    return PerEpisodeDirections(cfg, planner, episodes, dirs)


# ---------------------------------------------------------------- the lockstep loop


@dataclass(frozen=True, eq=False)
class SceneGroup:
    """The episodes' shared parts in one scene: its rays and its point mass (model, data, ESDF, config)."""

    rays: RayBackend
    vehicle: Vehicle


def scene_groups(cfg: RunConfig, episodes: list[Episode],
                 rays=CpuRays) -> tuple[list[SceneGroup], np.ndarray]:
    """One ``SceneGroup`` per distinct scene (same cache entry, else the same object) and the group of
    each episode (B,); the vehicle and sensor are built as ``sim.eval.flight.fly`` builds them."""
    index, groups, of = {}, [], []
    for ep in episodes:
        key = ep.scene.cache_path or id(ep.scene)
        if key not in index:
            vehicle = make_vehicle(cfg.vehicle.dynamics, ep.scene, cfg.vehicle.params)
            sensor = RaySensor(vehicle.model, cfg.sensor, exclude_body=vehicle.body_id)
            index[key] = len(groups)
            groups.append(SceneGroup(rays(sensor), vehicle))
        of.append(index[key])
    return groups, np.asarray(of)


def check_supported(cfg: RunConfig, planner) -> None:
    """``ConfigError`` unless the batch loop can fly this run: the point mass, an ``RmpPlanner``."""
    if cfg.vehicle.dynamics != "pointmass":
        raise ConfigError(f"the batch backend flies the point mass only, not {cfg.vehicle.dynamics!r}; "
                          f"use --backend loop")
    if not isinstance(planner, RmpPlanner):
        raise ConfigError(f"the batch backend batches RmpPlanner planners, not {cfg.planner.name!r}")
    if later := fidelity_keys(cfg):
        raise ConfigError(f"the batch backend flies the paper's sensor and loop; {', '.join(later)} "
                          f"need --backend loop")


def fidelity_keys(cfg: RunConfig) -> list[str]:
    """The fidelity study's settings (issue 14) a run turns on, which only ``sim.loop`` flies: the
    ``later`` fields of the sensor, loop and point mass away from their defaults."""
    parts = {"sensor": (cfg.sensor, SensorConfig()), "loop": (cfg.loop, EpisodeConfig()),
             "vehicle.params": (cfg.vehicle.params, PointMassConfig())}
    keys = []
    for name, (have, default) in parts.items():
        mine, base = identity_dict(have), identity_dict(default)
        keys += [f"{name}.{k}" for k in mine.keys() - base.keys()]
    return sorted(keys)


class Lockstep:
    """B episodes of one ``RunConfig`` in lockstep; ``run()`` -> one ``EpisodeResult`` per episode.

    State is struct-of-arrays over the batch: position ``x``, velocity ``v``, previous command ``a``
    (B, 3) world frame, time ``t`` (B,) s; ``path`` (B, T + 1, 3), ``query`` and ``clear`` (B, T) per step.
    """

    def __init__(self, cfg: RunConfig, episodes: list[Episode], planner: RmpPlanner | None = None,
                 rays=CpuRays, net_dtype: torch.dtype = torch.float32, device: str = "cpu",
                 rmp: str = "numpy"):
        planner = planner or build_planner(cfg.planner)
        check_supported(cfg, planner)
        if rmp not in RMP_BACKENDS:
            raise ConfigError(f"unknown plan backend {rmp!r}; choose one of {', '.join(RMP_BACKENDS)}")
        self.cfg, self.episodes, self.planner = cfg, episodes, planner
        self.groups, self.group_of = scene_groups(cfg, episodes, rays)
        self.dirs, self.dt_s = self.groups[0].rays.dirs, self.groups[0].vehicle.dt_s
        self.goal = np.stack([_goal(ep.goal_m) for ep in episodes])
        self.x = np.stack([np.asarray(ep.start_m, float).reshape(3) for ep in episodes])
        self.v, self.a, self.t = np.zeros_like(self.x), np.zeros_like(self.x), np.zeros(len(episodes))
        self.budget = np.array([step_budget(cfg.loop, ep.scene, np.asarray(ep.start_m, float),
                                            np.asarray(ep.goal_m, float), ep.geodesic) for ep in episodes])
        self.rngs = [noise_rng(replace(cfg, episode=ep.index)) for ep in episodes]
        self.torch_plan = TorchPlan(planner, self.dirs, len(episodes), cfg.sensor.max_range_m, device,
                                    net_dtype=net_dtype) if rmp == "torch" else None
        self.directions = None if self.torch_plan else \
            batch_directions(cfg, planner, episodes, self.dirs, net_dtype, device)
        self.rays_on_device = self.torch_plan is not None and cfg.sensor.noise_std == 0 \
            and cfg.sensor.dropout_prob == 0 and all(hasattr(g.rays, "read_batch_torch") for g in self.groups)
        T = int(self.budget.max(initial=0))
        self.path, self.query = np.zeros((len(episodes), T + 1, 3)), np.zeros((len(episodes), T))
        self.path[:, 0], self.clear = self.x, np.full((len(episodes), T), np.nan)
        self.series: list[dict[str, list[float]]] = [{} for _ in episodes]
        self.active, self.steps = self.budget > 0, np.zeros(len(episodes), int)
        self.outcome = [Outcome.TIMEOUT] * len(episodes)

    def run(self) -> list[EpisodeResult]:
        for k in range(int(self.budget.max(initial=0))):
            lanes = np.flatnonzero(self.active)
            if not len(lanes):
                break
            dist = self.sense(lanes)
            t0 = time.perf_counter()
            accel = self.plan(lanes, dist)
            self.query[lanes, k] = (time.perf_counter() - t0) / len(lanes)
            self.settle(lanes, self.act(lanes, accel, k), k)
        return [self.result(i) for i in range(len(self.episodes))]

    def sense(self, lanes: np.ndarray):
        """Readings (k, N) m of the active ``lanes`` (k,), per scene group, each with its noise stream;
        a torch tensor on the plan's device where the rays are cast there (``rays_on_device``)."""
        if self.rays_on_device:
            raw = torch.empty((len(lanes), len(self.dirs)), device=self.torch_plan.device)
            for gi, group in enumerate(self.groups):
                m = np.flatnonzero(self.group_of[lanes] == gi)
                if len(m):
                    raw[m] = group.rays.read_batch_torch(self.x[lanes[m]]).to(raw.device)
            return finalize_torch(raw, self.cfg.sensor)
        raw = np.empty((len(lanes), len(self.dirs)))
        for gi, group in enumerate(self.groups):
            m = self.group_of[lanes] == gi
            if m.any():
                raw[m] = group.rays.read_batch(self.x[lanes[m]])
        return finalize(raw, self.cfg.sensor, RowStreams([self.rngs[i] for i in lanes]))[0]

    def plan(self, lanes: np.ndarray, dist: np.ndarray) -> np.ndarray:
        """Commanded accelerations (k, 3) m/s², world frame: ``RmpPlanner.step`` over the lanes."""
        x, v, goal, p = self.x[lanes], self.v[lanes], self.goal[lanes], self.planner
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise ValueError("Observation: the batch's position or velocity is not finite")
        if self.torch_plan is not None:
            accel, series = self.torch_plan(lanes, x, v, dist, goal)
            self.record(lanes, series)
            return accel
        rmax = self.cfg.sensor.max_range_m
        if p.body_cfg.for_network:  # every term reads the swept ranges (``RmpPlanner.step``)
            dist = np.stack([network_ranges(self.dirs, d, p.body_cfg, rmax) for d in dist])
            Af, A = obstacle_batch(self.dirs, dist, v, p.obstacle_cfg, rmax)
        else:
            swept = swept_batch(self.dirs, dist, p.body_cfg.radius_m, p.obstacle_cfg, rmax)
            Af, A = obstacle_batch(self.dirs, swept, v, p.obstacle_cfg, rmax)
        y, series = self.directions(lanes, x, v, dist, goal, self.t[lanes])
        self.record(lanes, series)
        f_goal = goal_batch(x, v, goal, y, p.goal_cfg)
        return resolve_batch(Af, A, f_goal, p.rmp_cfg.rtol, p.rmp_cfg.atol)

    def record(self, lanes: np.ndarray, series: dict[str, np.ndarray]) -> None:
        """Append each lane's scalar outputs of this step (``series``: name -> (k,), NaN = none)."""
        for name, values in series.items():
            for lane, value in zip(lanes, values, strict=True):
                if not np.isnan(value):  # NaN: the lane's source reported no such output this step
                    self.series[lane].setdefault(name, []).append(float(value))

    def act(self, lanes: np.ndarray, accel: np.ndarray, k: int) -> np.ndarray:
        """One trapezoidal period of the lanes' point masses (``PointMass.step``); collided (k,) bool."""
        if not np.isfinite(accel).all():
            raise ValueError(f"acceleration command must be 3 finite numbers (m/s^2), got {accel!r}")
        x0 = self.x[lanes]
        x1, v1 = trapezoid_step(x0, self.v[lanes], self.a[lanes], accel, self.dt_s)
        self.x[lanes], self.v[lanes], self.a[lanes] = x1, v1, accel
        self.t[lanes] += self.dt_s
        hit, clear = np.zeros(len(lanes), bool), np.empty(len(lanes))
        for gi, group in enumerate(self.groups):
            veh, m = group.vehicle, np.flatnonzero(self.group_of[lanes] == gi)
            if not len(m):
                continue
            r = veh.cfg.robot_radius_m
            clear[m] = veh.esdf(x1[m])
            hit[m] = [segment_hits_scene(veh.model, veh.data, x0[j], x1[j], r, -1, veh.cfg.n_ring_rays)
                      for j in m]
            hit[m] |= clear[m] < r
        self.path[lanes, k + 1], self.clear[lanes, k] = x1, clear
        return hit

    def settle(self, lanes: np.ndarray, collided: np.ndarray, k: int) -> None:
        """Outcomes after step ``k``: collision, else success, else timeout at the budget; masks them out."""
        self.steps[lanes] = k + 1
        success = ~collided & (_norm(self.x[lanes] - self.goal[lanes]) < self.cfg.loop.goal_tolerance_m)
        timeout = ~collided & ~success & (k + 1 >= self.budget[lanes])
        for lane, c, s in zip(lanes, collided, success, strict=True):
            if c or s:
                self.outcome[lane] = Outcome.COLLISION if c else Outcome.SUCCESS
        self.active[lanes[collided | success | timeout]] = False

    def result(self, i: int) -> EpisodeResult:
        n = int(self.steps[i])
        positions = self.path[i, : n + 1].copy()
        clear = self.clear[i, :n].tolist()
        return EpisodeResult(outcome=self.outcome[i], steps=n, sim_time_s=float(self.t[i]),
                             path_length_m=float(np.linalg.norm(np.diff(positions, axis=0), axis=1).sum()),
                             min_clearance_m=float(min(clear)) if clear else float("nan"),
                             positions_m=positions, query_s=self.query[i, :n].copy(),
                             series={name: np.asarray(v) for name, v in self.series[i].items()})


def _goal(goal_m) -> np.ndarray:
    goal = np.asarray(goal_m, dtype=np.float64)
    if goal.shape != (3,) or not np.isfinite(goal).all():
        raise ValueError(f"batch: goal_m must be a finite (3,) vector, got {goal_m!r}")
    return goal


def run_batch(cfg: RunConfig, episodes: list[Episode], planner: RmpPlanner | None = None, rays=CpuRays,
              net_dtype: torch.dtype = torch.float32, device: str = "cpu",
              rmp: str = "numpy") -> list[EpisodeResult]:
    """Fly ``episodes`` of the resolved ``cfg`` in lockstep (``Lockstep``); one result per episode.

    ``planner`` (default ``build_planner(cfg.planner)``) supplies the gains and the direction source;
    ``rays`` builds a ``RayBackend`` of a ``RaySensor``; ``net_dtype``/``device`` run the network;
    ``rmp`` plans in NumPy (exact) or torch on ``device`` (``sim.eval.batch_torch``)."""
    return Lockstep(cfg, episodes, planner, rays, net_dtype, device, rmp).run()


# ---------------------------------------------------------------- the evaluation backend


def batch_worker(jobs: list[tuple[RunConfig, int]], rays: str = "cpu", device: str = "cpu",
                 rmp: str = "numpy") -> list[dict]:
    """CSV rows of ``jobs`` ((cfg, episode index), one cfg), flown as one batch with ray backend ``rays``
    on ``device`` (``ray_backend``; the networks run there too, and the plan with ``rmp`` torch); on an
    expected error one
    ``{"error": ...}`` row, as ``sim.eval.runner``'s worker reports it."""
    from sim.eval.runner import EXPECTED_ERRORS, episode_row

    os.environ.setdefault("OMP_NUM_THREADS", "1")
    t0 = time.perf_counter()
    cfgs, episodes = [replace(cfg, episode=i) for cfg, i in jobs], []
    try:
        for c in cfgs:
            episodes.append(episode_of(c))
        results = run_batch(jobs[0][0], episodes, rays=ray_backend(rays, device),
                            device=TORCH_DEVICES[device], rmp=rmp)
    except EXPECTED_ERRORS as e:
        where = f"episode {cfgs[len(episodes)].episode}" if len(episodes) < len(cfgs) else \
            f"episodes {', '.join(str(c.episode) for c in cfgs)}"
        return [{"error": f"{where}: {str(e).strip().splitlines()[0]}"}]
    wall_s = (time.perf_counter() - t0) / len(jobs)
    return [episode_row(c, ep, r, wall_s) for c, ep, r in zip(cfgs, episodes, results, strict=True)]


def chunks(todo: list, size: int) -> list[list]:
    """``todo`` in consecutive chunks of at most ``size`` (>= 1)."""
    size = max(int(size), 1)
    return [todo[i:i + size] for i in range(0, len(todo), size)]


def batch_rows(todo: list[tuple[RunConfig, int]], jobs: int, batch_size: int = 8, rays: str = "cpu",
               device: str = "cpu", rmp: str = "numpy", **_) -> Iterator[dict]:
    """Rows of ``todo`` in batches of ``batch_size``, each batch's rows as it finishes; ``jobs`` > 1
    spreads the batches over that many processes (spawned), 1 flies them in this process; ``rays``,
    ``device`` and ``rmp`` as ``batch_worker``."""
    parts = chunks(todo, batch_size)
    work = functools.partial(batch_worker, rays=rays, device=device, rmp=rmp)
    ray_backend(rays, device)  # an unknown name fails here, once
    if jobs <= 1 or len(parts) <= 1:
        for part in parts:
            yield from work(part)
        return
    import multiprocessing as mp

    with mp.get_context("spawn").Pool(min(jobs, len(parts))) as pool:
        for rows in pool.imap_unordered(work, parts):
            yield from rows
