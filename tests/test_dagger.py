"""training.dagger / training.rollouts: the DAgger round trip on a tiny world set."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from planner.checkpoint import load_model, read_checkpoint, save_checkpoint
from planner.networks import HaltonDirectionNet, network_config
from scenes.halton import halton_directions
from training.dagger import DaggerConfig, rnn_from_ffn, run_dagger
from training.rollouts import RolloutConfig, chunk_rollouts

torch.set_num_threads(1)


def test_chunks_split_rollouts_into_padded_sequences():
    def rollout(t):
        return {"rays_m": np.full((t, 4), t, np.float16), "rel_goal_m": np.zeros((t, 3), np.float32),
                "label_dir": np.tile([1.0, 0, 0], (t, 1)).astype(np.float32), "valid": np.arange(t) != 1}
    c = chunk_rollouts([rollout(300), rollout(5)], 128)
    assert c["rays_m"].shape == (3 + 1, 128, 4) and c["mask"].shape == (4, 128)
    assert c["mask"].sum() == 300 - 1 + 5 - 1                     # invalid steps and padding masked
    assert c["mask"][2, 300 - 256:].sum() == 0 and c["mask"][2, :300 - 256].all()
    assert (c["rays_m"][3, :5] == 5).all() and (c["rays_m"][3, 5:] == 0).all()
    with pytest.raises(ValueError):
        chunk_rollouts([], 128)


def test_rnn_from_ffn_freezes_everything_but_the_lstm():
    torch.manual_seed(0)
    ffn = HaltonDirectionNet(network_config("ffn"), halton_directions(1024))
    rnn = rnn_from_ffn(ffn, out_gate_bias=-4.0)
    trainable = {n for n, p in rnn.named_parameters() if p.requires_grad}
    assert trainable and all(n.startswith("lstm.") for n in trainable)
    ffn_sd = ffn.state_dict()
    assert all(torch.equal(v, ffn_sd[k]) for k, v in rnn.state_dict().items() if not k.startswith("lstm."))


@pytest.mark.slow
def test_dagger_round_trip_on_tiny_worlds(tmp_path):
    torch.manual_seed(0)
    ffn = HaltonDirectionNet(network_config("ffn"), halton_directions(1024)).eval()
    init = save_checkpoint(tmp_path / "ffn.pt", ffn)
    cfg = DaggerConfig(init=str(init), out=str(tmp_path / "rnn.pt"), rounds=2, initial_worlds=2,
                       worlds_per_round=1, val_worlds=1, epochs_per_round=1, batch_chunks=4, jobs=1,
                       device="cpu", rollout=RolloutConfig(max_steps=40))
    history = run_dagger(cfg)
    assert [h["round"] for h in history] == [0, 1]
    assert history[1]["rollouts"] == history[0]["rollouts"] + 1 <= 3   # aggregated, never replaced
    for h in history:
        assert h["loss_ratio"] == pytest.approx(h["val_bce_rnn"] / h["val_bce_ffn"])
        assert np.isfinite(h["loss_ratio"]) and h["val_bce_ffn"] > 0
    rnn, net_cfg = load_model(tmp_path / "rnn.pt", expect_arch="rnn")
    assert net_cfg.recurrent and read_checkpoint(tmp_path / "rnn.pt")["round"] == 1
    best = read_checkpoint(tmp_path / "rnn.best.pt")
    assert best["round"] == int(np.argmin([h["val_bce_rnn"] for h in history]))
    sd, ffn_sd = rnn.state_dict(), ffn.state_dict()
    assert all(torch.equal(v, ffn_sd[k]) for k, v in sd.items() if not k.startswith("lstm."))  # frozen
    fresh = rnn_from_ffn(ffn, cfg.out_gate_bias).state_dict()
    assert any(not torch.equal(sd[k], fresh[k]) for k in sd if k.startswith("lstm."))         # trained


def test_world_list_takes_kinds_in_turn_and_keeps_test_seeds_out():
    from training.dagger import world_list
    from training.dataset import DatasetConfig
    from training.worlds import EVAL_SEED_LIMIT
    kinds = ("sphere_box", "planes", "rooms", "corridors", "traps")
    worlds = world_list(DaggerConfig(kinds=kinds), 10, 0)
    assert [w.split(":")[0] for w, _ in worlds] == list(kinds) * 2
    for spec, _ in worlds:
        kind, n, seed = spec.split(":")
        assert int(n) in DatasetConfig().counts(kind)
        if kind in ("rooms", "corridors", "traps"):   # dev/test worlds fly seeds 500 + i, 1000 + i
            assert int(seed) >= EVAL_SEED_LIMIT
    # the paper's default is unchanged: sphere-box and plane worlds in turn, seeds 100_000 + i
    default = world_list(DaggerConfig(), 4, 0)
    assert [w for w, _ in default][1] == f"planes:{default[1][0].split(':')[1]}:100001"
    assert [w.split(":")[0] for w, _ in default] == ["sphere_box", "planes"] * 2
    assert world_list(DaggerConfig(kinds=kinds), 10, 0) == worlds          # deterministic
