"""Supervised training of the FFN / sFFN on the dense dataset (rmp_dl ``model_config/ffn.yml``).

Paper defaults: Adam, lr 1e-3, batch 64, gradient-norm clip 0.2, 300 epochs of 512,000 samples
drawn with replacement from the training set (``Resampler count: 512000``), BCE with logits
against the one-hot Halton label. ``--label geodesic|clearance`` (``training.labels.LabelConfig``,
recorded in the checkpoint's train config) picks the dataset's label array: the paper's geodesic
direction (``label_dir``) or the clearance field's (``label_dir_clearance``, issue 12 §3).

Larger batches: unless ``--lr`` is given, lr = 1e-3 * sqrt(batch / 64), capped at ``lr_max``
(square-root scaling, the rule for Adam-type optimisers of Malladi et al. 2022, "On the SDEs and
Scaling Rules for Adaptive Gradient Algorithms"); samples per epoch stay fixed, so a larger batch
means fewer steps. ``--batch 1024`` -> lr 4e-3.

The whole dataset sits in memory as tensors (on the GPU when it fits), each step gathers a batch
by index: no per-sample Python. Every epoch writes ``--out`` (latest), ``<out>.best.pt`` (lowest
validation BCE) and appends one JSON line to ``<out>.log.jsonl``. ``--resume CKPT`` continues
bit-identically on CPU: the epoch's resampling is seeded by (seed, epoch).
"""

from __future__ import annotations

import argparse
import functools
import json
import math
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import NamedTuple

import torch
from tqdm import tqdm

from planner.checkpoint import load_model, read_checkpoint, save_checkpoint
from planner.networks import HaltonDirectionNet, encode_goal, network_config
from scenes.constants import TOP_K
from scenes.halton import halton_directions
from sim.logs.writer import git_state
from training.dataset import DatasetError, combined_manifest, load_splits
from training.labels import DEFAULT_LABEL, LABEL_KINDS, LabelConfig, angle_deg, bce_loss, label_indices

TRAINABLE = ("ffn", "sffn")


@dataclass(frozen=True)
class TrainConfig:
    model: str = "ffn"                 # 'ffn' | 'sffn'
    data: str = ""                     # dataset directory (manifest.json + shards)
    extra_data: tuple[str, ...] = ()   # further sets read with it (``training.dataset.load_splits``)
    label: LabelConfig = DEFAULT_LABEL  # supervising direction: geodesic (paper) or clearance
    out: str = ""                      # checkpoint path (latest)
    epochs: int = 300                  # paper: 300
    samples_per_epoch: int = 512_000   # dense.yml Resampler count
    batch: int = 64                    # ffn.yml batch_size
    lr: float | None = None            # None: base_lr * sqrt(batch / base_batch), <= lr_max
    base_lr: float = 1e-3              # ffn.yml learning_rate
    base_batch: int = 64
    lr_max: float = 8e-3
    grad_clip_norm: float = 0.2        # gradient-norm clip
    weight_decay: float = 0.0          # ffn.yml weight_decay 0
    top_k: int = TOP_K                 # decoded-direction metric (max_sum50_decoder)
    val_samples: int = 65_536          # fixed validation subset (all if fewer)
    eval_batch: int = 4096
    seed: int = 0
    device: str = "auto"               # 'auto' | 'cpu' | 'cuda'
    threads: int = 0                   # torch CPU threads (0: torch default); 1 on a shared CPU
    init: str = ""                     # checkpoint whose weights start the run (fine-tuning); "" = random

    def __post_init__(self) -> None:
        if self.model not in TRAINABLE:
            raise ValueError(f"--model must be one of {TRAINABLE}, got {self.model!r}")

    @property
    def data_dirs(self) -> list[str]:
        """Every set read: ``data``, then ``extra_data``."""
        return [self.data, *self.extra_data]

    @property
    def resolved_lr(self) -> float:
        if self.lr is not None:
            return self.lr
        return min(self.base_lr * math.sqrt(self.batch / self.base_batch), self.lr_max)

    def to_dict(self) -> dict:
        return asdict(self) | {"resolved_lr": self.resolved_lr}

    @staticmethod
    def from_dict(d: dict) -> TrainConfig:
        names = {f.name for f in fields(TrainConfig)}
        kw = {k: v for k, v in d.items() if k in names}
        kw["extra_data"] = tuple(kw.get("extra_data", ()))
        if isinstance(kw.get("label"), dict):  # asdict form; checkpoints before --label have none
            kw["label"] = LabelConfig(**kw["label"])
        return TrainConfig(**kw)


def resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device cuda requested but CUDA is not available")
    return torch.device(name)


@functools.lru_cache(maxsize=1)
def git_revision() -> str:
    """``<HEAD>`` or ``<HEAD>-dirty`` (``sim.logs.writer.git_state``), 'unknown' outside a checkout."""
    rev, dirty = git_state()
    return rev + ("-dirty" if dirty == "true" else "")


# ---------------------------------------------------------------------------------------------
# Data in memory
# ---------------------------------------------------------------------------------------------

class TensorSplit(NamedTuple):
    """``rays`` (M, n) stored dtype d/L; ``goal_feat`` (M, 4); ``label_idx`` (M,); ``label_dir`` (M, 3)."""

    rays: torch.Tensor
    goal_feat: torch.Tensor
    label_idx: torch.Tensor
    label_dir: torch.Tensor

    def __len__(self) -> int:
        return self.rays.shape[0]

    def nbytes(self) -> int:
        return sum(t.numel() * t.element_size() for t in self)

    def to(self, device: torch.device) -> TensorSplit:
        return TensorSplit(*(t.to(device, non_blocking=True) for t in self))

    def ray_feat(self, idx: torch.Tensor, device: torch.device) -> torch.Tensor:
        r = self.rays[idx].to(device, non_blocking=True)
        return r.float() / 255.0 if r.dtype == torch.uint8 else r.float()

    def batch(self, idx: torch.Tensor, device: torch.device):
        idx = idx.to(self.rays.device)
        return (self.ray_feat(idx, device), self.goal_feat[idx].to(device, non_blocking=True),
                self.label_idx[idx].to(device, non_blocking=True), self.label_dir[idx].to(device))


def tensor_split(data_dirs: list[str], split: str, directions: torch.Tensor, max_range_m: float,
                 progress: bool = True, label: LabelConfig = DEFAULT_LABEL) -> TensorSplit:
    try:
        arr = load_splits(data_dirs, split, progress, label)
    except DatasetError as e:
        raise SystemExit(f"training.train: {e}") from e
    label_dir = torch.from_numpy(arr.label_dir)
    goal_feat = encode_goal(torch.from_numpy(arr.rel_goal_m), max_range_m)
    return TensorSplit(torch.from_numpy(arr.rays), goal_feat, label_indices(label_dir, directions), label_dir)


def manifest_of(cfg: TrainConfig) -> dict:
    """The manifest of ``cfg``'s sets read as one; a bad or missing set exits with one line."""
    try:
        return combined_manifest(cfg.data_dirs)
    except (DatasetError, FileNotFoundError) as e:
        raise SystemExit(f"training.train: {e}") from e


def place(data: TensorSplit, device: torch.device) -> TensorSplit:
    """The split on ``device`` if it fits in (most of) the free GPU memory, else pinned in RAM."""
    if device.type != "cuda":
        return data
    free, _ = torch.cuda.mem_get_info(device)
    if data.nbytes() < 0.7 * free - 2**31:
        return data.to(device)
    return TensorSplit(*(t.pin_memory() for t in data))


# ---------------------------------------------------------------------------------------------
# Training and evaluation
# ---------------------------------------------------------------------------------------------

def epoch_indices(n: int, samples: int, seed: int, epoch: int) -> torch.Tensor:
    """The epoch's sample indices, with replacement, seeded by (seed, epoch)."""
    g = torch.Generator().manual_seed(seed * 1_000_003 + epoch)
    return torch.randint(n, (samples,), generator=g)


def train_epoch(model, opt, data: TensorSplit, cfg: TrainConfig, epoch: int, device, progress=True) -> float:
    model.train()
    idx = epoch_indices(len(data), cfg.samples_per_epoch, cfg.seed, epoch).to(data.rays.device)
    total = torch.zeros((), device=device)
    steps = range(0, len(idx), cfg.batch)
    for i in tqdm(steps, desc=f"epoch {epoch + 1}", unit="step", leave=False, disable=not progress):
        rays, goal, lab, _ = data.batch(idx[i:i + cfg.batch], device)
        loss = bce_loss(model.forward_features(rays, goal).logits, lab)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip_norm)
        opt.step()
        total += loss.detach() * len(lab)
    return float(total) / len(idx)


def val_subset(n: int, cfg: TrainConfig) -> torch.Tensor:
    g = torch.Generator().manual_seed(cfg.seed + 7919)
    return torch.randperm(n, generator=g)[: cfg.val_samples].sort().values


@torch.no_grad()
def evaluate(model: HaltonDirectionNet, data: TensorSplit, idx: torch.Tensor, cfg: TrainConfig,
             device) -> dict:
    """Mean validation BCE and angular errors (deg) to the label direction: the argmax direction,
    the top-k decoded one, the label's Halton quantisation and the straight-line goal direction."""
    model.eval()
    sums = torch.zeros(5, dtype=torch.float64, device=device)
    for i in range(0, len(idx), cfg.eval_batch):
        rays, goal, lab, lab_dir = data.batch(idx[i:i + cfg.eval_batch], device)
        logits = model.forward_features(rays, goal).logits
        top1 = model.directions[logits.argmax(-1)]
        decoded, _ = model.decode(logits, cfg.top_k)
        quant = model.directions[lab]
        sums += torch.stack([bce_loss(logits, lab) * len(lab), angle_deg(top1, lab_dir).sum(),
                             angle_deg(decoded, lab_dir).sum(), angle_deg(quant, lab_dir).sum(),
                             angle_deg(goal[:, :3], lab_dir).sum()]).double()
    m = (sums / max(len(idx), 1)).tolist()
    return {"val_bce": m[0], "val_top1_deg": m[1], f"val_top{cfg.top_k}_deg": m[2], "label_quant_deg": m[3],
            "straight_line_deg": m[4]}


# ---------------------------------------------------------------------------------------------
# Run
# ---------------------------------------------------------------------------------------------

class RunState(NamedTuple):
    model: HaltonDirectionNet
    opt: torch.optim.Optimizer
    start_epoch: int
    history: list


def _optimizer(model, cfg: TrainConfig) -> torch.optim.Optimizer:
    fused = model.directions.device.type == "cuda"
    return torch.optim.Adam(model.parameters(), lr=cfg.resolved_lr, weight_decay=cfg.weight_decay,
                            fused=fused)


def init_run(cfg: TrainConfig, n_rays: int, device, resume: dict | None) -> RunState:
    torch.manual_seed(cfg.seed)
    net_cfg = network_config(cfg.model, n_rays=n_rays, top_k=cfg.top_k)
    model = HaltonDirectionNet(net_cfg, halton_directions(n_rays)).to(device)
    opt = _optimizer(model, cfg)
    if resume is None:
        if cfg.init:  # fine-tune: the weights of another run, a fresh optimizer and history
            model.load_state_dict(load_model(cfg.init, expect_arch=cfg.model)[0].state_dict())
        return RunState(model, opt, 0, [])
    model.load_state_dict(resume["state_dict"])
    opt.load_state_dict(resume["optimizer_state"])
    return RunState(model, opt, int(resume["epoch"]), list(resume["metrics_history"]))


def _save(path: Path, st: RunState, cfg: TrainConfig, man: dict, epoch: int, history: list) -> None:
    save_checkpoint(path, st.model, train_config=cfg.to_dict(), dataset_config=man["config"],
                    dataset_hash=man["dataset_hash"], git_revision=git_revision(), epoch=epoch,
                    optimizer_state=st.opt.state_dict(), halton_n=int(st.model.directions.shape[0]),
                    metrics_history=history)


def fit(cfg: TrainConfig, resume: dict | None = None, progress: bool = True) -> list[dict]:
    """Train per ``cfg`` (continuing ``resume`` if given); returns the metrics history."""
    device = resolve_device(cfg.device)
    if cfg.threads > 0:
        torch.set_num_threads(cfg.threads)
    if device.type == "cuda":
        torch.set_float32_matmul_precision("high")
    man = manifest_of(cfg)
    if resume is not None and resume["dataset_hash"] != man["dataset_hash"]:
        raise SystemExit(f"--resume: checkpoint dataset {resume['dataset_hash']} != {cfg.data} "
                         f"({man['dataset_hash']})")
    n_rays, L = man["config"]["n_rays"], man["config"]["max_range_m"]
    st = init_run(cfg, n_rays, device, resume)
    dirs = st.model.directions.cpu()
    train = place(tensor_split(cfg.data_dirs, "train", dirs, L, progress, cfg.label), device)
    val = place(tensor_split(cfg.data_dirs, "val", dirs, L, progress, cfg.label), device)
    if len(train) == 0 or len(val) == 0:
        raise SystemExit(f"{' + '.join(cfg.data_dirs)}: empty split "
                         f"(train {len(train)}, val {len(val)} samples)")
    vidx = val_subset(len(val), cfg)
    print(f"train {len(train)} / val {len(val)} samples on {device}, label {cfg.label.kind} "
          f"({cfg.label.array}), lr {cfg.resolved_lr:g}, "
          f"batch {cfg.batch}, {cfg.samples_per_epoch} samples/epoch")
    return _epochs(cfg, st, train, val, vidx, man, device, progress)


def _epochs(cfg, st: RunState, train, val, vidx, man, device, progress) -> list[dict]:
    out = Path(cfg.out)
    history = st.history
    if not history:  # epoch 0: the untrained model, the baseline of every curve
        history = [{"epoch": 0, **evaluate(st.model, val, vidx, cfg, device)}]
        _log(out, history[0], cfg, fresh=True)
    best = min((h["val_bce"] for h in history), default=math.inf)
    for epoch in range(st.start_epoch, cfg.epochs):
        t0 = time.perf_counter()
        loss = train_epoch(st.model, st.opt, train, cfg, epoch, device, progress)
        dt = time.perf_counter() - t0
        rec = {"epoch": epoch + 1, "train_bce": loss, **evaluate(st.model, val, vidx, cfg, device),
               "train_samples_per_s": cfg.samples_per_epoch / dt}
        history = history + [rec]
        _save(out, st, cfg, man, epoch + 1, history)
        if rec["val_bce"] < best:
            best = rec["val_bce"]
            _save(out.with_suffix(".best.pt"), st, cfg, man, epoch + 1, history)
        _log(out, rec, cfg)
    return history


def _log(out: Path, rec: dict, cfg: TrainConfig, fresh: bool = False) -> None:
    """Append ``rec`` to ``<out>.log.jsonl`` (a new run starts the file) and print it as one line."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with open(out.with_suffix(".log.jsonl"), "w" if fresh else "a") as f:
        f.write(json.dumps(rec) + "\n")
    k = cfg.top_k
    train = f"train_bce {rec['train_bce']:.5f} " if "train_bce" in rec else ""
    speed = f" ({rec['train_samples_per_s']:.0f} samples/s)" if "train_samples_per_s" in rec else ""
    print(f"epoch {rec['epoch']}/{cfg.epochs} {train}val_bce {rec['val_bce']:.5f} "
          f"top1 {rec['val_top1_deg']:.1f} deg top{k} {rec[f'val_top{k}_deg']:.1f} deg{speed}", flush=True)


def parse_args(argv=None) -> argparse.Namespace:
    d = TrainConfig()
    p = argparse.ArgumentParser(prog="python -m training.train", description=__doc__.split("\n")[0])
    p.add_argument("--model", choices=TRAINABLE, default=d.model)
    p.add_argument("--data", nargs="+", help="dataset directory (from python -m training.dataset); "
                   "more directories (e.g. python -m training.onpolicy flights) are read with it")
    p.add_argument("--label", choices=LABEL_KINDS, default=d.label.kind,
                   help="supervising direction: the geodesic field's (paper) or the clearance field's")
    p.add_argument("--out", default="", help="checkpoint path (.pt; required unless --score)")
    p.add_argument("--epochs", type=int, default=None, help=f"default {d.epochs}")
    p.add_argument("--samples-per-epoch", type=int, default=d.samples_per_epoch)
    p.add_argument("--batch", type=int, default=d.batch)
    p.add_argument("--lr", type=float, default=None, help="default 1e-3 * sqrt(batch / 64), <= lr_max")
    p.add_argument("--grad-clip", type=float, default=d.grad_clip_norm)
    p.add_argument("--val-samples", type=int, default=d.val_samples)
    p.add_argument("--seed", type=int, default=d.seed)
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default=d.device)
    p.add_argument("--threads", type=int, default=d.threads, help="torch CPU threads (0: default)")
    p.add_argument("--resume", default=None, help="checkpoint to continue (its config is kept; "
                   "--epochs, --out, --data and --device may change)")
    p.add_argument("--init", default="", help="start from this checkpoint's weights (fine-tuning)")
    p.add_argument("--score", default="", metavar="CKPT", help="print CKPT's validation metrics on "
                   "--data's validation split (--val-samples of it) instead of training")
    p.add_argument("--no-progress", action="store_true")
    a = p.parse_args(argv)
    if not a.out and not a.score:
        p.error("--out is required (unless --score)")
    return a


def config_from_args(a: argparse.Namespace) -> tuple[TrainConfig, dict | None]:
    if a.resume:
        ck = read_checkpoint(a.resume)
        cfg = TrainConfig.from_dict(ck["train_config"])
        over = {"out": a.out, "device": a.device, "threads": a.threads} | (
            {"data": a.data[0], "extra_data": tuple(a.data[1:])} if a.data else {})
        return replace(cfg, epochs=a.epochs or cfg.epochs, **over), ck
    if not a.data:
        raise SystemExit("--data is required (unless --resume)")
    return TrainConfig(model=a.model, data=a.data[0], extra_data=tuple(a.data[1:]),
                       label=LabelConfig(a.label), out=a.out, epochs=a.epochs or TrainConfig.epochs,
                       samples_per_epoch=a.samples_per_epoch, batch=a.batch, lr=a.lr,
                       grad_clip_norm=a.grad_clip, val_samples=a.val_samples, seed=a.seed,
                       device=a.device, threads=a.threads, init=a.init), None


def score(ckpt: str, cfg: TrainConfig, progress: bool = True) -> dict:
    """``evaluate``'s validation metrics of checkpoint ``ckpt`` (an FFN or sFFN) on the validation
    split of ``cfg``'s sets (``cfg.val_samples`` of them, the subset training draws)."""
    device = resolve_device(cfg.device)
    model, _ = load_model(ckpt, expect_arch=TRAINABLE)
    man = manifest_of(cfg)
    val = tensor_split(cfg.data_dirs, "val", model.directions.cpu(),
                       man["config"]["max_range_m"], progress, cfg.label)
    return {"checkpoint": ckpt, "dataset_hash": man["dataset_hash"], "val_total": len(val),
            **evaluate(model.to(device), val, val_subset(len(val), cfg), cfg, device)}


def main(argv=None) -> int:
    a = parse_args(argv)
    if a.score:
        cfg, _ = config_from_args(a)
        print(json.dumps(score(a.score, cfg, progress=not a.no_progress)))
        return 0
    cfg, resume = config_from_args(a)
    hist = fit(cfg, resume, progress=not a.no_progress)
    if hist:
        print("final:", json.dumps({k: round(v, 5) for k, v in hist[-1].items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
