"""Batched network throughput: FFN/sFFN/RNN queries per second (forward + top-k decode).

    python -m benchmarks.network                                # CPU, the shipped ffn, B = 1 .. 4096
    python -m benchmarks.network --device cuda --sizes 1024 16384 65536 --dtypes float32 bfloat16

Figures only (issue 13's target: >= 100k FFN steps/s on one GPU). One "step" is one query: a
(1024 rays, goal) input row to a decoded goal direction, i.e. what the batch closed loop asks of
the network per episode-step. Inputs are random rays in [0.2, L] m and goals within 10 m (the
throughput does not depend on their values). The RNN carries its LSTM state from call to call.
Timing: ``--reps`` calls after ``--warmup`` calls, synchronised on CUDA; wall time.
"""

from __future__ import annotations

import argparse
import time

import torch

from planner.checkpoint import load_model
from planner.learned import weights_path

NETS = ("ffn", "ffn_mix", "sffn", "rnn")   # shipped weights (planner/weights/<name>.pt)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def queries_per_s(model, batch: int, dtype: torch.dtype, device: torch.device, reps: int, warmup: int,
                  gen: torch.Generator) -> float:
    """Wall-clock queries/s of ``model`` on (batch, 1024) rays; forward and top-k decode each call."""
    L = model.cfg.max_range_m
    rays = (0.2 + (L - 0.2) * torch.rand(batch, model.cfg.n_rays, generator=gen)).to(device, dtype)
    goal = (10.0 * (2 * torch.rand(batch, 3, generator=gen) - 1)).to(device, dtype)
    state = None
    with torch.inference_mode(), torch.autocast(device.type, dtype=dtype, enabled=dtype != torch.float32):
        for i in range(warmup + reps):
            if i == warmup:
                _sync(device)
                t0 = time.perf_counter()
            out = model(rays, goal, state)
            state = out.state
            model.decode(out.logits.float())
        _sync(device)
    return batch * reps / (time.perf_counter() - t0)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.network", description=__doc__.splitlines()[0])
    ap.add_argument("--nets", nargs="+", default=["ffn", "sffn", "rnn"], choices=NETS)
    ap.add_argument("--device", default="cpu", help="torch device: cpu, cuda, cuda:1 ...")
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 64, 1024, 4096])
    ap.add_argument("--dtypes", nargs="+", default=["float32"], choices=["float32", "float16", "bfloat16"])
    ap.add_argument("--reps", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    device = torch.device(a.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else \
        f"cpu, {torch.get_num_threads()} threads"
    print(f"# python -m benchmarks.network  device: {name}  torch {torch.__version__}")
    for net in a.nets:
        model, _ = load_model(weights_path(net))
        model = model.to(device).eval()
        for dt in a.dtypes:
            for b in a.sizes:
                q = queries_per_s(model, b, getattr(torch, dt), device, a.reps, a.warmup,
                                  torch.Generator().manual_seed(a.seed))
                print(f"{net:5s} {dt:9s} B={b:6d}  {q:14,.0f} queries/s  ({1e3 * b / q:8.3f} ms per call)",
                      flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
