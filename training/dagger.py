"""``python -m training.dagger --init ffn.pt --out rnn.pt``: the RNN by DAgger (Meijer et al., Sec. IV-C).

Two stages, as the paper and rmp_dl ``rnn.yml``:

1. load the trained FFN, insert the residual LSTM, freeze every non-LSTM weight;
2. DAgger: roll out the current model in closed loop (point mass) in generated worlds with start and
   goal at least 7 m apart and a 0.5 m ESDF margin, label every visited state with the geodesic
   direction (privileged map), keep whole rollouts as sequences in chunks of 128 steps, aggregate
   with all earlier rounds and train only the LSTM (lr 1e-3, weight decay 5e-9, gradient clip 1e-4).
   Round 0 is rolled out by the FFN, every later round by the current RNN.

The logged metric is the paper's: validation BCE of the RNN / validation BCE of the reference FFN
on the DAgger validation rollouts; below 1.0 means the memory helps. ``--out`` holds the last
round, ``<out>.best.pt`` the round of lowest validation BCE (at small scale the LSTM overfits the
aggregated rollouts within a few rounds, so the last round is not always the one to ship).

Chunks start from a zero LSTM state (truncated back-propagation); closed-loop inference resets the
state once per episode. The LSTM's output-gate bias starts at -4 so that x + LSTM(x) starts close to
the frozen FFN rather than perturbing it.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from planner.checkpoint import CheckpointError, load_model, save_checkpoint
from planner.learned import limit_threads
from planner.networks import HaltonDirectionNet, LearnedDirection, network_config
from scenes.generators import PAPER_KINDS
from training.labels import bce_loss, label_indices
from training.rollouts import RolloutConfig, chunk_rollouts, rollout_world
from training.worlds import ALL_KINDS, rollout_worlds


@dataclass(frozen=True)
class DaggerConfig:
    init: str = ""                      # trained FFN checkpoint
    out: str = ""                       # RNN checkpoint written after every round
    rounds: int = 6                     # paper: new rollouts every epoch
    initial_worlds: int = 32            # round 0, rolled out by the FFN
    worlds_per_round: int = 16
    val_worlds: int = 8                 # validation rollouts (FFN-driven, fixed)
    epochs_per_round: int = 2
    batch_chunks: int = 16
    lr: float = 1e-3                    # rnn.yml learning_rate
    weight_decay: float = 5e-9          # rnn.yml weight_decay
    grad_clip_norm: float = 1e-4        # rnn.yml gradient clip
    out_gate_bias: float = -4.0         # LSTM output gate starts nearly closed (see module doc)
    seed: int = 0
    jobs: int = max(os.cpu_count() or 1, 1)
    device: str = "auto"
    rollout: RolloutConfig = RolloutConfig()
    kinds: tuple[str, ...] = PAPER_KINDS  # world kinds, taken in turn; the paper's: sphere_box, planes


def rnn_from_ffn(ffn: HaltonDirectionNet, out_gate_bias: float) -> HaltonDirectionNet:
    """An RNN whose non-LSTM weights are the FFN's (frozen) and whose LSTM alone trains."""
    cfg = network_config("rnn", **{k: getattr(ffn.cfg, k) for k in
                                   ("n_rays", "max_range_m", "ray_layers", "goal_layers", "bottleneck_layers",
                                    "decoder_layers", "lstm_after", "leaky_slope", "top_k")},
                         lstm_hidden=ffn.cfg.bottleneck_layers[ffn.cfg.lstm_after - 1])
    rnn = HaltonDirectionNet(cfg, ffn.directions)
    missing, unexpected = rnn.load_state_dict(ffn.state_dict(), strict=False)
    if unexpected or any(not k.startswith("lstm.") for k in missing):
        raise CheckpointError(f"FFN weights do not fit the RNN (missing {missing}, unexpected {unexpected})")
    for name, p in rnn.named_parameters():
        p.requires_grad_(name.startswith("lstm."))
    h = cfg.lstm_hidden
    with torch.no_grad():  # PyTorch gate order: input, forget, cell, output
        for bias in (rnn.lstm.bias_ih_l0, rnn.lstm.bias_hh_l0):
            bias[3 * h:] = out_gate_bias / 2
    return rnn


def _rollout_job(job: tuple) -> dict | None:
    """Worker: one rollout with the model at ``ckpt``; None if no valid episode in that world."""
    ckpt, world, seed, cfg = job
    limit_threads(1)   # one process per core: no intra-op threads
    model, _ = load_model(ckpt)
    return rollout_world(world, seed, LearnedDirection(model), cfg)


def collect(ckpt: Path, worlds: list[tuple[str, int]], cfg: DaggerConfig, desc: str) -> list[dict]:
    """Roll out the model at ``ckpt`` in every (world spec, seed), in parallel."""
    jobs = [(str(ckpt), w, s, cfg.rollout) for w, s in worlds]
    ctx = mp.get_context("spawn")
    with ctx.Pool(min(cfg.jobs, len(jobs))) as pool:
        out = list(tqdm(pool.imap(_rollout_job, jobs), total=len(jobs), desc=desc, unit="rollout"))
    return [r for r in out if r is not None]


class Chunks:
    """Sequence chunks as tensors: ``rays`` (N, T, n) metres, ``goal`` (N, T, 3), ``idx`` (N, T), ``mask``."""

    def __init__(self, rollouts: list[dict], directions: torch.Tensor, chunk_len: int):
        c = chunk_rollouts(rollouts, chunk_len)
        self.rays = torch.from_numpy(c["rays_m"].astype(np.float32))
        self.goal = torch.from_numpy(c["rel_goal_m"])
        self.mask = torch.from_numpy(c["mask"])
        flat = torch.from_numpy(c["label_dir"]).reshape(-1, 3)
        self.idx = label_indices(flat, directions).reshape(self.mask.shape)

    def __len__(self) -> int:
        return self.rays.shape[0]


def masked_bce(model: HaltonDirectionNet, ch: Chunks, sel: torch.Tensor, device) -> torch.Tensor:
    """Mean BCE over the valid steps of chunks ``sel``; sequences for the RNN, steps for an FFN."""
    rays, goal = ch.rays[sel].to(device), ch.goal[sel].to(device)
    idx, mask = ch.idx[sel].to(device), ch.mask[sel].to(device)
    if model.cfg.recurrent:
        logits = model(rays, goal).logits
    else:
        logits = model(rays.flatten(0, 1), goal.flatten(0, 1)).logits.reshape(*rays.shape[:2], -1)
    return bce_loss(logits[mask], idx[mask])


@torch.no_grad()
def evaluate_bce(model: HaltonDirectionNet, ch: Chunks, device, batch: int = 32) -> float:
    model.eval()
    total, count = 0.0, 0
    for s in range(0, len(ch), batch):
        sel = torch.arange(s, min(s + batch, len(ch)))
        n = int(ch.mask[sel].sum())
        if n:
            total += float(masked_bce(model, ch, sel, device)) * n
            count += n
    return total / max(count, 1)


def train_round(model, opt, ch: Chunks, cfg: DaggerConfig, gen: torch.Generator, device) -> float:
    model.train()
    losses = []
    for _ in range(cfg.epochs_per_round):
        perm = torch.randperm(len(ch), generator=gen)
        for s in range(0, len(ch), cfg.batch_chunks):
            loss = masked_bce(model, ch, perm[s:s + cfg.batch_chunks], device)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            trained = [p for p in model.parameters() if p.requires_grad]
            torch.nn.utils.clip_grad_norm_(trained, cfg.grad_clip_norm)
            opt.step()
            losses.append(loss.item())
    return float(np.mean(losses)) if losses else float("nan")


def world_list(cfg: DaggerConfig, count: int, offset: int) -> list[tuple[str, int]]:
    """DAgger's rollout worlds: ``training.worlds.rollout_worlds`` over ``cfg.kinds``."""
    return rollout_worlds(cfg.kinds, cfg.seed, count, offset)


def run_dagger(cfg: DaggerConfig) -> list[dict]:
    device = torch.device("cuda" if cfg.device == "auto" and torch.cuda.is_available()
                          else ("cpu" if cfg.device == "auto" else cfg.device))
    ffn, _ = load_model(cfg.init, expect_arch=("ffn", "sffn"))
    rnn = rnn_from_ffn(ffn, cfg.out_gate_bias)
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(out, rnn, dagger_config=_plain(cfg), round=-1)
    val = Chunks(collect(Path(cfg.init), world_list(cfg, cfg.val_worlds, 900_000), cfg, "val rollouts (ffn)"),
                 rnn.directions, cfg.rollout.chunk_len)
    ffn_val = evaluate_bce(ffn.to(device), val, device)
    rollouts = collect(Path(cfg.init), world_list(cfg, cfg.initial_worlds, 0), cfg, "round 0 rollouts (ffn)")
    opt = torch.optim.Adam([p for p in rnn.parameters() if p.requires_grad], lr=cfg.lr,
                           weight_decay=cfg.weight_decay)
    gen, history = torch.Generator().manual_seed(cfg.seed), []
    rnn.to(device)
    for r in range(cfg.rounds):
        if r > 0:
            new = world_list(cfg, cfg.worlds_per_round, 1000 * r)
            rollouts += collect(out, new, cfg, f"round {r} rollouts (rnn)")
        chunks = Chunks(rollouts, rnn.directions, cfg.rollout.chunk_len)
        train_loss = train_round(rnn, opt, chunks, cfg, gen, device)
        rnn_val = evaluate_bce(rnn, val, device)
        rec = {"round": r, "rollouts": len(rollouts), "train_bce": train_loss, "val_bce_rnn": rnn_val,
               "val_bce_ffn": ffn_val, "loss_ratio": rnn_val / ffn_val}
        history.append(rec)
        print(json.dumps(rec), flush=True)
        meta = dict(dagger_config=_plain(cfg), round=r, metrics_history=history,
                    init_checkpoint=str(cfg.init))
        save_checkpoint(out, rnn.cpu(), **meta)
        if rnn_val <= min(h["val_bce_rnn"] for h in history):   # model selection on validation
            save_checkpoint(out.with_suffix(".best.pt"), rnn, **meta)
        rnn.to(device)
    return history


def _plain(cfg: DaggerConfig) -> dict:
    return json.loads(json.dumps(asdict(cfg)))


def main(argv: list[str] | None = None) -> int:
    d = DaggerConfig()
    ap = argparse.ArgumentParser(prog="python -m training.dagger", description=__doc__.splitlines()[0])
    ap.add_argument("--init", required=True, help="trained FFN checkpoint")
    ap.add_argument("--out", required=True, help="RNN checkpoint to write")
    for name in ("rounds", "initial_worlds", "worlds_per_round", "val_worlds", "epochs_per_round",
                 "batch_chunks", "seed", "jobs"):
        ap.add_argument(f"--{name.replace('_', '-')}", type=int, default=getattr(d, name))
    ap.add_argument("--max-steps", type=int, default=d.rollout.max_steps)
    ap.add_argument("--lr", type=float, default=d.lr)
    ap.add_argument("--device", default=d.device)
    ap.add_argument("--kinds", nargs="+", default=list(d.kinds), choices=ALL_KINDS,
                    help="world kinds of the rollouts, taken in turn (default: the paper's)")
    a = ap.parse_args(argv)
    cfg = DaggerConfig(init=a.init, out=a.out, rounds=a.rounds, initial_worlds=a.initial_worlds,
                       worlds_per_round=a.worlds_per_round, val_worlds=a.val_worlds,
                       epochs_per_round=a.epochs_per_round, batch_chunks=a.batch_chunks, lr=a.lr,
                       seed=a.seed, jobs=a.jobs, device=a.device, kinds=tuple(a.kinds),
                       rollout=RolloutConfig(max_steps=a.max_steps))
    try:
        history = run_dagger(cfg)
    except CheckpointError as e:
        print(f"training.dagger: error: {e}", file=sys.stderr)
        return 2
    print("final:", json.dumps(history[-1]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
