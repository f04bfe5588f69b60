"""Supervision from an expert field: the label choice, one-hot Halton labels, BCE loss, angles.

rmp_dl ``label_halton_encoding: {method: max, k: 1}`` and ``ray_loss_type: bce_with_logits``:
the label is the Halton direction with the largest dot product with the expert direction at x,
one-hot over all n directions; the loss is BCE with logits against that vector.

The expert direction is chosen by one ``LabelConfig``: ``geodesic`` (the paper's, the shortest path,
``scenes.fields.compute_geodesic``) or ``clearance`` (issue 12 §3: progress through open space,
``scenes.fields.compute_clearance``). The dense dataset stores both (``label_dir`` and
``label_dir_clearance``); the config names the array trained on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import torch
import torch.nn.functional as F

LabelKind = Literal["geodesic", "clearance"]
LABEL_KINDS: tuple[str, ...] = get_args(LabelKind)
_ARRAYS = {"geodesic": "label_dir", "clearance": "label_dir_clearance"}


@dataclass(frozen=True)
class LabelConfig:
    """Which expert field's direction supervises the network (and which dataset array holds it)."""

    kind: LabelKind = "geodesic"

    def __post_init__(self) -> None:
        if self.kind not in LABEL_KINDS:
            raise ValueError(f"label kind must be one of {LABEL_KINDS}, got {self.kind!r}")

    @property
    def array(self) -> str:
        """The dataset array of unit label directions (K, 3): 'label_dir' | 'label_dir_clearance'."""
        return _ARRAYS[self.kind]


DEFAULT_LABEL = LabelConfig()  # the paper's geodesic label


def label_indices(label_dirs: torch.Tensor, directions: torch.Tensor, chunk: int = 65536) -> torch.Tensor:
    """Index (M,) int64 of the direction in ``directions`` (n, 3) closest to each of (M, 3)."""
    d = directions.to(label_dirs.device, torch.float32)
    out = torch.empty(label_dirs.shape[0], dtype=torch.int64, device=label_dirs.device)
    for i in range(0, label_dirs.shape[0], chunk):
        out[i:i + chunk] = (label_dirs[i:i + chunk].float() @ d.T).argmax(dim=-1)
    return out


def one_hot(idx: torch.Tensor, n: int) -> torch.Tensor:
    """(M, n) float one-hot of ``idx`` (M,)."""
    return F.one_hot(idx, n).to(torch.float32)


def bce_loss(logits: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Mean BCE with logits (B, n) against the one-hot labels of ``idx`` (B,)."""
    return F.binary_cross_entropy_with_logits(logits, one_hot(idx, logits.shape[-1]))


def angle_deg(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Angle (...) in degrees between vectors a and b (..., 3) (normalised first)."""
    cos = (F.normalize(a, dim=-1) * F.normalize(b, dim=-1)).sum(-1).clamp(-1.0, 1.0)
    return torch.rad2deg(torch.arccos(cos))
