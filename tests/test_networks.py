"""planner.networks / planner.checkpoint / training.export: architecture, encoding, decoding, I/O."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from planner.checkpoint import CheckpointError, load_model, save_checkpoint
from planner.networks import (
    HaltonDirectionNet,
    LearnedDirection,
    decode_topk,
    encode_goal,
    encode_rays,
    network_config,
    scaled_distance,
)
from scenes.halton import halton_directions
from training.export import export_onnx, parity
from training.export import main as export_main

torch.set_num_threads(1)
L = 10.0


def lin(i: int, o: int) -> int:
    return i * o + o  # weight + bias; LayerNorm(elementwise_affine=False) has no parameters


def chain(widths: list[int]) -> int:
    return sum(lin(a, b) for a, b in zip(widths[:-1], widths[1:], strict=True))


LSTM_256 = 4 * (256 * 256 + 256 * 256 + 256 + 256)
FFN_PARAMS = (chain([1024, 1024, 256, 128, 64]) + chain([4, 32, 64]) + chain([128, 256, 256, 256, 256])
              + chain([256, 256]) + lin(256, 1024))
SFFN_PARAMS = (chain([1024, 512, 128, 64, 64]) + chain([4, 32, 64]) + chain([128, 128, 128, 128, 128])
               + chain([128, 128]) + lin(128, 1024))


def make(arch: str, seed: int = 0) -> HaltonDirectionNet:
    torch.manual_seed(seed)
    return HaltonDirectionNet(network_config(arch), halton_directions(1024)).eval()


def n_params(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


def linear_shapes(m: nn.Module) -> list[tuple[int, int]]:
    return [(x.in_features, x.out_features) for x in m.modules() if isinstance(x, nn.Linear)]


def test_ffn_layers_and_parameter_count():
    net = make("ffn")
    assert n_params(net) == FFN_PARAMS == 1_914_784
    assert linear_shapes(net.ray_encoder) == [(1024, 1024), (1024, 256), (256, 128), (128, 64)]
    assert linear_shapes(net.goal_encoder) == [(4, 32), (32, 64)]
    assert linear_shapes(net.bottleneck_pre) + linear_shapes(net.bottleneck_post) == \
        [(128, 256), (256, 256), (256, 256), (256, 256)]
    assert linear_shapes(net.decoder) == [(256, 256)] and linear_shapes(net.head) == [(256, 1024)]
    norms = [x for x in net.modules() if isinstance(x, nn.LayerNorm)]
    assert len(norms) == 11 and all(not x.elementwise_affine for x in norms)
    assert sum(isinstance(x, nn.LeakyReLU) for x in net.modules()) == 11  # none after the head


def test_sffn_halves_wide_layers_and_rnn_adds_one_lstm():
    assert n_params(make("sffn")) == SFFN_PARAMS
    rnn = make("rnn")
    assert n_params(rnn) == FFN_PARAMS + LSTM_256
    assert (rnn.lstm.input_size, rnn.lstm.hidden_size, rnn.lstm.num_layers) == (256, 256, 1)
    assert len(linear_shapes(rnn.bottleneck_pre)) == 2  # LSTM after the second bottleneck layer


def test_scaled_distance_branches():
    d = torch.tensor([0.0, L, 1e6], dtype=torch.float64)
    assert scaled_distance(d, L).tolist() == pytest.approx([0.0, 0.5, 1.0])
    eps = 1e-6
    below, above = scaled_distance(torch.tensor([L - eps, L + eps], dtype=torch.float64), L)
    assert float(below) == pytest.approx(0.5, abs=1e-6) and float(above) == pytest.approx(0.5, abs=1e-6)
    assert float(scaled_distance(torch.tensor(2 * L), L)) == pytest.approx(1 / (1 + math.exp(-2)))


def test_input_encoding():
    rays = torch.tensor([0.0, 5.0, 10.0, 12.0, float("inf")])
    assert encode_rays(rays, L).tolist() == [0.0, 0.5, 1.0, 1.0, 1.0]
    g = encode_goal(torch.tensor([[0.0, 3.0, 4.0], [0.0, 0.0, 0.0]]), L)
    assert g[0].tolist() == pytest.approx([0.0, 0.6, 0.8, 0.25])
    assert g[1].tolist() == [0.0, 0.0, 0.0, 0.0]


def test_decode_topk_hand_computed():
    dirs = torch.tensor([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [-1.0, 0, 0]])
    logits = torch.log(torch.tensor([[0.5, 0.3, 0.15, 0.05]]))
    direction, probs = decode_topk(logits, dirs, k=2)
    assert probs[0].tolist() == pytest.approx([0.5, 0.3, 0.15, 0.05])
    expected = np.array([0.5, 0.3, 0.0]) / math.hypot(0.5, 0.3)
    assert direction[0].tolist() == pytest.approx(expected.tolist(), abs=1e-6)
    top1, _ = decode_topk(logits, dirs, k=1)
    assert top1[0].tolist() == pytest.approx([1.0, 0.0, 0.0])


def _inputs(b: int, t: int | None = None, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    shape = (b,) if t is None else (b, t)
    return torch.rand(*shape, 1024, generator=g) * 12, (torch.rand(*shape, 3, generator=g) - 0.5) * 30


def test_rnn_with_zero_lstm_equals_ffn_with_same_weights():
    ffn, rnn = make("ffn", 1), make("rnn", 2)
    missing, unexpected = rnn.load_state_dict(ffn.state_dict(), strict=False)
    assert all(k.startswith("lstm.") for k in missing) and not unexpected
    with torch.no_grad():
        for p in rnn.lstm.parameters():
            p.zero_()  # all gates 0.5, candidate 0 -> c = h = 0: LSTM(x) = 0
        rays, goal = _inputs(3, 5)
        out = rnn(rays, goal)
        assert torch.allclose(out.logits, ffn(rays, goal).logits, atol=1e-6)
        assert torch.count_nonzero(out.lstm_influence) == 0


def test_rnn_sequence_equals_carried_single_steps():
    rnn = make("rnn")
    rays, goal = _inputs(2, 4)
    with torch.no_grad():
        seq = rnn(rays, goal)
        state, steps, infl = None, [], []
        for t in range(4):
            o = rnn(rays[:, t], goal[:, t], state)
            state = o.state
            steps.append(o.logits)
            infl.append(o.lstm_influence)
    assert torch.allclose(seq.logits, torch.stack(steps, 1), atol=1e-5)
    assert torch.allclose(seq.lstm_influence, torch.stack(infl, 1), atol=1e-6)
    assert ((seq.lstm_influence > 0) & (seq.lstm_influence < 1)).all()
    assert torch.allclose(seq.state[0], state[0], atol=1e-6)


def test_learned_direction_step_and_reset():
    src = LearnedDirection(make("rnn"))
    rays, goal = _inputs(1, seed=3)
    first = src.step(rays[0].numpy(), goal[0].numpy())
    assert first.direction.shape == (3,) and abs(np.linalg.norm(first.direction) - 1) < 1e-6
    assert first.probs.shape == (1024,) and abs(first.probs.sum() - 1) < 1e-4
    assert 0 < first.lstm_influence < 1
    second = src.step(rays[0].numpy(), goal[0].numpy())
    src.reset()
    again = src.step(rays[0].numpy(), goal[0].numpy())
    assert not np.allclose(second.probs, first.probs) and np.allclose(again.probs, first.probs, atol=1e-7)
    assert LearnedDirection(make("ffn")).step(rays[0].numpy(), goal[0].numpy()).lstm_influence is None


def test_checkpoint_round_trip(tmp_path):
    net = make("rnn")
    path = save_checkpoint(tmp_path / "m.pt", net, epoch=3, metrics_history=[{"val_bce": 0.1}])
    loaded, cfg = load_model(path)
    assert cfg == net.cfg and torch.equal(loaded.directions, net.directions)
    rays, goal = _inputs(2)
    with torch.no_grad():
        assert torch.equal(loaded(rays, goal).logits, net(rays, goal).logits)


def test_corrupt_checkpoints_raise_checkpoint_error(tmp_path):
    good = save_checkpoint(tmp_path / "good.pt", make("ffn"))
    raw = good.read_bytes()
    cases = {"garbage.pt": b"not a checkpoint at all", "truncated.pt": raw[: len(raw) // 2]}
    for name, blob in cases.items():
        (tmp_path / name).write_bytes(blob)
        with pytest.raises(CheckpointError, match=name):
            load_model(tmp_path / name)
    with pytest.raises(CheckpointError, match="no such"):
        load_model(tmp_path / "absent.pt")
    with pytest.raises(CheckpointError, match="model type 'ffn'"):
        load_model(good, expect_arch="rnn")
    sd = torch.load(good, weights_only=True)
    del sd["n_directions"]
    torch.save(sd, tmp_path / "missing.pt")
    with pytest.raises(CheckpointError, match="missing keys"):
        load_model(tmp_path / "missing.pt")


def test_checkpoint_shape_mismatch(tmp_path):
    blob = torch.load(save_checkpoint(tmp_path / "m.pt", make("ffn")), weights_only=True)
    blob["state_dict"]["head.weight"] = torch.zeros(1024, 128)
    torch.save(blob, tmp_path / "shape.pt")
    with pytest.raises(CheckpointError, match="shape mismatch for head.weight"):
        load_model(tmp_path / "shape.pt")
    blob["network_config"]["arch"] = "rnn"   # config says rnn, weights are an ffn's
    blob["state_dict"]["head.weight"] = torch.zeros(1024, 256)
    torch.save(blob, tmp_path / "type.pt")
    with pytest.raises(CheckpointError, match="does not match a rnn network"):
        load_model(tmp_path / "type.pt")


def test_rnn_ships_as_its_lstm_over_its_frozen_ffn(tmp_path):
    """``training.ship --base``: the shipped file holds only the LSTM; loading lays it over the FFN
    and gives the trained RNN tensor for tensor; a missing or changed base is a CheckpointError."""
    from training.dagger import rnn_from_ffn
    from training.ship import main as ship_main
    ffn = make("ffn", seed=1)
    base = save_checkpoint(tmp_path / "ffn_base.pt", ffn)
    rnn = rnn_from_ffn(ffn, out_gate_bias=-4.0)
    with torch.no_grad():
        rnn.lstm.weight_ih_l0.add_(0.01)                      # "trained": the LSTM differs
    full = save_checkpoint(tmp_path / "runs" / "rnn.pt", rnn, round=2)
    out = tmp_path / "rnn_small.pt"
    assert ship_main([str(full), "--out", str(out), "--base", str(base)]) == 0
    blob = torch.load(out, weights_only=True)
    assert sorted(blob["state_dict"]) == sorted(k for k in rnn.state_dict() if k.startswith("lstm."))
    assert blob["base_weights"] == "ffn_base.pt" and blob["round"] == 2
    loaded, cfg = load_model(out, expect_arch="rnn")
    pairs = zip(loaded.state_dict().values(), rnn.state_dict().values(), strict=True)
    assert all(torch.equal(a, b) for a, b in pairs)
    assert out.stat().st_size < full.stat().st_size / 3
    save_checkpoint(base, make("ffn", seed=2))                # the base changed under it
    with pytest.raises(CheckpointError, match="have changed"):
        load_model(out)
    base.unlink()
    with pytest.raises(CheckpointError, match="base weights .* are missing"):
        load_model(out)
    assert ship_main([str(full), "--out", str(out), "--base", str(full)]) == 2   # not beside --out


@pytest.mark.parametrize("arch", ["ffn", "rnn"])
def test_onnx_parity(tmp_path, arch):
    net = make(arch)
    path = export_onnx(net, tmp_path / f"{arch}.onnx")
    diffs = parity(net, path)
    assert max(d.scaled for d in diffs.values()) <= 1e-5, diffs
    assert diffs["probs"].abs <= 1e-6 and diffs["direction"].abs <= 1e-5, diffs
    ckpt = save_checkpoint(tmp_path / f"{arch}.pt", net)
    assert export_main([str(ckpt), "--out", str(tmp_path / "cli.onnx")]) == 0
