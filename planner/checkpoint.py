"""Checkpoints of the Halton direction networks: save atomically, load with validation.

A checkpoint is a ``torch.save`` dict of plain types and tensors only, so it loads with
``torch.load(weights_only=True)``:

- ``format``: ``FORMAT``; ``network_config``: ``NetworkConfig.to_dict()``; ``n_directions``: n;
- ``state_dict``: the model weights, including the ``directions`` (n, 3) buffer;
- anything the trainer adds (``train_config``, ``dataset_config``, ``dataset_hash``,
  ``git_revision``, ``epoch``, ``optimizer_state``, ``metrics_history``, ...), kept as is;
- optionally ``base_weights`` (a file name beside this one) and ``base_sha256`` (the first 12 hex
  digits of its SHA-256): the ``state_dict`` then holds only the tensors that differ from that
  checkpoint's, e.g. the LSTM of an RNN whose every other weight is its frozen FFN
  (``training.ship --base``). Loading takes the base's tensors and lays these over them.

Every failure to read one raises ``CheckpointError`` with a single line naming the file.
"""

from __future__ import annotations

import hashlib
import os
import zipfile
from pathlib import Path

import torch

from planner.networks import ARCHS, HaltonDirectionNet, NetworkConfig

FORMAT = "reactive_escape/halton_direction_net/v1"
REQUIRED_KEYS = ("format", "network_config", "n_directions", "state_dict")


class CheckpointError(RuntimeError):
    """A checkpoint that cannot be used: unreadable, incomplete, mismatched or of the wrong model."""


def save_checkpoint(path: str | os.PathLike, model: HaltonDirectionNet, omit: frozenset[str] = frozenset(),
                    **extra) -> Path:
    """Write ``model`` (+ ``extra`` plain-typed entries) to ``path`` via tmp -> rename; the tensors
    named in ``omit`` are left out (a checkpoint over a base, module doc)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"format": FORMAT, "network_config": model.cfg.to_dict(),
            "n_directions": int(model.directions.shape[0]),
            "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items() if k not in omit},
            **extra}
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    torch.save(blob, tmp)
    os.replace(tmp, path)
    return path


def read_checkpoint(path: str | os.PathLike, map_location: str | torch.device = "cpu") -> dict:
    """The validated checkpoint dict (keys and format checked; weights not yet applied)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: no such checkpoint file")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"{path}: not a torch checkpoint (not a zip archive; corrupt or truncated?)")
    with zipfile.ZipFile(path) as z:  # every member's CRC: damaged tensor bytes load silently otherwise
        bad = z.testzip()
    if bad is not None:
        raise CheckpointError(f"{path}: corrupt checkpoint (CRC mismatch in {bad})")
    try:
        blob = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:  # torch raises RuntimeError, UnpicklingError, EOFError, ... on bad files
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise CheckpointError(f"{path}: unreadable checkpoint ({type(e).__name__}: {first})") from e
    if not isinstance(blob, dict):
        raise CheckpointError(f"{path}: expected a checkpoint dict, got {type(blob).__name__}")
    missing = [k for k in REQUIRED_KEYS if k not in blob]
    if missing:
        raise CheckpointError(f"{path}: missing keys {missing}")
    if blob["format"] != FORMAT:
        raise CheckpointError(f"{path}: format {blob['format']!r}, expected {FORMAT!r}")
    return blob


def file_id(path: str | os.PathLike) -> str:
    """First 12 hex digits of a file's SHA-256."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]


def full_state_dict(path: Path, blob: dict) -> dict:
    """``blob``'s state_dict, laid over its base checkpoint's (``base_weights``) where it names one."""
    sd = blob["state_dict"]
    if "base_weights" not in blob or not isinstance(sd, dict):
        return sd
    base = path.parent / str(blob["base_weights"])
    if not base.is_file():
        raise CheckpointError(f"{path}: its base weights {base} are missing")
    if file_id(base) != blob.get("base_sha256"):
        raise CheckpointError(f"{path}: its base weights {base} have changed (SHA-256 "
                              f"{file_id(base)}, expected {blob.get('base_sha256')})")
    base_blob = read_checkpoint(base)
    if "base_weights" in base_blob:
        raise CheckpointError(f"{path}: its base {base} has a base of its own (one level only)")
    return {**base_blob["state_dict"], **sd}


def _config_of(path: Path, blob: dict, expect_arch: str | tuple[str, ...] | None) -> NetworkConfig:
    try:
        cfg = NetworkConfig.from_dict(dict(blob["network_config"]))
    except (TypeError, ValueError) as e:
        raise CheckpointError(f"{path}: invalid network_config ({e})") from e
    allowed = (expect_arch,) if isinstance(expect_arch, str) else expect_arch
    if allowed is not None and cfg.arch not in allowed:
        raise CheckpointError(f"{path}: model type {cfg.arch!r}, expected {' or '.join(allowed)}")
    if int(blob["n_directions"]) != cfg.n_rays:
        raise CheckpointError(f"{path}: n_directions {blob['n_directions']} != network n_rays {cfg.n_rays}")
    return cfg


def load_model(path: str | os.PathLike, expect_arch: str | tuple[str, ...] | None = None,
               map_location: str | torch.device = "cpu") -> tuple[HaltonDirectionNet, NetworkConfig]:
    """``(model in eval mode, its NetworkConfig)``; ``expect_arch`` restricts to one of ``ARCHS``.

    Raises ``CheckpointError`` on a corrupt/truncated file, missing keys, a shape or key mismatch
    between config and weights, or an unexpected model type.
    """
    path = Path(path)
    blob = read_checkpoint(path, map_location)
    cfg = _config_of(path, blob, expect_arch)
    sd = full_state_dict(path, blob)
    if not isinstance(sd, dict) or "directions" not in sd:
        raise CheckpointError(f"{path}: state_dict lacks the 'directions' buffer")
    model = HaltonDirectionNet(cfg, torch.zeros(cfg.n_rays, 3))
    expected = model.state_dict()
    missing = sorted(set(expected) - set(sd))
    unexpected = sorted(set(sd) - set(expected))
    if missing or unexpected:
        raise CheckpointError(f"{path}: state_dict does not match a {cfg.arch} network "
                              f"(missing {missing[:3]}, unexpected {unexpected[:3]})")
    for k, v in expected.items():
        if tuple(sd[k].shape) != tuple(v.shape):
            raise CheckpointError(f"{path}: shape mismatch for {k}: checkpoint {tuple(sd[k].shape)}, "
                                  f"network {tuple(v.shape)}")
    model.load_state_dict(sd)
    return model.to(map_location).eval(), cfg


__all__ = ["ARCHS", "FORMAT", "CheckpointError", "load_model", "read_checkpoint", "save_checkpoint"]
