"""Export a checkpoint to ONNX and verify it against PyTorch with onnxruntime.

Graphs (batch dimension B dynamic; inputs in raw units, the encoding is inside the graph):

- FFN / sFFN: ``rays_m`` (B, n), ``rel_goal_m`` (B, 3) -> ``logits`` (B, n), ``probs`` (B, n),
  ``direction`` (B, 3) (top-k decoded, k = the checkpoint's ``top_k``);
- RNN (one step): the same inputs plus ``h``, ``c`` (1, B, H) -> the same outputs plus
  ``lstm_influence`` (B,), ``h_out``, ``c_out`` (1, B, H). Feed zeros at the start of an episode.

The CLI prints the largest absolute difference between PyTorch and onnxruntime of every output on
random inputs (some rays beyond range / missing) and exits 1 if one exceeds ``--tol`` (1e-5).
Probabilities, directions, LSTM state and influence are O(1) and held to the absolute bound; the
logits of a trained net reach |x| ~ 15, where float32 round-off over 12 layers alone differs by
~1e-5 between the two runtimes (onnxruntime ~1.2e-5, torch ~3e-6 from a float64 reference), so
they are held to it relative to max(1, max |logit|).
"""

from __future__ import annotations

import argparse
import json
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np
import onnx
import onnxruntime as ort
import torch
from torch import nn

from planner.checkpoint import CheckpointError, load_model
from planner.networks import HaltonDirectionNet

OPSET = 17  # LayerNormalization is native from opset 17


class FfnGraph(nn.Module):
    def __init__(self, net: HaltonDirectionNet):
        super().__init__()
        self.net = net

    def forward(self, rays_m, rel_goal_m):
        logits = self.net(rays_m, rel_goal_m).logits
        direction, probs = self.net.decode(logits)
        return logits, probs, direction


class RnnStepGraph(nn.Module):
    def __init__(self, net: HaltonDirectionNet):
        super().__init__()
        self.net = net

    def forward(self, rays_m, rel_goal_m, h, c):
        out = self.net(rays_m, rel_goal_m, (h, c))
        direction, probs = self.net.decode(out.logits)
        return out.logits, probs, direction, out.lstm_influence, out.state[0], out.state[1]


def _io_names(recurrent: bool) -> tuple[list[str], list[str]]:
    ins, outs = ["rays_m", "rel_goal_m"], ["logits", "probs", "direction"]
    if recurrent:
        return ins + ["h", "c"], outs + ["lstm_influence", "h_out", "c_out"]
    return ins, outs


def example_inputs(net: HaltonDirectionNet, batch: int, seed: int = 0) -> tuple[torch.Tensor, ...]:
    """Random rays in [0, 1.2 L] m (some inf = no hit), goals up to 3 L away, random LSTM state."""
    g = torch.Generator().manual_seed(seed)
    cfg = net.cfg
    rays = torch.rand(batch, cfg.n_rays, generator=g) * 1.2 * cfg.max_range_m
    rays[:, ::97] = float("inf")
    goal = (torch.rand(batch, 3, generator=g) - 0.5) * 6 * cfg.max_range_m
    if not cfg.recurrent:
        return rays, goal
    h = torch.randn(1, batch, cfg.lstm_hidden, generator=g) * 0.5
    return rays, goal, h, torch.randn(1, batch, cfg.lstm_hidden, generator=g) * 0.5


def export_onnx(net: HaltonDirectionNet, path: str | Path, batch: int = 4) -> Path:
    """Write the ONNX graph of ``net`` (see the module docstring) to ``path``."""
    net = net.eval()
    graph = RnnStepGraph(net) if net.cfg.recurrent else FfnGraph(net)
    ins, outs = _io_names(net.cfg.recurrent)
    axes = {n: {0: "batch"} for n in ins + outs}
    for n in ("h", "c", "h_out", "c_out"):
        if n in axes:
            axes[n] = {1: "batch"}
    path = Path(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the legacy exporter's deprecation / LSTM batch notes
        torch.onnx.export(graph, example_inputs(net, batch), str(path), input_names=ins,
                          output_names=outs, dynamic_axes=axes, opset_version=OPSET, dynamo=False)
    model = onnx.load(str(path))
    onnx.checker.check_model(model)
    onnx.helper.set_model_props(model, {"network_config": json.dumps(net.cfg.to_dict()),
                                        "inputs": ",".join(ins), "outputs": ",".join(outs)})
    onnx.save(model, str(path))
    return path


class Diff(NamedTuple):
    """``abs``: max |torch - onnxruntime| of one output; ``scale``: max(1, max |torch|)."""

    abs: float
    scale: float

    @property
    def scaled(self) -> float:
        return self.abs / self.scale


def parity(net: HaltonDirectionNet, path: str | Path, batch: int = 8, seed: int = 1) -> dict[str, Diff]:
    """Per-output differences torch vs onnxruntime on ``example_inputs`` (another batch than export)."""
    graph = RnnStepGraph(net) if net.cfg.recurrent else FfnGraph(net)
    x = example_inputs(net, batch, seed)
    with torch.no_grad():
        ref = [t.numpy() for t in graph(*x)]
    ins, outs = _io_names(net.cfg.recurrent)
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    got = sess.run(outs, {n: t.numpy() for n, t in zip(ins, x, strict=True)})
    return {n: Diff(float(np.max(np.abs(r - o))), max(1.0, float(np.max(np.abs(r)))))
            for n, r, o in zip(outs, ref, got, strict=True)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m training.export", description=__doc__.split("\n")[0])
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True, help="ONNX file to write")
    p.add_argument("--tol", type=float, default=1e-5, help="largest allowed max abs diff")
    a = p.parse_args(argv)
    try:
        net, cfg = load_model(a.checkpoint)
    except CheckpointError as e:
        raise SystemExit(str(e)) from e
    export_onnx(net, a.out)
    diffs = parity(net, a.out)
    print(f"exported {cfg.arch} to {a.out}; max abs diff vs torch "
          f"{max(d.abs for d in diffs.values()):.3g}: "
          + ", ".join(f"{k} {d.abs:.2g}" + (f" (|x| <= {d.scale:.3g})" if d.scale > 1 else "")
                      for k, d in diffs.items()))
    worst = max(d.scaled for d in diffs.values())
    if not worst <= a.tol:
        print(f"FAIL: diff {worst:.3g} > tol {a.tol:g} (absolute; relative for outputs beyond 1)")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
