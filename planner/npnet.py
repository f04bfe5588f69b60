"""Batch-1 CPU inference of a ``HaltonDirectionNet`` in NumPy: the closed-loop query path.

PyTorch spends most of a batch-1 query on per-operator overhead (about 40 small operators, see
``results/benchmarks.md``). This module copies the trained weights once into float32 arrays and
runs the same function with a handful of NumPy calls per layer:

- LayerNorm without affine is (y - mean(y)) / sqrt(var(y) + eps). The mean is linear in the input,
  so it is folded into the weights: W' = W - 1 mean_rows(W), b' = b - mean(b) give y' = y - mean(y)
  exactly, and each layer is one mat-vec, one bias add, one dot product and one scale.
- The LSTM (PyTorch gate order i, f, g, o) is one mat-vec of [W_ih | W_hh] with [x; h].
- Decoding is ``networks.decode_topk``: softmax, the k most probable directions, their
  probability-weighted sum, normalised. It and the input features are one compiled (numba) call
  each, as a dozen small NumPy calls cost more than the arithmetic.

It is a second implementation of ``HaltonDirectionNet.forward`` for one sample, so
``tests/test_npnet.py`` holds it to the PyTorch outputs (logits, LSTM state, influence, decoded
direction) for every architecture. Shapes: rays (n,) metres, goal x_g - x (3,) metres, world frame.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from numba import njit
from torch import nn

LN_EPS = 1e-5  # torch.nn.LayerNorm default, as the trained model used


@njit(cache=True)
def encode_one(rays_m, rel_goal_m, max_range_m):  # pragma: no cover - compiled
    """``networks.encode_rays`` / ``encode_goal`` of one sample: rays (n,) m -> min(d, L) / L
    (n,) float32, NaN and +inf as L, below 0 as 0; x_g - x (3,) m -> (unit vector, D(d, L)) (4,)."""
    L = np.float32(max_range_m)
    inv = np.float32(1.0 / max_range_m)
    r = np.empty(len(rays_m), np.float32)
    for i in range(len(rays_m)):
        d = np.float32(rays_m[i])
        r[i] = (L if not d < L else (d if d > 0 else np.float32(0.0))) * inv
    g = rel_goal_m.astype(np.float32)
    d = float(np.sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]))
    L64 = max_range_m
    out = np.empty(4, np.float32)
    out[:3] = g / np.float32(max(d, 1e-9))
    out[3] = d / (2 * L64) if d <= L64 else 1.0 / (1.0 + np.exp(-2.0 * (d - L64) / L64))
    return r, out


@njit(cache=True)
def kth_largest(values, k):  # pragma: no cover - compiled
    """The k-th largest of ``values`` (n,) (1 ≤ k ≤ n), by quickselect (Hoare partition) on a copy."""
    a = values.copy()
    lo, hi, target = 0, len(a) - 1, len(a) - k
    while lo < hi:
        pivot, i, j = a[(lo + hi) // 2], lo, hi
        while i <= j:
            while a[i] < pivot:
                i += 1
            while a[j] > pivot:
                j -= 1
            if i <= j:
                a[i], a[j] = a[j], a[i]
                i, j = i + 1, j - 1
        if target <= j:
            hi = j
        elif target >= i:
            lo = i
        else:  # a[j < t < i] all equal the pivot
            break
    return a[target]


@njit(cache=True)
def decode_topk_one(logits, directions, k):  # pragma: no cover - compiled
    """``networks.decode_topk`` of one sample: softmax of logits (n,) float32, the probability-
    weighted sum of the k most probable of ``directions`` (n, 3), normalised. Of equal
    probabilities at the k-th place the lowest indices are taken. -> ((3,) float64, (n,) float32)."""
    e = np.exp(logits - logits.max())
    probs = e / e.sum()
    kth = kth_largest(probs, k)
    d = np.zeros(3)
    taken = 0
    for strict in (True, False):  # first those above the k-th probability, then ties with it
        for i in range(len(probs)):
            if taken < k and ((probs[i] > kth) if strict else (probs[i] == kth)):
                for a in range(3):
                    d[a] += probs[i] * directions[i, a]
                taken += 1
    return d / max(np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]), 1e-12), probs


class NpState(NamedTuple):
    """LSTM state (h, c), each (hidden,) float32."""

    h: np.ndarray
    c: np.ndarray


class NpOutput(NamedTuple):
    logits: np.ndarray                 # (n,)
    state: NpState | None
    lstm_influence: float | None


def _f32(t: torch.Tensor) -> np.ndarray:
    return np.ascontiguousarray(t.detach().cpu().numpy(), dtype=np.float32)


def centred_layers(stack: nn.Sequential) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W', b') per Linear of a ``hidden_stack``, with the following LayerNorm's mean folded in."""
    out = []
    for m in stack:
        if isinstance(m, nn.Linear):
            w, b = _f32(m.weight).astype(np.float64), _f32(m.bias).astype(np.float64)
            out.append((np.ascontiguousarray(w - w.mean(axis=0), dtype=np.float32),
                        (b - b.mean()).astype(np.float32)))
    return out


def run_stack(x: np.ndarray, layers: list[tuple[np.ndarray, np.ndarray]], slope: float) -> np.ndarray:
    """Linear -> LayerNorm(no affine) -> LeakyReLU per centred layer; x (in,) -> (out,) float32."""
    for w, b in layers:
        y = w @ x
        y += b
        y *= np.float32(1.0 / np.sqrt(float(np.dot(y, y)) / len(y) + LN_EPS))
        x = np.maximum(y, slope * y)
    return x


def lstm_residual(x: np.ndarray, z: np.ndarray, state: NpState) -> tuple[np.ndarray, NpState, float]:
    """x + h' of one LSTM step from its pre-activation ``z`` (4 hidden,), and the LSTM influence
    |h'| / (|x| + |h'|). Gate order i, f, g, o (PyTorch)."""
    hid = len(z) // 4
    s = 1.0 / (1.0 + np.exp(-z))                     # i, f, (g), o gates
    c = s[hid:2 * hid] * state.c + s[:hid] * np.tanh(z[2 * hid:3 * hid])
    h = s[3 * hid:] * np.tanh(c)
    ny = float(np.sqrt(np.dot(h, h)))
    influence = ny / max(float(np.sqrt(np.dot(x, x))) + ny, 1e-12)
    return x + h, NpState(h, c), influence


class NumpyNet:
    """``HaltonDirectionNet`` for one sample at a time; ``step`` carries the LSTM state explicitly."""

    def __init__(self, model: nn.Module):
        cfg = model.cfg
        self.cfg, self.slope = cfg, np.float32(cfg.leaky_slope)
        self.directions = _f32(model.directions).astype(np.float64)
        self.ray, self.goal = centred_layers(model.ray_encoder), centred_layers(model.goal_encoder)
        self.pre, self.post = centred_layers(model.bottleneck_pre), centred_layers(model.bottleneck_post)
        self.decoder = centred_layers(model.decoder)
        self.head_w, self.head_b = _f32(model.head.weight), _f32(model.head.bias)
        self.lstm = None
        if model.lstm is not None:
            lstm = model.lstm
            self.lstm = (np.ascontiguousarray(np.hstack([_f32(lstm.weight_ih_l0), _f32(lstm.weight_hh_l0)])),
                         _f32(lstm.bias_ih_l0) + _f32(lstm.bias_hh_l0))
        self.decode(self.features(np.ones(len(self.directions)), np.ones(3))[0], 1)  # compile now

    def features(self, rays_m: np.ndarray, rel_goal_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``networks.encode_rays`` / ``encode_goal`` for one sample: (n,) d / L and (4,)."""
        return encode_one(np.asarray(rays_m, np.float64), np.asarray(rel_goal_m, np.float64),
                          float(self.cfg.max_range_m))

    def step(self, rays_m: np.ndarray, rel_goal_m: np.ndarray, state: NpState | None = None) -> NpOutput:
        """Logits (n,) from one reading; for the RNN also the next state and the LSTM influence."""
        return self.forward_features(*self.features(rays_m, rel_goal_m), state)

    def forward_features(self, r: np.ndarray, g: np.ndarray, state: NpState | None = None) -> NpOutput:
        """``step`` from encoded features: ``r`` (n,) d / L, ``g`` (4,) (``features``)."""
        x = run_stack(np.concatenate([run_stack(r, self.ray, self.slope),
                                      run_stack(g, self.goal, self.slope)]), self.pre, self.slope)
        influence = None
        if self.lstm is not None:
            x, state, influence = self._residual_lstm(x, state)
        x = run_stack(run_stack(x, self.post, self.slope), self.decoder, self.slope)
        logits = self.head_w @ x
        logits += self.head_b
        return NpOutput(logits, state, influence)

    def _residual_lstm(self, x: np.ndarray, state: NpState | None) -> tuple[np.ndarray, NpState, float]:
        hid = self.cfg.lstm_hidden
        if state is None:
            state = NpState(np.zeros(hid, np.float32), np.zeros(hid, np.float32))
        return lstm_residual(x, self._lstm_preactivation(np.concatenate([x, state.h])), state)

    def _lstm_preactivation(self, xh: np.ndarray) -> np.ndarray:
        """[W_ih | W_hh] [x; h] + b_ih + b_hh: (4 hidden,) in PyTorch's gate order i, f, g, o."""
        w, b = self.lstm
        z = w @ xh
        z += b
        return z

    def weight_bytes(self) -> int:
        """Bytes of float32 weights and biases read per query."""
        layers = [*self.ray, *self.goal, *self.pre, *self.post, *self.decoder, (self.head_w, self.head_b)]
        return sum(w.nbytes + b.nbytes for w, b in layers + ([self.lstm] if self.lstm else []))

    def decode(self, logits: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(unit direction (3,) float64, probs (n,) float32) as ``networks.decode_topk``."""
        return decode_topk_one(np.asarray(logits, np.float32), self.directions, int(k))


class NumpyEnsemble:
    """The equal-weight mixture of several feed-forward ``NumpyNet``s over the same Halton directions
    (issue 12, eleventh session: a deep-ensemble average for transfer; Lakshminarayanan et al. 2017).

    ``step`` returns logits ``log(mean_i softmax(logits_i))``, so ``decode``'s softmax of them is the
    mixture distribution itself, and every decoding (top-k mean, mode selection, the trail) reads it
    as it reads one network's. Members carry no state (FFNs only)."""

    def __init__(self, models: tuple[nn.Module, ...]):
        if len(models) < 2:
            raise ValueError(f"NumpyEnsemble needs at least two networks, got {len(models)}")
        self.members = tuple(NumpyNet(m) for m in models)
        first = self.members[0]
        for m in self.members[1:]:
            if m.lstm is not None or first.lstm is not None:
                raise ValueError("NumpyEnsemble: members must be feed-forward (no LSTM state to carry)")
            if m.directions.shape != first.directions.shape or \
                    not np.allclose(m.directions, first.directions, atol=1e-6):
                raise ValueError("NumpyEnsemble: members must share the Halton output directions")
            if m.cfg.max_range_m != first.cfg.max_range_m:
                raise ValueError("NumpyEnsemble: members must share the ray range L")
        self.cfg, self.directions, self.lstm = first.cfg, first.directions, None

    def step(self, rays_m: np.ndarray, rel_goal_m: np.ndarray, state: None = None) -> NpOutput:
        """Log of the mixture's probabilities (n,) float32 from one reading."""
        r, g = self.members[0].features(rays_m, rel_goal_m)   # one encoding: the members share L
        probs = np.zeros(len(self.directions))
        for m in self.members:
            z = m.forward_features(r, g).logits.astype(np.float64)
            e = np.exp(z - z.max())
            probs += e / e.sum()
        return NpOutput(np.log(probs / len(self.members) + 1e-30).astype(np.float32), None, None)

    def weight_bytes(self) -> int:
        return sum(m.weight_bytes() for m in self.members)

    decode = NumpyNet.decode
