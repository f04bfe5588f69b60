"""The lockstep loop's plan phase in NumPy (``sim.eval.batch``, ``--rmp numpy``, the default).

The raycast obstacle RMP, the goal RMP and the resolve ``(A_obs + I)⁺ (Af_obs + f_goal)`` vectorised
over the batch (``obstacle_batch``, ``goal_batch``, ``resolve_batch``), and the goal direction from a
batched source: the straight line (baseline), the network (``NetworkDirections``: one torch forward
of (B, n) rays, LSTM state per episode, each row decoded as ``LearnedDirection`` decodes), and for
every other source (geodesic and clearance experts, map-based, int8) one planner per episode,
asked episode by episode (``PerEpisodeDirections``). ``NumpyPlan`` strings them together, as
``sim.eval.batch_torch.TorchPlan`` does in torch.

Exactness: the kernels do the per-episode kernels' float64 arithmetic in the same order: the sums
over the rays accumulate in ray order (``np.cumsum``; a NumPy reduction would sum pairwise), and an
inactive ray adds a zero, which changes no sum (but the sign of a zero one, made +0 at the end), so
each row is ``planner.policies``' result to the bit (``tests/test_batch.py``).
"""

from __future__ import annotations

import copy
import functools

import numpy as np
import torch

from planner.base import Observation, ScalarOutput
from planner.decoding import ModeDecoder
from planner.networks import LearnedDirection
from planner.npnet import decode_topk_one
from planner.policies import GoalConfig, ObstacleConfig, StraightLineDirection, check_rays
from planner.reactive import RmpPlanner
from planner.rmp import soft_norm_h
from planner.sweep import network_ranges, policy_ranges, swept_sphere_ranges
from sim.config import RunConfig
from sim.episodes import Episode
from sim.eval.batch_torch import LaneNetwork

PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))   # upper triangle of a 3 x 3 metric


def obstacle_batch(dirs: np.ndarray, dist_m: np.ndarray, vel_mps: np.ndarray, cfg: ObstacleConfig,
                   max_range_m: float,
                   damp_dist_m: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The raycast obstacle RMPs of B readings in natural form: ``(Af (B, 3) m/s², A (B, 3, 3))``.

    ``dirs`` (N, 3) world-frame unit rays, ``dist_m`` (B, N) m, ``vel_mps`` (B, 3) world frame.
    ``planner.policies.raycast_obstacle_policy`` term by term, in its order (module docstring): an
    inactive ray's terms are zero, the sums run along the rays (``np.cumsum``), so every row equals
    that kernel's result; a NaN or negative distance raises its ``ValueError``. ``damp_dist_m``
    (B, N), if given, is the range the damping term reads (that kernel's ``damp_distance_m``).
    """
    for row in np.flatnonzero(~(dist_m >= 0).all(axis=1)):
        check_rays(dirs, dist_m[row])
    active = dist_m < min(cfg.radius_m, max_range_m)
    d, r = np.where(active, dist_m, 0.0), dirs.T                         # (B, N), (3, N)
    dd = d if damp_dist_m is None else np.where(active, damp_dist_m, 0.0)
    closing = vel_mps[:, 0:1] * r[0] + vel_mps[:, 1:2] * r[1]
    closing += vel_mps[:, 2:3] * r[2]
    np.maximum(closing, 0.0, out=closing)
    x = 1.0 - d / cfg.radius_m
    damp = cfg.eta_damp / (dd * (1.0 / cfg.nu_damp_m) + cfg.eps_damp) * (closing * closing)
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


def norm_rows(v: np.ndarray) -> np.ndarray:
    """|v| (B,) of v (B, 3), summed in the kernels' order."""
    return np.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])


def goal_batch(pos_m: np.ndarray, vel_mps: np.ndarray, goal_m: np.ndarray, direction: np.ndarray,
               cfg: GoalConfig) -> np.ndarray:
    """Guided goal RMPs ``f = α·s(target) − β·ẋ`` (B, 3) m/s² (``A = I``), ``planner.policies.goal_policy``
    row by row: target ``|x_g − x|·ŷ`` for ŷ = ``direction`` (B, 3), ``x_g − x`` within
    ``cfg.direct_radius_m`` of the goal, zero where ŷ is zero. All (B, 3) world frame."""
    rel = goal_m - pos_m
    dist, n = norm_rows(rel), norm_rows(direction)
    with np.errstate(divide="ignore", invalid="ignore"):
        guided = np.where((n > 1e-9)[:, None], direction * (dist / n)[:, None], 0.0)
    target = np.where((dist < cfg.direct_radius_m)[:, None], rel, guided)
    h = soft_norm_h(norm_rows(target), cfg.c_soft)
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
    n = norm_rows(rel)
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


class NumpyPlan:
    """``Lockstep.plan`` in NumPy: ``(lanes, x, v, dist, goal, time_s) -> (accel (k, 3), series)``.

    ``planner``'s gains, body and direction source (``batch_directions``) over the lanes; ``dirs``
    (N, 3) the sensor's world-frame rays; positions, velocities, goals (k, 3) world frame, ranges
    (k, N) m, ``time_s`` (k,) s. A body radius in the policies reads swept-sphere ranges
    (``planner.sweep``), with ``for_network`` in every term, as ``RmpPlanner.step``."""

    def __init__(self, cfg: RunConfig, planner: RmpPlanner, episodes: list[Episode], dirs: np.ndarray,
                 net_dtype: torch.dtype = torch.float32, device: str = "cpu"):
        self.p, self.dirs, self.max_range_m = planner, dirs, cfg.sensor.max_range_m
        self.directions = batch_directions(cfg, planner, episodes, dirs, net_dtype, device)

    def __call__(self, lanes, x, v, dist, goal, time_s) -> tuple[np.ndarray, dict]:
        p, rmax = self.p, self.max_range_m
        body, sensed = p.body_cfg, dist
        if body.for_network:  # the network reads the body's swept ranges (``RmpPlanner.step``)
            dist = np.stack([network_ranges(self.dirs, d, body, rmax) for d in dist])
        if body.obstacles_read_network_ranges:
            swept = dist
        else:  # the policies keep the body and its margin clear
            swept = swept_batch(self.dirs, sensed, body.obstacle_radius_m, p.obstacle_cfg, rmax)
        near, damp = policy_ranges(self.dirs, sensed, swept, v, body, min(p.obstacle_cfg.radius_m, rmax))
        Af, A = obstacle_batch(self.dirs, near, v, p.obstacle_cfg, rmax, damp)
        y, series = self.directions(lanes, x, v, dist, goal, time_s)
        f_goal = goal_batch(x, v, goal, y, p.goal_cfg)
        return resolve_batch(Af, A, f_goal, p.rmp_cfg.rtol, p.rmp_cfg.atol), series
