"""``python -m training.ship CKPT --out planner/weights/NAME.pt``: a checkpoint fit to commit.

Drops the optimizer state (resuming needs the full checkpoint, shipping does not), keeps the
configs, dataset hash, git revision and metrics history, re-validates the result by loading it,
and prints the summary a model card needs.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planner.checkpoint import CheckpointError, load_model, read_checkpoint, save_checkpoint

DROP = ("optimizer_state",)


def ship(src: Path, dst: Path) -> dict:
    blob = read_checkpoint(src)
    model, cfg = load_model(src)
    extra = {k: v for k, v in blob.items()
             if k not in DROP + ("format", "network_config", "n_directions", "state_dict")}
    save_checkpoint(dst, model, **extra)
    load_model(dst, expect_arch=cfg.arch)
    hist = blob.get("metrics_history") or []
    return {"arch": cfg.arch, "params": sum(p.numel() for p in model.parameters()),
            "bytes": dst.stat().st_size, "last_metrics": hist[-1] if hist else None,
            "dataset_hash": blob.get("dataset_hash"), "git_revision": blob.get("git_revision")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m training.ship", description=__doc__.splitlines()[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    a = ap.parse_args(argv)
    try:
        print(json.dumps(ship(a.checkpoint, a.out), default=str))
    except CheckpointError as e:
        print(f"training.ship: error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
