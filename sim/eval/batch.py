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
  vectorised over the batch, with the goal direction from a batched source: in NumPy
  (``sim.eval.batch_numpy.NumpyPlan``, the default) or, with ``rmp="torch"``, as torch tensor ops on
  the device (``sim.eval.batch_torch.TorchPlan``: baseline and top-k networks; sums in torch's order,
  so close to but not bit-equal with the NumPy plan; with Warp rays and no noise the ranges stay on
  the device);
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

import functools
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
import torch

from planner.policies import GoalConfig
from planner.reactive import RmpPlanner
from sim.config import RunConfig
from sim.configtree import ConfigError, identity_dict
from sim.episodes import Episode
from sim.eval.batch_numpy import NumpyPlan, norm_rows
from sim.eval.batch_torch import RMP_BACKENDS, TorchPlan, finalize_torch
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
    ``later`` fields of the sensor, loop, point mass and goal policy away from their defaults."""
    parts = {"sensor": (cfg.sensor, SensorConfig()), "loop": (cfg.loop, EpisodeConfig()),
             "vehicle.params": (cfg.vehicle.params, PointMassConfig()),
             "planner.goal": (cfg.planner.goal or GoalConfig(), GoalConfig())}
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
        self.planning = TorchPlan(planner, self.dirs, len(episodes), cfg.sensor.max_range_m, device,
                                  net_dtype=net_dtype) if rmp == "torch" else \
            NumpyPlan(cfg, planner, episodes, self.dirs, net_dtype, device)
        self.rays_on_device = rmp == "torch" and cfg.sensor.noise_std == 0 \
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
            raw = torch.empty((len(lanes), len(self.dirs)), device=self.planning.device)
            for gi, group in enumerate(self.groups):
                m = np.flatnonzero(self.group_of[lanes] == gi)
                if len(m):
                    raw[m] = group.rays.read_batch_torch(self.x[lanes[m]])  # copied out of Warp's buffer
            return finalize_torch(raw, self.cfg.sensor)
        raw = np.empty((len(lanes), len(self.dirs)))
        for gi, group in enumerate(self.groups):
            m = self.group_of[lanes] == gi
            if m.any():
                raw[m] = group.rays.read_batch(self.x[lanes[m]])
        return finalize(raw, self.cfg.sensor, RowStreams([self.rngs[i] for i in lanes]))[0]

    def plan(self, lanes: np.ndarray, dist) -> np.ndarray:
        """Commanded accelerations (k, 3) m/s², world frame: ``RmpPlanner.step`` over the lanes, by the
        NumPy or the torch plan; each lane's scalar outputs recorded."""
        x, v = self.x[lanes], self.v[lanes]
        if not (np.isfinite(x).all() and np.isfinite(v).all()):
            raise ValueError("Observation: the batch's position or velocity is not finite")
        accel, series = self.planning(lanes, x, v, dist, self.goal[lanes], self.t[lanes])
        self.record(lanes, series)
        return accel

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
        success = ~collided & (norm_rows(self.x[lanes] - self.goal[lanes]) < self.cfg.loop.goal_tolerance_m)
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
