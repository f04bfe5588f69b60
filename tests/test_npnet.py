"""planner.npnet: the NumPy batch-1 query path equals the PyTorch network it was copied from."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from planner.networks import HaltonDirectionNet, LearnedDirection, network_config
from planner.npnet import NumpyEnsemble, NumpyNet, centred_layers, decode_topk_one, kth_largest, run_stack
from scenes.halton import halton_directions

torch.set_num_threads(1)


def make(arch: str, seed: int = 0) -> HaltonDirectionNet:
    torch.manual_seed(seed)
    net = HaltonDirectionNet(network_config(arch), halton_directions(1024)).eval()
    with torch.no_grad():  # non-trivial biases, so that folding the LayerNorm mean is exercised
        for name, p in net.named_parameters():
            if name.endswith("bias"):
                p.uniform_(-0.5, 0.5)
    return net


def inputs(t: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    rays = rng.uniform(0.0, 12.0, (t, 1024)).astype(np.float32)
    rays[:, :7] = [np.inf, np.nan, 0.0, 10.0, 25.0, -1.0, 3.0]    # misses, NaN, clipping
    goal = rng.uniform(-15.0, 15.0, (t, 3)).astype(np.float32)     # both branches of D(d, L)
    goal[0] = [0.0, 0.0, 0.0]                                      # at the goal: zero unit vector
    return rays, goal


def test_centred_stack_equals_linear_layernorm_leakyrelu():
    net = make("ffn")
    x = torch.rand(1, 1024)
    with torch.no_grad():
        ref = net.ray_encoder(x)[0].numpy()
    got = run_stack(x[0].numpy(), centred_layers(net.ray_encoder), np.float32(net.cfg.leaky_slope))
    np.testing.assert_allclose(got, ref, atol=2e-5)


@pytest.mark.parametrize("arch", ["ffn", "sffn", "rnn"])
def test_numpy_net_matches_torch_over_a_sequence(arch):
    net, rays, goal = make(arch), *inputs(6)
    fast = NumpyNet(net)
    with torch.no_grad():
        ref = net(torch.from_numpy(rays)[None], torch.from_numpy(goal)[None]) if net.cfg.recurrent \
            else net(torch.from_numpy(rays), torch.from_numpy(goal))
    logits = ref.logits[0] if net.cfg.recurrent else ref.logits
    state = None
    for t in range(len(rays)):
        out = fast.step(rays[t], goal[t], state)
        state = out.state
        np.testing.assert_allclose(out.logits, logits[t].numpy(), atol=1e-4, rtol=1e-4)
        direction, probs = fast.decode(out.logits, 50)
        ref_dir, ref_probs = net.decode(logits[t:t + 1], 50)
        np.testing.assert_allclose(probs, ref_probs[0].numpy(), atol=1e-6)
        np.testing.assert_allclose(direction, ref_dir[0].numpy(), atol=1e-5)
        if net.cfg.recurrent:
            assert out.lstm_influence == pytest.approx(float(ref.lstm_influence[0, t]), abs=1e-5)
        else:
            assert out.state is None and out.lstm_influence is None
    if net.cfg.recurrent:
        np.testing.assert_allclose(state.h, ref.state[0][0, 0].numpy(), atol=1e-5)
        np.testing.assert_allclose(state.c, ref.state[1][0, 0].numpy(), atol=1e-5)


def test_learned_direction_engines_agree_and_reject_unknown():
    net, (rays, goal) = make("rnn", 3), inputs(4, seed=1)
    a, b = LearnedDirection(net, engine="numpy"), LearnedDirection(net, engine="torch")
    for t in range(4):
        sa, sb = a.step(rays[t], goal[t]), b.step(rays[t], goal[t])
        np.testing.assert_allclose(sa.direction, sb.direction, atol=1e-5)
        assert sa.lstm_influence == pytest.approx(sb.lstm_influence, abs=1e-5)
    with pytest.raises(ValueError, match="engine"):
        LearnedDirection(net, engine="tensorrt")


def test_ensemble_is_the_mean_of_its_members_softmax():
    """Oracle: the two PyTorch networks' softmax, averaged; a network mixed with itself is itself."""
    a, b, (rays, goal) = make("ffn", 1), make("ffn", 2), inputs(3, seed=2)
    ens, alone = NumpyEnsemble((a, b)), NumpyEnsemble((a, a))
    with torch.no_grad():
        pa = torch.softmax(a(torch.from_numpy(rays), torch.from_numpy(goal)).logits, -1).numpy()
        pb = torch.softmax(b(torch.from_numpy(rays), torch.from_numpy(goal)).logits, -1).numpy()
    for t in range(3):
        direction, probs = ens.decode(ens.step(rays[t], goal[t]).logits, 50)
        np.testing.assert_allclose(probs, (pa[t] + pb[t]) / 2, atol=1e-6)
        top = np.argsort(-probs)[:50]
        ref = (probs[top, None] * a.directions.numpy()[top]).sum(0)
        np.testing.assert_allclose(direction, ref / np.linalg.norm(ref), atol=1e-5)
        _, self_mix = alone.decode(alone.step(rays[t], goal[t]).logits, 50)
        np.testing.assert_allclose(self_mix, pa[t], atol=1e-6)
    planner = LearnedDirection(a, members=(b,))
    np.testing.assert_allclose(planner.step(rays[1], goal[1]).probs, (pa[1] + pb[1]) / 2, atol=1e-6)
    assert planner.memory_bytes() == NumpyNet(a).weight_bytes() + NumpyNet(b).weight_bytes()


def test_ensemble_rejects_mismatched_members():
    a = make("ffn")
    with pytest.raises(ValueError, match="at least two"):
        NumpyEnsemble((a,))
    with pytest.raises(ValueError, match="feed-forward"):
        NumpyEnsemble((a, make("rnn")))
    shuffled = HaltonDirectionNet(network_config("ffn"), halton_directions(1024)[::-1].copy()).eval()
    with pytest.raises(ValueError, match="Halton output directions"):
        NumpyEnsemble((a, shuffled))
    with pytest.raises(ValueError, match="numpy engine"):
        LearnedDirection(a, engine="torch", members=(make("ffn", 1),))


def test_decode_topk_hand_case_with_ties():
    """Softmax of (0, ln 2, ln 2, ln 2, ln 4) is (1, 2, 2, 2, 4) / 11. Top 3: index 4 and the two
    lowest of the tied 1, 2, 3; direction ∝ 4/11·e_z + 2/11·e_x + 2/11·e_y."""
    logits = np.log(np.array([1.0, 2.0, 2.0, 2.0, 4.0], np.float32))
    dirs = np.array([[0, 0, -1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 1]], np.float64)
    d, probs = decode_topk_one(logits, dirs, 3)
    np.testing.assert_allclose(probs, np.array([1, 2, 2, 2, 4]) / 11, rtol=1e-6)
    np.testing.assert_allclose(d, np.array([2.0, 2.0, 4.0]) / np.sqrt(24.0), rtol=1e-6)
    d5, _ = decode_topk_one(logits, dirs, 5)  # all five: the x components cancel
    np.testing.assert_allclose(d5, np.array([0.0, 2.0, 3.0]) / np.sqrt(13.0), rtol=1e-6, atol=1e-7)


def test_kth_largest_against_sort_with_ties():
    rng = np.random.default_rng(0)
    for _ in range(500):
        n = int(rng.integers(1, 80))
        x = rng.integers(0, 12, n).astype(np.float32)  # many ties
        k = int(rng.integers(1, n + 1))
        assert kth_largest(x, k) == np.sort(x)[n - k]
    x = rng.random(1024).astype(np.float32)
    assert kth_largest(x, 50) == np.partition(x, 1024 - 50)[1024 - 50]
