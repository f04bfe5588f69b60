"""``python -m training.ship CKPT --out planner/weights/NAME.pt``: a checkpoint fit to commit.

Drops the optimizer state (resuming needs the full checkpoint, shipping does not), keeps the
configs, dataset hash, git revision and metrics history, re-validates the result by loading it,
and prints the summary a model card needs. ``--base planner/weights/ffn_mix.pt`` stores only the
tensors that differ from that checkpoint (which must sit in the same folder as ``--out``): a
DAgger RNN ships as its LSTM (2 MB) and names its frozen FFN by file and SHA-256.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import torch

from planner.checkpoint import CheckpointError, file_id, load_model, read_checkpoint, save_checkpoint

DROP = ("optimizer_state",)


def ship(src: Path, dst: Path, base: Path | None = None) -> dict:
    blob = read_checkpoint(src)
    model, cfg = load_model(src)
    extra = {k: v for k, v in blob.items()
             if k not in DROP + ("format", "network_config", "n_directions", "state_dict",
                                 "base_weights", "base_sha256")}
    omit = frozenset()
    if base is not None:  # keep only the tensors that differ from the base's
        if base.resolve().parent != dst.resolve().parent:
            raise CheckpointError(f"{base}: the base must sit in the folder of {dst}")
        extra |= {"base_weights": base.name, "base_sha256": file_id(base)}
        base_sd = read_checkpoint(base)["state_dict"]
        omit = frozenset(k for k, v in model.state_dict().items()
                         if k in base_sd and torch.equal(v, base_sd[k]))
    save_checkpoint(dst, model, omit=omit, **extra)
    reloaded, _ = load_model(dst, expect_arch=cfg.arch)
    if any(not torch.equal(a, b) for a, b in zip(model.state_dict().values(),
                                                 reloaded.state_dict().values(), strict=True)):
        raise CheckpointError(f"{dst}: the shipped weights differ from {src}")
    hist = blob.get("metrics_history") or []
    return {"arch": cfg.arch, "params": sum(p.numel() for p in model.parameters()),
            "bytes": dst.stat().st_size, "last_metrics": hist[-1] if hist else None,
            "dataset_hash": blob.get("dataset_hash"), "git_revision": blob.get("git_revision")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.ship", description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--base", type=Path, help="store only the tensors that differ from this checkpoint")
    a = ap.parse_args(argv)
    try:
        print(json.dumps(ship(a.checkpoint, a.out, a.base), default=str))
    except CheckpointError as e:
        print(f"training.ship: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
