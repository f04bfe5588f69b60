"""training.onpolicy: a planner's own flights as dense-dataset shards (DAgger's aggregation for the FFN)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from scenes.constants import RAY_RANGE_M
from scenes.halton import halton_directions
from scenes.mjcf import compile_world
from scenes.scene import load_scene
from training import dataset as ds
from training.onpolicy import OnPolicyConfig, build, kept_steps, shard_name
from training.worlds import hash_int


def test_kept_steps_stride_over_labelled_states_and_cap_evenly():
    valid = np.ones(20, bool)
    valid[4] = False
    assert kept_steps(valid, 4, 100).tolist() == [0, 8, 12, 16]          # step 4 has no label
    assert kept_steps(np.ones(101, bool), 1, 5).tolist() == [0, 25, 50, 75, 100]
    assert kept_steps(np.zeros(10, bool), 2, 5).tolist() == []


def test_config_rejects_an_unknown_planner_and_empty_sizes():
    with pytest.raises(ValueError, match="unknown planner"):
        OnPolicyConfig(planner="no_such_planner")
    with pytest.raises(ValueError, match=">= 1"):
        OnPolicyConfig(stride=0)


def mj_ray_m(model: mujoco.MjModel, origin: np.ndarray, direction: np.ndarray) -> float:
    """MuJoCo's C ``mj_ray`` distance (m) from ``origin`` along unit ``direction``; range if none."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gid = np.zeros(1, np.int32)
    d = mujoco.mj_ray(model, data, origin, direction, None, 1, -1, gid)
    return RAY_RANGE_M if d < 0 or d > RAY_RANGE_M else d


def test_flights_become_shards_whose_rays_are_mj_ray_and_a_rerun_adds_nothing(tmp_path):
    cfg = OnPolicyConfig(worlds=2, kinds=("corridors", "sphere_box"), stride=5, max_states=6, max_steps=40)
    man = build(cfg, tmp_path, jobs=1, progress=False)
    assert man["format"] == ds.FORMAT_V1 and len(man["worlds"]) == 2
    for w in man["worlds"]:                                              # split by world hash
        assert w["split"] == ("val" if hash_int(f"split/{w['key']}") / 2**64 < cfg.val_fraction else "train")
    assert sum(man["flown"].values()) == 2
    dirs = np.asarray(halton_directions(1024), np.float64)
    for w in man["worlds"]:
        with np.load(tmp_path / w["shard"]) as z:
            rays, pos, lab = z["rays"], z["position_m"], z["label_dir"]
            meta = json.loads(str(z["meta"]))
        assert w["shard"] == shard_name(w["key"]) and meta["world"] == w["key"]
        assert 1 <= len(rays) == w["n_samples"] <= 6 and rays.dtype == np.float16
        assert np.allclose(np.linalg.norm(lab, axis=1), 1.0, atol=1e-4)
        model = compile_world(load_scene(w["key"]).world)
        for i in (0, 100, 517, 1023):                  # the shard's d / L against the C ray caster
            expect = mj_ray_m(model, pos[0].astype(np.float64), dirs[i]) / RAY_RANGE_M
            assert float(rays[0, i]) == pytest.approx(expect, abs=2e-3)
    again = build(cfg, tmp_path, jobs=1, progress=False)                 # resumable, deterministic
    assert again["flown"] == {} and again["dataset_hash"] == man["dataset_hash"]
    assert len(ds.load_splits([tmp_path], "val", False).rays) == man["n_samples"]["val"]


def test_config_checks_the_rung_and_its_label_and_matches_the_body_set():
    with pytest.raises(ValueError, match="unknown rung"):
        OnPolicyConfig(rung="no_such_rung")
    with pytest.raises(ValueError, match="needs a rung"):
        OnPolicyConfig(label_inflation_m=0.1)
    net = OnPolicyConfig(rung="full+body+predict+net", label_inflation_m=0.1).data_config()
    assert (net.inflation_m, net.body_radius_m) == (0.1, 0.1)      # the network reads the swept ranges
    plain = OnPolicyConfig(rung="full+body+predict", label_inflation_m=0.1).data_config()
    assert (plain.inflation_m, plain.body_radius_m) == (0.1, 0.0)  # the network reads the sensor's
    point = OnPolicyConfig().manifest_config()             # a point-mass set keeps its earlier hash:
    assert "rung" not in point["onpolicy"] and point["body_radius_m"] == 0.0   # as the manifest was
    assert OnPolicyConfig(rung="full+body+predict+net").manifest_config()["onpolicy"]["rung"]


def sensor_ranges_m(model: mujoco.MjModel, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    return np.array([mj_ray_m(model, origin, d) for d in dirs])


@pytest.mark.parametrize("rung", ["paper", "full+body+predict+net"])
def test_a_rung_rollout_records_what_the_network_was_handed_and_labels_the_true_positions(rung):
    """In the empty 10 m box: the recorded ranges are the C ray caster's from the body's true
    position (swept for the 0.1 m body where the rung hands the network those), the goal offset is
    from the planner's own (noisy, predicted) state, and the geodesic label points at the goal."""
    from planner.sweep import BodyConfig, network_ranges
    from training.rollouts import RolloutConfig, rollout_rung, sample_rollout_episode

    world, seed, cfg = "sphere_box:0:0", 3, RolloutConfig(max_steps=15)
    body = 0.1 if rung.endswith("+net") else 0.0
    r = rollout_rung(world, seed, "ffn_body64", rung, label_inflation_m=body, cfg=cfg)
    scene, start, goal, _ = sample_rollout_episode(world, seed, cfg)
    assert r["rays_m"].shape == (15, 1024) and np.allclose(r["position_m"][0], start, atol=1e-5)
    model, dirs = compile_world(scene.world), np.asarray(halton_directions(1024), np.float64)
    for k in (0, 10):
        pos = r["position_m"][k].astype(np.float64)
        expect = network_ranges(dirs, sensor_ranges_m(model, pos, dirs), BodyConfig(body, True), RAY_RANGE_M)
        assert np.abs(r["rays_m"][k] - expect).max() < 0.01
    offset = np.linalg.norm(r["rel_goal_m"] - (goal - r["position_m"]), axis=1)
    assert offset.max() < (1e-4 if rung == "paper" else 0.3) and (rung == "paper" or offset.max() > 1e-3)
    straight = (goal - r["position_m"]) / np.linalg.norm(goal - r["position_m"], axis=1, keepdims=True)
    angle_deg = np.degrees(np.arccos(np.sum(r["label_dir"] * straight, 1).clip(-1, 1)))
    assert r["valid"].all() and angle_deg.max() < 3
