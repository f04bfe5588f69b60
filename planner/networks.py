"""The learned geometric intuition: rays + goal -> a distribution over the Halton directions.

Architecture of ethz-asl/rmp_dl (``configs/training/model_config/{ffn,rnn}.yml``,
``learning/model_parts``). Every hidden layer is Linear -> LayerNorm(elementwise_affine=False)
-> LeakyReLU (``norm_type: layer_norm_no_elementwise_affine``, dropout 0):

- ray encoder 1024 -> 1024 -> 256 -> 128 -> 64 (``shared_ray_encoder.layer_sizes``), input d / L;
- goal encoder 4 -> 32 -> 64 (``statenetwork.layer_sizes``), input (unit(x_g - x), D(|x_g - x|, L));
- bottleneck 128 -> 256 -> 256 -> 256 -> 256 (``combined_network.layer_sizes``);
- decoder 256 -> 256 (hidden), then a plain Linear 256 -> 1024 (``shared_ray_decoder [256, 1024]``).

The RNN inserts one residual LSTM(256, 256) after the second bottleneck layer, x + LSTM(x)
(``fc_additive_lstm_matrix``, ``lstm_depths [0, 1, 0]``). The sFFN halves every hidden width >= 128.

Decoding (``halton_decoding.MaxSumDecoder``): softmax, the k = 50 most probable directions,
probability-weighted sum, normalised. The Halton direction set (n, 3) is a buffer of the model
(saved in its state dict), so this module never needs the sensor code.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields, replace
from typing import NamedTuple

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from planner.base import DistributionOutput, PlanOutput, ScalarOutput, VectorOutput
from planner.decoding import (DEFAULT_DECODE, DEFAULT_STALL, DEFAULT_TRAIL, DecodeConfig, ModeChoice, ModeDecoder,
                              StallConfig, TrailConfig)
from planner.npnet import NpState, NumpyEnsemble, NumpyNet
from planner.raymemory import DEFAULT_MEMORY, RayMemory, RayMemoryConfig
from scenes.constants import N_RAYS, RAY_RANGE_M, TOP_K

ARCHS = ("ffn", "sffn", "rnn")
LstmState = tuple[torch.Tensor, torch.Tensor]  # (h, c), each (1, B, hidden)


@dataclass(frozen=True)
class NetworkConfig:
    """Layer widths and input/output conventions. Defaults: the paper's FFN (rmp_dl ffn.yml)."""

    arch: str = "ffn"                                      # 'ffn' | 'sffn' | 'rnn'
    n_rays: int = N_RAYS                                   # rays in = Halton directions out
    max_range_m: float = RAY_RANGE_M                       # L: ray scaling and the goal-distance knee
    ray_layers: tuple[int, ...] = (1024, 256, 128, 64)     # shared_ray_encoder [1024, 1024, 256, 128, 64]
    goal_layers: tuple[int, ...] = (32, 64)                # statenetwork layer_sizes
    bottleneck_layers: tuple[int, ...] = (256, 256, 256, 256)  # combined_network layer_sizes
    decoder_layers: tuple[int, ...] = (256,)               # hidden decoder layer before the logit head
    lstm_after: int = 2                                    # LSTM (rnn) after this many bottleneck layers
    lstm_hidden: int = 256                                 # rnn: LSTM(256, 256), residual
    leaky_slope: float = 0.01                              # nn.LeakyReLU default
    top_k: int = TOP_K                                     # max_sum50_decoder

    def __post_init__(self) -> None:
        if self.arch not in ARCHS:
            raise ValueError(f"unknown network arch {self.arch!r}; expected one of {ARCHS}")
        if not 1 <= self.lstm_after < len(self.bottleneck_layers):
            raise ValueError(f"lstm_after={self.lstm_after} must split the bottleneck "
                             f"{self.bottleneck_layers}")
        if self.recurrent:
            if self.lstm_hidden != self.bottleneck_layers[self.lstm_after - 1]:
                raise ValueError("the residual LSTM needs lstm_hidden == the width it is inserted at")
        if not 1 <= self.top_k <= self.n_rays:
            raise ValueError(f"top_k={self.top_k} must be in [1, {self.n_rays}]")

    @property
    def recurrent(self) -> bool:
        return self.arch == "rnn"

    def to_dict(self) -> dict:
        """Plain types only (lists, not tuples), so ``torch.load(weights_only=True)`` reads it."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @staticmethod
    def from_dict(d: dict) -> NetworkConfig:
        known = {f.name for f in fields(NetworkConfig)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"unknown network config keys {sorted(unknown)}")
        return NetworkConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in d.items()})


def _halve(widths: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(w // 2 if w >= 128 else w for w in widths)


def network_config(arch: str, **overrides) -> NetworkConfig:
    """The preset of ``arch``: 'ffn' (paper), 'sffn' (hidden widths >= 128 halved), 'rnn'."""
    base = NetworkConfig(arch="ffn")
    if arch == "sffn":
        base = replace(base, arch="sffn", ray_layers=_halve(base.ray_layers),
                       goal_layers=_halve(base.goal_layers),
                       bottleneck_layers=_halve(base.bottleneck_layers),
                       decoder_layers=_halve(base.decoder_layers), lstm_hidden=base.lstm_hidden // 2)
    elif arch == "rnn":
        base = replace(base, arch="rnn")
    elif arch != "ffn":
        raise ValueError(f"unknown network arch {arch!r}; expected one of {ARCHS}")
    return replace(base, **overrides)


# ---------------------------------------------------------------------------------------------
# Input encoding and output decoding
# ---------------------------------------------------------------------------------------------

def scaled_distance(d_m: torch.Tensor, max_range_m: float) -> torch.Tensor:
    """D(d, L) (rmp_dl ``lin_sigm``): d / (2L) for d <= L, sigmoid(2 (d - L) / L) beyond; in [0, 1)."""
    L = max_range_m
    return torch.where(d_m <= L, d_m / (2 * L), torch.sigmoid(2 * (d_m - L) / L))


def encode_rays(rays_m: torch.Tensor, max_range_m: float) -> torch.Tensor:
    """Ray features (..., n): min(d, L) / L; misses (inf/nan) count as L."""
    r = torch.nan_to_num(rays_m, nan=max_range_m, posinf=max_range_m, neginf=0.0)
    return r.clamp(0.0, max_range_m) / max_range_m


def encode_goal(rel_goal_m: torch.Tensor, max_range_m: float) -> torch.Tensor:
    """Goal features (..., 4) of x_g - x (..., 3): unit vector (zero at the goal) and D(|x_g - x|, L)."""
    d = torch.linalg.vector_norm(rel_goal_m, dim=-1, keepdim=True)
    unit = rel_goal_m / d.clamp_min(1e-9)
    return torch.cat([unit, scaled_distance(d, max_range_m)], dim=-1)


def decode_topk(logits: torch.Tensor, directions: torch.Tensor, k: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Softmax over logits (..., n), the probability-weighted sum of the ``k`` most probable of
    ``directions`` (n, 3), normalised. Returns (direction (..., 3), probs (..., n))."""
    probs = torch.softmax(logits, dim=-1)
    top_p, top_i = torch.topk(probs, k, dim=-1)
    picked = directions[top_i]                                   # (..., k, 3)
    d = (top_p.unsqueeze(-1) * picked).sum(dim=-2)
    return F.normalize(d, dim=-1), probs


# ---------------------------------------------------------------------------------------------
# The network
# ---------------------------------------------------------------------------------------------

def hidden_stack(in_dim: int, widths: tuple[int, ...], slope: float) -> nn.Sequential:
    """Linear -> LayerNorm(no affine) -> LeakyReLU for every width in ``widths``."""
    layers: list[nn.Module] = []
    for w in widths:
        layers += [nn.Linear(in_dim, w), nn.LayerNorm(w, elementwise_affine=False), nn.LeakyReLU(slope)]
        in_dim = w
    return nn.Sequential(*layers)


class NetOutput(NamedTuple):
    """``logits`` (..., n); ``state`` the LSTM (h, c) or None; ``lstm_influence`` (...) or None."""

    logits: torch.Tensor
    state: LstmState | None
    lstm_influence: torch.Tensor | None


class HaltonDirectionNet(nn.Module):
    """FFN / sFFN / RNN over the Halton directions (see the module docstring).

    ``directions`` (n, 3) float32 unit vectors: the Halton direction of each ray / logit.
    FFN inputs are (B, ...); the RNN takes (B, ...) as one step or (B, T, ...) as a sequence.
    """

    def __init__(self, cfg: NetworkConfig, directions: torch.Tensor | np.ndarray):
        super().__init__()
        if isinstance(directions, torch.Tensor):
            dirs = directions.detach().to(torch.float32).clone()
        else:
            dirs = torch.tensor(np.array(directions, dtype=np.float32))
        if dirs.shape != (cfg.n_rays, 3):
            raise ValueError(f"directions must be ({cfg.n_rays}, 3), got {tuple(dirs.shape)}")
        self.cfg = cfg
        self.register_buffer("directions", dirs)
        s = cfg.leaky_slope
        self.ray_encoder = hidden_stack(cfg.n_rays, cfg.ray_layers, s)
        self.goal_encoder = hidden_stack(4, cfg.goal_layers, s)
        split = cfg.lstm_after  # FFNs split there too: FFN weights load into the RNN unchanged
        latent = cfg.ray_layers[-1] + cfg.goal_layers[-1]
        self.bottleneck_pre = hidden_stack(latent, cfg.bottleneck_layers[:split], s)
        mid = cfg.bottleneck_layers[split - 1]
        self.lstm = nn.LSTM(mid, cfg.lstm_hidden, batch_first=True) if cfg.recurrent else None
        self.bottleneck_post = hidden_stack(mid, cfg.bottleneck_layers[split:], s)
        self.decoder = hidden_stack(cfg.bottleneck_layers[-1], cfg.decoder_layers, s)
        self.head = nn.Linear(cfg.decoder_layers[-1], cfg.n_rays)

    def initial_state(self, batch: int) -> LstmState:
        """Zero LSTM state (h, c), each (1, batch, hidden): the state at the start of an episode."""
        z = torch.zeros(1, batch, self.cfg.lstm_hidden, device=self.directions.device)
        return z, z.clone()

    def forward_features(self, ray_feat: torch.Tensor, goal_feat: torch.Tensor,
                         state: LstmState | None = None) -> NetOutput:
        """Logits from encoded inputs: ``ray_feat`` (B[, T], n) = d / L, ``goal_feat`` (B[, T], 4)."""
        x = torch.cat([self.ray_encoder(ray_feat), self.goal_encoder(goal_feat)], dim=-1)
        x = self.bottleneck_pre(x)
        influence = None
        if self.lstm is not None:
            x, state, influence = self._residual_lstm(x, state)
        x = self.decoder(self.bottleneck_post(x))
        return NetOutput(self.head(x), state, influence)

    def _residual_lstm(self, x: torch.Tensor, state: LstmState | None):
        single = x.dim() == 2                      # (B, F): one step of a (B, 1, F) sequence
        seq = x.unsqueeze(1) if single else x
        if state is None:
            state = self.initial_state(seq.shape[0])
        y, state = self.lstm(seq, state)
        y = y.squeeze(1) if single else y
        ny = torch.linalg.vector_norm(y, dim=-1)
        influence = ny / (torch.linalg.vector_norm(x, dim=-1) + ny).clamp_min(1e-12)
        return x + y, state, influence

    def forward(self, rays_m: torch.Tensor, rel_goal_m: torch.Tensor,
                state: LstmState | None = None) -> NetOutput:
        """Logits from raw inputs: ``rays_m`` (B[, T], n) metres, ``rel_goal_m`` = x_g - x (B[, T], 3)."""
        L = self.cfg.max_range_m
        return self.forward_features(encode_rays(rays_m, L), encode_goal(rel_goal_m, L), state)

    def decode(self, logits: torch.Tensor, k: int | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """(direction (..., 3), probs (..., n)) by top-k decoding (``cfg.top_k`` unless given)."""
        return decode_topk(logits, self.directions, k or self.cfg.top_k)


# ---------------------------------------------------------------------------------------------
# Closed-loop use
# ---------------------------------------------------------------------------------------------

class DirectionStep(NamedTuple):
    """One closed-loop query: unit ``direction`` (3,), ``probs`` (n,), ``lstm_influence`` or None,
    and with ``DecodeConfig(mode="modes")`` the ``ModeChoice`` the direction is (else None)."""

    direction: np.ndarray
    probs: np.ndarray
    lstm_influence: float | None
    mode: ModeChoice | None = None


def _quant_net(model: HaltonDirectionNet) -> NumpyNet:
    from planner.qnet import QuantNet  # numba compiles on first use; only the int8 engine pays for it

    return QuantNet(model)


class LearnedDirection:
    """The network as the goal policy's ``DirectionSource`` (``planner.policies``): numpy in/out.

    Carries the LSTM state between calls; ``reset()`` (every episode) zeroes it. ``step`` is the
    raw query; ``direction(obs, goal_m)`` adapts it to the protocol, checking once per episode that
    the observation's rays are the model's Halton directions. ``engine`` ``"numpy"`` (default)
    runs ``planner.npnet.NumpyNet``, a copy of the weights held to PyTorch's outputs by the tests
    and several times faster at batch 1; ``"int8"`` runs ``planner.qnet.QuantNet`` (int8 weights,
    float32 activations, compiled: faster again, directions within a few degrees of float32);
    ``"torch"`` runs the module itself (on its device). ``decode`` (``planner.decoding``) turns the
    distribution into the direction: rmp_dl's top-k mean (default) or mode selection, whose
    previous choice (and, with a ``trail``, its breadcrumbs; with a ``stall`` config, its blocks) is
    per-episode state too. ``members``
    (further FFNs) make the query the equal mixture of ``model``'s and their distributions
    (``planner.npnet.NumpyEnsemble``).
    """

    needs_geodesic = False
    ENGINES = ("numpy", "int8", "torch")

    def __init__(self, model: HaltonDirectionNet, decode: DecodeConfig = DEFAULT_DECODE,
                 engine: str = "numpy", memory: RayMemoryConfig = DEFAULT_MEMORY,
                 trail: TrailConfig = DEFAULT_TRAIL, members: tuple[HaltonDirectionNet, ...] = (),
                 stall: StallConfig = DEFAULT_STALL):
        if engine not in self.ENGINES:
            raise ValueError(f"engine must be one of {self.ENGINES}, got {engine!r}")
        if not isinstance(decode, DecodeConfig):
            raise TypeError(f"LearnedDirection: decode must be a DecodeConfig, got {decode!r}")
        if decode.top_k > model.cfg.n_rays:
            raise ValueError(f"DecodeConfig.top_k={decode.top_k} exceeds the network's "
                             f"{model.cfg.n_rays} directions")
        if (trail.weight > 0.0 or stall.window_steps > 0) and decode.mode == "topk":
            raise ValueError("LearnedDirection: a trail or a stall config weighs modes; it needs "
                             "DecodeConfig(mode='modes')")
        self.model, self.members = model.eval(), tuple(m.eval() for m in members)
        self.decode_cfg, self.top_k, self.trail_cfg, self.stall_cfg = decode, decode.top_k, trail, stall
        self.engine = engine
        if members and engine != "numpy":
            raise ValueError("LearnedDirection: an ensemble (members) runs on the numpy engine only")
        self._np = NumpyEnsemble((model, *members)) if members else NumpyNet(model) if engine == "numpy" \
            else _quant_net(model) if engine == "int8" else None
        self._modes = None if decode.mode == "topk" else \
            ModeDecoder(decode, model.directions.detach().cpu().numpy().astype(np.float64), trail, stall)
        self._state: LstmState | NpState | None = None
        self._dirs_checked = False
        self._memory = RayMemory(model.directions.detach().cpu().numpy().astype(np.float64), memory)

    def reset(self, scene=None, goal_m=None, geodesic=None) -> None:
        self._state = None
        self._dirs_checked = False
        self._memory.reset()
        if self._modes is not None:
            self._modes.reset()

    def step(self, rays_m: np.ndarray, rel_goal_m: np.ndarray,
             position_m: np.ndarray | None = None) -> DirectionStep:
        """``rays_m`` (n,) metres along the Halton directions (inf = no hit); ``rel_goal_m`` (3,);
        ``position_m`` (3,) world frame, needed by a trail (``weight > 0``) or a stall config."""
        if self._np is not None:
            out = self._np.step(rays_m, rel_goal_m, self._state)
            self._state = out.state
            direction, probs = self._np.decode(out.logits, self.top_k)
            return self._by_mode(DirectionStep(direction, probs, out.lstm_influence), position_m)
        return self._by_mode(self._torch_step(rays_m, rel_goal_m), position_m)

    def _by_mode(self, s: DirectionStep, position_m: np.ndarray | None) -> DirectionStep:
        """With mode selection, the step's direction is its chosen mode's; top-k: ``s`` itself."""
        if self._modes is None:
            return s
        choice = self._modes.decode(s.probs, position_m)
        return s._replace(direction=choice.direction, mode=choice)

    @torch.inference_mode()
    def _torch_step(self, rays_m: np.ndarray, rel_goal_m: np.ndarray) -> DirectionStep:
        dev = self.model.directions.device
        r = torch.as_tensor(np.asarray(rays_m, np.float32), device=dev).reshape(1, -1)
        g = torch.as_tensor(np.asarray(rel_goal_m, np.float32), device=dev).reshape(1, 3)
        out = self.model(r, g, self._state)
        self._state = out.state
        direction, probs = self.model.decode(out.logits, self.top_k)
        infl = None if out.lstm_influence is None else float(out.lstm_influence[0])
        return DirectionStep(direction[0].cpu().numpy().astype(np.float64), probs[0].cpu().numpy(), infl)

    def direction(self, obs, goal_m: np.ndarray) -> tuple[np.ndarray, tuple[PlanOutput, ...]]:
        """(unit direction (3,), outputs): ``output``, the distribution over the ray directions,
        [+ ``lstm_influence``] [+ with mode selection: ``mode_direction``, ``mode_count``,
        ``mode_switch`` (0/1)] [+ with a stall config: ``mode_stall`` (0/1)]."""
        if not self._dirs_checked:
            self._check_range(obs.max_range_m)
        rays = self._memory.ranges(obs)  # other sensors' rays -> the network's directions (planner.raymemory)
        s = self.step(rays, np.asarray(goal_m, float) - obs.position_m, obs.position_m)
        dirs = obs.ray_dirs if rays is obs.ray_distance_m else self._memory.dirs
        outputs: tuple[PlanOutput, ...] = (DistributionOutput("output", dirs, s.probs),)
        if s.lstm_influence is not None:
            outputs += (ScalarOutput("lstm_influence", float(s.lstm_influence)),)
        if s.mode is not None:
            outputs += (VectorOutput("mode_direction", s.mode.direction),
                        ScalarOutput("mode_count", float(s.mode.n_modes)),
                        ScalarOutput("mode_switch", float(s.mode.switched)))
            if self.stall_cfg.window_steps > 0:
                outputs += (ScalarOutput("mode_stall", float(s.mode.stalled)),)
        return s.direction, outputs

    def memory_bytes(self) -> int:
        """Bytes of the weights the engine reads per query."""
        if self._np is not None:
            return self._np.weight_bytes()
        return sum(p.numel() * p.element_size() for p in self.model.parameters())

    def _check_range(self, max_range_m: float) -> None:
        """The sensor's range is the network's L (its input scaling). Rays other than the network's
        Halton directions are binned onto them (``planner.raymemory``)."""
        if abs(max_range_m - self.model.cfg.max_range_m) > 1e-9:
            raise ValueError(f"LearnedDirection: the sensor's range is {max_range_m} m, the network was "
                             f"trained with L = {self.model.cfg.max_range_m} m (set sensor.max_range_m)")
        self._dirs_checked = True
