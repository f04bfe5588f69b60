"""training.labels / training.dataset / training.train: labels, dataset tool, training, resume."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from planner.checkpoint import load_model, read_checkpoint
from scenes.halton import halton_directions
from training import dataset as ds
from training.labels import angle_deg, bce_loss, label_indices
from training.train import TrainConfig, fit

torch.set_num_threads(1)
HALTON = torch.from_numpy(np.array(halton_directions(1024), dtype=np.float32))


def test_labels_pick_the_matching_halton_direction():
    idx = torch.tensor([0, 5, 100, 1023])
    assert label_indices(HALTON[idx], HALTON).tolist() == idx.tolist()
    g = torch.Generator().manual_seed(0)
    nudged = HALTON[idx] + 1e-3 * torch.randn(4, 3, generator=g)
    assert label_indices(nudged / nudged.norm(dim=1, keepdim=True), HALTON).tolist() == idx.tolist()
    assert label_indices(torch.tensor([[0.0, 0.0, 1.0]]), HALTON).tolist() == [0]  # ray 0 is +z


def test_bce_matches_the_formula_and_angles():
    logits = torch.randn(3, 1024, generator=torch.Generator().manual_seed(1))
    idx = torch.tensor([1, 2, 3])
    y = torch.zeros(3, 1024)
    y[torch.arange(3), idx] = 1
    s = torch.sigmoid(logits)
    manual = -(y * torch.log(s) + (1 - y) * torch.log(1 - s)).mean()
    assert float(bce_loss(logits, idx)) == pytest.approx(float(manual), rel=1e-5)
    a = angle_deg(torch.tensor([[1.0, 0, 0], [1.0, 0, 0]]), torch.tensor([[0, 2.0, 0], [-1.0, 0, 0]]))
    assert a.tolist() == pytest.approx([90.0, 180.0])


def test_lr_scaling_rule():
    assert TrainConfig().resolved_lr == pytest.approx(1e-3)
    assert TrainConfig(batch=1024).resolved_lr == pytest.approx(4e-3)   # sqrt(1024 / 64) = 4
    assert TrainConfig(batch=65536).resolved_lr == pytest.approx(8e-3)  # capped at lr_max
    assert TrainConfig(batch=1024, lr=2e-4).resolved_lr == 2e-4


# ------------------------------------------------------------------------ synthetic dataset

def synthetic_dataset(out, worlds: int = 4, per_world: int = 256, clearance: bool = False):
    """Shards in the real format whose label is the straight goal direction (learnable); with
    ``clearance`` also a clearance label (its opposite), else shards as built before that label."""
    cfg = ds.DatasetConfig(seeds=worlds, kinds=("sphere_box",), sphere_box_counts=(1,),
                           samples_per_world=per_world, val_fraction=0.0)
    jobs = ds.world_jobs(cfg)
    out.mkdir(parents=True, exist_ok=True)
    for j in jobs:
        rng = np.random.default_rng(j.seed)
        rel = rng.normal(size=(per_world, 3)) * 4
        arrays = {"rays": ds.quantise_rays(rng.uniform(0, 12, (per_world, 1024)), cfg),
                  "rel_goal_m": rel.astype(np.float32),
                  "label_dir": (rel / np.linalg.norm(rel, axis=1, keepdims=True)).astype(np.float32),
                  "position_m": np.zeros((per_world, 3), np.float32), "goal_m": np.zeros(3)}
        if clearance:
            arrays["label_dir_clearance"] = -arrays["label_dir"]
        ds.write_shard(out / j.shard, arrays, {"key": j.key, "status": "ok"})
    return ds.write_manifest(out, cfg, jobs)


def _cfg(tmp_path, **kw) -> TrainConfig:
    base = dict(model="ffn", data=str(tmp_path / "data"), out=str(tmp_path / "m.pt"), epochs=4,
                samples_per_epoch=2048, batch=64, val_samples=512, device="cpu", threads=1)
    return TrainConfig(**(base | kw))


def test_training_lowers_validation_loss_and_checkpoints(tmp_path):
    man = synthetic_dataset(tmp_path / "data")
    assert sum(w["split"] == "val" for w in man["worlds"]) == 1  # tiny-set fallback holds one out
    hist = fit(_cfg(tmp_path, epochs=3, samples_per_epoch=1024), progress=False)
    assert hist[0]["epoch"] == 0 and "train_bce" not in hist[0]  # the untrained baseline
    assert hist[-1]["val_bce"] < 0.05 * hist[0]["val_bce"]
    assert hist[-1]["train_bce"] < 0.2 * hist[1]["train_bce"]
    ck = read_checkpoint(tmp_path / "m.pt")
    for key in ("train_config", "dataset_config", "dataset_hash", "git_revision", "epoch",
                "optimizer_state", "halton_n", "metrics_history"):
        assert key in ck, key
    assert ck["dataset_hash"] == man["dataset_hash"] and ck["epoch"] == 3 and ck["halton_n"] == 1024
    model, cfg = load_model(tmp_path / "m.pt", expect_arch="ffn")
    assert cfg.arch == "ffn" and torch.equal(model.directions, HALTON)
    assert (tmp_path / "m.best.pt").is_file()
    assert len((tmp_path / "m.log.jsonl").read_text().splitlines()) == 4


def test_label_clearance_trains_on_its_array(tmp_path, capsys):
    from training.labels import LabelConfig
    from training.train import tensor_split

    synthetic_dataset(tmp_path / "data", worlds=2, per_world=64, clearance=True)
    geo = tensor_split(str(tmp_path / "data"), "train", HALTON, 10.0, progress=False)
    cl = tensor_split(str(tmp_path / "data"), "train", HALTON, 10.0, False, LabelConfig("clearance"))
    assert torch.equal(cl.label_dir, -geo.label_dir)
    fit(_cfg(tmp_path, epochs=1, samples_per_epoch=128, label=LabelConfig("clearance")), progress=False)
    assert "label clearance (label_dir_clearance)" in capsys.readouterr().out
    tc = read_checkpoint(tmp_path / "m.pt")["train_config"]
    assert tc["label"] == {"kind": "clearance"}
    assert TrainConfig.from_dict(tc).label == LabelConfig("clearance")


def test_label_clearance_on_an_older_set_is_a_one_line_error(tmp_path):
    from training.labels import LabelConfig

    synthetic_dataset(tmp_path / "data", worlds=2, per_world=64)  # shards without the clearance label
    with pytest.raises(SystemExit, match="no 'label_dir_clearance' array") as e:
        fit(_cfg(tmp_path, label=LabelConfig("clearance")), progress=False)
    assert "\n" not in str(e.value)
    man = json.loads((tmp_path / "data" / ds.MANIFEST).read_text())
    (tmp_path / "data" / ds.MANIFEST).write_text(json.dumps(man | {"format": ds.FORMAT_V1}))
    with pytest.raises(ds.DatasetError, match="format v1 has no 'label_dir_clearance'"):
        ds.load_split(tmp_path / "data", "train", False, LabelConfig("clearance"))
    assert len(ds.load_split(tmp_path / "data", "train", False).label_dir) == 64  # geodesic still reads


def test_resume_continues_identically(tmp_path):
    synthetic_dataset(tmp_path / "data", worlds=2, per_world=64)
    full = fit(_cfg(tmp_path, epochs=2, samples_per_epoch=256, out=str(tmp_path / "full.pt")), progress=False)
    fit(_cfg(tmp_path, epochs=1, samples_per_epoch=256, out=str(tmp_path / "half.pt")), progress=False)
    resumed = fit(_cfg(tmp_path, epochs=2, samples_per_epoch=256, out=str(tmp_path / "res.pt")),
                  resume=read_checkpoint(tmp_path / "half.pt"), progress=False)
    def untimed(hist):
        return [{k: v for k, v in h.items() if k != "train_samples_per_s"} for h in hist]
    assert untimed(resumed) == untimed(full)
    a, b = (read_checkpoint(tmp_path / p)["state_dict"] for p in ("full.pt", "res.pt"))
    assert all(torch.equal(a[k], b[k]) for k in a)


# ------------------------------------------------------------------------ real dataset tool

def _arrays(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_dataset_tool_is_deterministic_and_resumable(tmp_path, capsys):
    out = tmp_path / "dense"
    argv = ["--out", str(out), "--seeds", "2", "--kinds", "sphere_box", "--sphere-box-counts", "10",
            "--samples-per-world", "32", "--jobs", "2", "--no-progress"]
    assert ds.main(argv) == 0
    man = json.loads((out / ds.MANIFEST).read_text())
    assert man["complete"] and [w["n_samples"] for w in man["worlds"]] == [32, 32]
    assert "samples/s" in capsys.readouterr().out
    first, second = (out / w["shard"] for w in man["worlds"])
    before, mtime = _arrays(first), second.stat().st_mtime_ns
    z = _arrays(second)
    assert z["rays"].dtype == np.float16 and z["rays"].shape == (32, 1024)
    assert np.allclose(np.linalg.norm(z["label_dir"], axis=1), 1, atol=1e-5)
    assert np.allclose(np.linalg.norm(z["label_dir_clearance"], axis=1), 1, atol=1e-5)
    first.unlink()
    assert ds.main(argv[:-3] + ["--jobs", "1", "--no-progress"]) == 0
    assert "built 1 worlds (1 already present)" in capsys.readouterr().out
    after = _arrays(first)
    assert before.keys() == after.keys()
    assert [k for k in before if not np.array_equal(before[k], after[k])] == []
    assert second.stat().st_mtime_ns == mtime
    assert json.loads((out / ds.MANIFEST).read_text())["dataset_hash"] == man["dataset_hash"]


def test_sets_read_together_concatenate_and_must_share_rays(tmp_path):
    from training.train import tensor_split

    a = synthetic_dataset(tmp_path / "a", worlds=2, per_world=64)
    b = synthetic_dataset(tmp_path / "b", worlds=3, per_world=32)
    one, two = ds.load_split(tmp_path / "a", "train"), ds.load_split(tmp_path / "b", "train", False)
    both = ds.load_splits([tmp_path / "a", tmp_path / "b"], "train", False)
    assert len(both.rays) == len(one.rays) + len(two.rays) == 64 + 2 * 32
    assert np.array_equal(both.label_dir, np.concatenate([one.label_dir, two.label_dir]))
    man = ds.combined_manifest([tmp_path / "a", tmp_path / "b"])
    assert man["dataset_hash"] not in (a["dataset_hash"], b["dataset_hash"])
    assert [p["dataset_hash"] for p in man["parts"]] == [a["dataset_hash"], b["dataset_hash"]]
    assert ds.combined_manifest(tmp_path / "a")["dataset_hash"] == a["dataset_hash"]   # one set: its own
    val = tensor_split([str(tmp_path / "a"), str(tmp_path / "b")], "val", HALTON, 10.0, False)
    assert len(val) == 64 + 32
    fit(_cfg(tmp_path, data=str(tmp_path / "a"), extra_data=(str(tmp_path / "b"),), epochs=1,
             samples_per_epoch=128), progress=False)
    ck = read_checkpoint(tmp_path / "m.pt")
    assert ck["dataset_hash"] == man["dataset_hash"]
    assert list(ck["train_config"]["extra_data"]) == [str(tmp_path / "b")]
    m = json.loads((tmp_path / "b" / ds.MANIFEST).read_text())
    m["config"]["ray_dtype"] = "uint8"
    (tmp_path / "b" / ds.MANIFEST).write_text(json.dumps(m))
    with pytest.raises(ds.DatasetError, match="ray_dtype differ"):
        ds.combined_manifest([tmp_path / "a", tmp_path / "b"])
    with pytest.raises(SystemExit, match="ray_dtype differ"):
        fit(_cfg(tmp_path, data=str(tmp_path / "a"), extra_data=(str(tmp_path / "b"),)), progress=False)


def test_score_reports_the_validation_metrics_training_logged(tmp_path, capsys):
    from training.train import main

    synthetic_dataset(tmp_path / "data", worlds=2, per_world=64)
    hist = fit(_cfg(tmp_path, epochs=1, samples_per_epoch=128), progress=False)
    capsys.readouterr()
    assert main(["--score", str(tmp_path / "m.pt"), "--data", str(tmp_path / "data"), "--val-samples", "512",
                 "--device", "cpu", "--no-progress"]) == 0
    got = json.loads(capsys.readouterr().out)
    for key in ("val_bce", "val_top1_deg", "val_top50_deg"):
        assert got[key] == pytest.approx(hist[-1][key], rel=1e-5), key
    with pytest.raises(SystemExit):
        main(["--data", str(tmp_path / "data")])           # neither --out nor --score


def test_body_radius_rays_are_the_swept_sphere_ranges_and_keep_old_hashes():
    """``DatasetConfig.body_radius_m``: the stored rays are the ranges a sphere of that radius can
    travel (``planner.sweep``), analytically d - R - r towards a lone sphere; 0 keeps old hashes."""
    from planner.sweep import swept_sphere_ranges
    from scenes.mjcf import compile_world
    from scenes.world import Sphere, World
    from sim.sensing.rays import RaySensor, SensorConfig
    from training.worlds import world_rays

    world = World("lone", (0.0, 0.0, 0.0), (10.0, 10.0, 10.0), (Sphere((5.0, 5.0, 5.0), 1.0),))
    model, pos = compile_world(world), np.array([[2.0, 5.0, 5.0], [5.0, 2.5, 5.0]])
    point, body = ds.DatasetConfig(), ds.DatasetConfig(body_radius_m=0.1)
    raw, swept = world_rays(model, pos, point), world_rays(model, pos, body)
    dirs = RaySensor(model, SensorConfig()).read(pos[0]).dirs
    assert np.array_equal(swept[0], swept_sphere_ranges(dirs, raw[0], 0.1, point.max_range_m))
    hit = raw < point.max_range_m   # the body touches a hit point by the time its centre is r short of it
    assert np.all(swept[hit] <= raw[hit] - 0.1 + 1e-9) and np.all(swept <= raw + 1e-12)
    # the nearest obstacle point of the inflated sphere lies at (centre distance) - R - r
    np.testing.assert_allclose(swept.min(axis=1), [3.0 - 1.0 - 0.1, 2.5 - 1.0 - 0.1], atol=0.02)
    assert "body_radius_m" not in point.to_dict() and body.to_dict()["body_radius_m"] == 0.1


def test_a_body_aware_set_counts_the_inflated_shell_as_occupied():
    """Reachable fraction of a lone sphere's walled world: every free cell reaches the goal, but under
    the point's rule the inflation's shell counts as unreachable free space (analytic volumes)."""
    from scenes.fields import compute_esdf, compute_geodesic, reachable_fraction
    from scenes.world import Sphere, World
    from training.worlds import _reachable

    world = World("lone", (0.0, 0.0, 0.0), (4.0, 4.0, 4.0), (Sphere((2.0, 2.0, 2.0), 0.8),))
    cfg = ds.DatasetConfig(inflation_m=0.2, body_radius_m=0.2)
    esdf = compute_esdf(world, cfg.field)
    geo = compute_geodesic(esdf, np.array([0.5, 0.5, 0.5]), cfg.field)
    assert _reachable(esdf, geo, cfg) == pytest.approx(1.0, abs=1e-3)
    def free_m3(grow_m):  # the world's walls bound it too: the cube shrunk, the ball grown
        return (4.0 - 2 * grow_m) ** 3 - 4 / 3 * np.pi * (0.8 + grow_m) ** 3
    closure = cfg.field.surface_closure_vox * cfg.field.voxel_m
    expected = free_m3(closure + 0.2) / free_m3(closure)   # 0.670: the shell is a third of it
    assert reachable_fraction(esdf, geo) == pytest.approx(expected, abs=0.01)
    assert _reachable(esdf, geo, ds.DatasetConfig(inflation_m=0.2)) == reachable_fraction(esdf, geo)
