"""The lockstep loop's plan phase as torch tensor ops on one device (issue 13 §1, ``--rmp torch``).

``sim.eval.batch`` plans in NumPy, summing over the rays in ray order so that on the CPU it
reproduces ``sim.loop`` to the bit; on one CPU thread that costs about 0.12 ms per episode-step,
which capped the closed loop on a GPU at about 6,000 steps/s (H100, B = 1,024, eighteenth session,
``results/benchmarks.md``). Here the same RMP formulas run over the whole batch as tensor ops:

- ``obstacle_torch``: the raycast obstacle RMPs of B readings, natural form (``obstacle_batch``);
- ``straight_line_torch`` and ``decode_topk_torch``: the baseline's direction and the network's
  top-k decoding (``planner.npnet.decode_topk_one``);
- ``goal_torch``: the guided goal RMP (``goal_batch``);
- ``resolve_torch``: ``(A + I)⁺ (Af + f_goal)`` through a batched symmetric eigen-decomposition
  (``resolve_batch``).

With MuJoCo Warp rays (``WarpRays.read_batch_torch``) and a noise-free sensor the ranges never leave
the device: ``finalize_torch`` turns the raw ranges into readings there and ``TorchPlan`` reads them
as tensors (``Lockstep.rays_on_device``).

``TorchPlan`` strings them together for an ``RmpPlanner`` with the straight-line source (baseline) or
a network decoded top-k (ffn, sffn, rnn; LSTM state per episode, as ``sim.eval.batch_numpy.NetworkDirections``
carries it).
Other sources, mode decoding, ensembles and a body radius in the policies are not ported
(``ConfigError``; use the NumPy plan).

Exactness: the formulas are the NumPy kernels' term by term, but the sums over the rays are torch
reductions (matrix products), not ray-order sums, and top-k ties at the k-th probability may be
broken differently. In float64 a step agrees with the NumPy plan to ~1e-12 relative
(``tests/test_batch_torch.py``); over a closed loop such differences can grow where an episode
grazes an obstacle, so outcomes are compared by count, as issue 13 asks of float32 or GPU runs.
Frames: every position, velocity, direction and acceleration is world frame (m, m/s, m/s²).
"""

from __future__ import annotations

import copy

import numpy as np
import torch

from planner.networks import LearnedDirection
from planner.policies import GoalConfig, ObstacleConfig, StraightLineDirection
from planner.reactive import RmpPlanner
from sim.configtree import ConfigError
from sim.sensing.rays import SensorConfig

RMP_BACKENDS = ("numpy", "torch")   # the lockstep loop's plan phase: sim.eval.batch | this module


def finalize_torch(raw_m: torch.Tensor, cfg: SensorConfig) -> torch.Tensor:
    """``sim.sensing.rays.finalize``'s distances (..., n) float64 m of noise-free raw ranges (..., n)
    (negative = miss), on their device: misses and returns beyond ``max_range_m`` read the max range.
    Noise and dropouts draw from each episode's NumPy stream, so they are finalised on the host."""
    if cfg.noise_std > 0 or cfg.dropout_prob > 0:
        raise ValueError("finalize_torch: noise and dropouts draw from each episode's NumPy stream; "
                         "finalise on the host")
    raw = raw_m.double()
    hit = (raw >= cfg.min_range_m) & (raw >= 0) & (raw < cfg.max_range_m)
    d = torch.where(hit, raw, torch.full_like(raw, cfg.max_range_m))
    if cfg.robot_radius_m > 0:
        d = torch.where(hit, d - cfg.robot_radius_m, d)
    return d.clamp(0.0, cfg.max_range_m)


def obstacle_torch(dirs: torch.Tensor, dist_m: torch.Tensor, vel_mps: torch.Tensor, cfg: ObstacleConfig,
                   max_range_m: float) -> tuple[torch.Tensor, torch.Tensor]:
    """The raycast obstacle RMPs of B readings, natural form: ``(Af (B, 3) m/s², A (B, 3, 3))``.

    ``dirs`` (N, 3) unit rays, ``dist_m`` (B, N) m, ``vel_mps`` (B, 3). ``obstacle_batch``'s terms; a
    NaN or negative range raises ``ValueError`` (one device sync)."""
    if not bool((dist_m >= 0).all()):
        raise ValueError("rays: a range is NaN or negative; the obstacle policies need ranges >= 0 m")
    active = dist_m < min(cfg.radius_m, max_range_m)
    d = torch.where(active, dist_m, torch.zeros_like(dist_m))
    closing = (vel_mps @ dirs.T).clamp_min(0.0)                                   # (B, N)
    x = 1.0 - d / cfg.radius_m
    damp = cfg.eta_damp / (d * (1.0 / cfg.nu_damp_m) + cfg.eps_damp) * (closing * closing)
    k = cfg.eta_rep * torch.exp(d * (-1.0 / cfg.nu_rep_m)) + damp
    g = k / (k + cfg.c_soft * torch.log1p(torch.exp((-2.0 * cfg.c_soft) * k)))
    c = torch.where(active, (x * x) * (g * g) / max(dist_m.shape[1], 1), torch.zeros_like(d))
    outer = (dirs[:, :, None] * dirs[:, None, :]).reshape(-1, 9)                # (N, 9)
    return -((c * k) @ dirs), (c @ outer).reshape(-1, 3, 3)


def _norm(v: torch.Tensor) -> torch.Tensor:
    """|v| (B,) of v (B, 3)."""
    return torch.sqrt(v[:, 0] * v[:, 0] + v[:, 1] * v[:, 1] + v[:, 2] * v[:, 2])


def straight_line_torch(pos_m: torch.Tensor, goal_m: torch.Tensor) -> torch.Tensor:
    """``StraightLineDirection`` of B positions: unit (x_g − x) (B, 3), zero at the goal."""
    rel = goal_m - pos_m
    n = _norm(rel)[:, None]
    return torch.where(n > 1e-12, rel / n.clamp_min(1e-300), torch.zeros_like(rel))


def decode_topk_torch(logits: torch.Tensor, dirs: torch.Tensor, k: int) -> torch.Tensor:
    """Unit directions (B, 3) float64 of logits (B, n): the probability-weighted sum of the k most
    probable of ``dirs`` (n, 3) float64, normalised (``decode_topk_one``; float32 softmax as there)."""
    probs = torch.softmax(logits.float(), dim=-1)
    top, idx = torch.topk(probs, k, dim=-1)                                        # (B, k)
    d = (top.double()[..., None] * dirs[idx]).sum(dim=1)
    return d / _norm(d).clamp_min(1e-12)[:, None]


def goal_torch(pos_m: torch.Tensor, vel_mps: torch.Tensor, goal_m: torch.Tensor, direction: torch.Tensor,
               cfg: GoalConfig) -> torch.Tensor:
    """Guided goal RMPs ``f = α·s(target) − β·ẋ`` (B, 3) m/s² (``A = I``), as ``goal_batch``: target
    ``|x_g − x|·ŷ`` for ŷ = ``direction`` (B, 3), ``x_g − x`` within ``cfg.direct_radius_m``."""
    rel = goal_m - pos_m
    dist, n = _norm(rel)[:, None], _norm(direction)[:, None]
    guided = torch.where(n > 1e-9, direction * (dist / n.clamp_min(1e-300)), torch.zeros_like(rel))
    target = torch.where(dist < cfg.direct_radius_m, rel, guided)
    z = _norm(target)
    h = z + cfg.c_soft * torch.log1p(torch.exp(-2.0 * cfg.c_soft * z))          # planner.rmp.soft_norm_h
    return target * (cfg.alpha / h)[:, None] - cfg.beta * vel_mps


def resolve_torch(Af: torch.Tensor, A: torch.Tensor, f_goal: torch.Tensor, rtol: float,
                  atol: float) -> torch.Tensor:
    """``(A + I)⁺ (Af + f_goal)`` (B, 3) m/s² of obstacle RMPs (Af (B, 3), A (B, 3, 3)) with goal RMPs
    (f_goal (B, 3), I): eigenvalues ``λ + 1`` at or below ``max(rtol·max|λ + 1|, atol)`` dropped."""
    lam, vec = torch.linalg.eigh(A)
    mu = lam + 1.0
    keep = mu.abs() > torch.clamp(rtol * mu.abs().amax(dim=1, keepdim=True), min=atol)
    coef = torch.einsum("baj,ba->bj", vec, Af + f_goal) / mu
    coef = torch.where(keep, coef, torch.zeros_like(coef))
    return torch.einsum("baj,bj->ba", vec, coef)


class LaneNetwork:
    """A ``LearnedDirection``'s network over a batch's lanes, on ``device`` in ``dtype``: one forward of
    (k, n) rays, each lane's LSTM state (h, c) gathered and scattered by lane. An ensemble's
    (``LearnedDirection.members``) logits are the log of its networks' mean softmax, as
    ``planner.npnet.NumpyEnsemble``'s. ``dirs`` (n, 3) float64: the output directions as the shipped
    float32 planners hold them."""

    def __init__(self, source: LearnedDirection, lanes: int, dtype: torch.dtype = torch.float32,
                 device: str = "cpu"):
        self.model = copy.deepcopy(source.model).to(dtype=dtype, device=device).eval()
        self.members = [copy.deepcopy(m).to(dtype=dtype, device=device).eval() for m in source.members]
        self.dtype, self.device = dtype, device
        self.dirs = source.model.directions.detach().cpu().numpy().astype(np.float32).astype(np.float64)
        hid = self.model.cfg.lstm_hidden
        self.state = tuple(torch.zeros(1, lanes, hid, dtype=dtype, device=device) for _ in range(2)) \
            if self.model.cfg.recurrent else None

    @torch.inference_mode()
    def __call__(self, lanes: np.ndarray, rel_goal_m, dist_m) -> tuple[torch.Tensor, torch.Tensor | None]:
        """Logits (k, n) and the LSTM influence (k,) (None without an LSTM) of the ``lanes`` (k,), from
        goal offsets (k, 3) m and ranges (k, N) m (arrays or tensors); carries the lanes' state."""
        r = torch.as_tensor(dist_m, dtype=self.dtype, device=self.device)
        g = torch.as_tensor(rel_goal_m, dtype=self.dtype, device=self.device)
        state = None if self.state is None else tuple(s[:, lanes] for s in self.state)
        out = self.model(r, g, state)
        if state is not None:
            for s, new in zip(self.state, out.state, strict=True):
                s[:, lanes] = new
        if not self.members:
            return out.logits, out.lstm_influence
        probs = sum(torch.softmax(m(r, g).logits.double(), -1) for m in self.members) \
            + torch.softmax(out.logits.double(), -1)
        return torch.log(probs / (1 + len(self.members)) + 1e-30).float(), out.lstm_influence


def check_torch_plan(planner: RmpPlanner) -> None:
    """``ConfigError`` unless ``TorchPlan`` ports ``planner``: the straight line or a network decoded
    top-k (no ensemble, no stall window), and the paper's point robot in the policies."""
    src, body = planner.direction_source, planner.body_cfg
    network = isinstance(src, LearnedDirection) and src.engine in ("numpy", "torch") \
        and src.decode_cfg.mode == "topk" and not src.members and src.stall_cfg.window_steps <= 0
    if not (type(src) is StraightLineDirection or network):
        raise ConfigError(f"--rmp torch plans with the straight line or a top-k network, not "
                          f"{type(src).__name__}; use --rmp numpy")
    if body.obstacle_radius_m > 0 or body.for_network or body.lead_s > 0:
        raise ConfigError("--rmp torch plans for the paper's point robot; a body radius or a lead in "
                          "the policies needs --rmp numpy")


class TorchPlan:
    """``Lockstep.plan`` in torch: ``(lanes, x, v, dist, goal, time_s) -> (accel (k, 3) NumPy, series)``.

    ``planner``: an ``RmpPlanner`` that ``check_torch_plan`` accepts (its gains and its source);
    ``dirs`` (N, 3) the sensor's world-frame rays; ``lanes`` the batch size; the RMP math in ``dtype``
    on ``device``, the network in ``net_dtype``. ``series`` holds ``lstm_influence`` (k,) for an RNN."""

    def __init__(self, planner: RmpPlanner, dirs: np.ndarray, lanes: int, max_range_m: float,
                 device: str = "cpu", dtype: torch.dtype = torch.float64,
                 net_dtype: torch.dtype = torch.float32):
        check_torch_plan(planner)
        self.p, self.max_range_m, self.device, self.dtype = planner, max_range_m, device, dtype
        self.dirs = torch.as_tensor(np.array(dirs, float), dtype=dtype, device=device)
        src = planner.direction_source
        self.net = None if type(src) is StraightLineDirection else LaneNetwork(src, lanes, net_dtype, device)
        if self.net is not None:
            src._check_range(max_range_m)  # the check its first step makes
            self.k, self.net_dirs = src.top_k, torch.as_tensor(self.net.dirs, device=device)

    def __call__(self, lanes, x, v, dist, goal, time_s=None) -> tuple[np.ndarray, dict]:
        X, V, D, G = (torch.as_tensor(a, dtype=self.dtype, device=self.device) for a in (x, v, dist, goal))
        p, series = self.p, {}
        Af, A = obstacle_torch(self.dirs, D, V, p.obstacle_cfg, self.max_range_m)
        if self.net is None:
            y = straight_line_torch(X, G)
        else:
            logits, infl = self.net(lanes, G - X, D)
            y = decode_topk_torch(logits, self.net_dirs, self.k).to(self.dtype)
            if infl is not None:
                series["lstm_influence"] = infl.double().cpu().numpy()
        f_goal = goal_torch(X, V, G, y, p.goal_cfg)
        return resolve_torch(Af, A, f_goal, p.rmp_cfg.rtol, p.rmp_cfg.atol).cpu().numpy(), series
