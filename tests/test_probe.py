"""``training.probe``: labels against the analytic geodesic of an empty world; CLI errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from planner.checkpoint import load_model
from planner.learned import weights_path
from scenes.scene import load_scene
from training import probe


@pytest.fixture(scope="module")
def empty_world():
    scene = load_scene("sphere_box:0:0")   # walls only: the geodesic is the straight line
    goal = np.array([5.0, 5.0, 5.0])
    return scene, goal, scene.geodesic(goal)


def test_labels_of_an_empty_world_are_the_straight_line(empty_world):
    scene, goal, geo = empty_world
    s = probe.labelled_samples(scene, goal, geo, 64, np.random.default_rng(0))
    assert s.rays_m.shape == (64, 1024) and s.label.shape == (64, 3)
    np.testing.assert_allclose(np.linalg.norm(s.label, axis=1), 1.0, atol=1e-3)
    model, _ = load_model(weights_path("ffn"), expect_arch="ffn")
    err = probe.direction_errors(model.eval(), s)
    assert set(err) == {"top1_deg", "top50_deg", "straight_deg"}
    assert err["straight_deg"].mean() < 3.0        # FMM gradient against the analytic direction
    assert np.all(err["top50_deg"] >= 0) and np.all(err["top50_deg"] <= 180)


def test_summary_pools_mean_and_median():
    out = probe.summary({"a_deg": np.array([1.0, 2.0, 9.0])})
    assert out == {"samples": 3, "a_deg_mean": 4.0, "a_deg_median": 2.0}


def test_cli_prints_one_json_line_and_rejects_bad_input(tmp_path, capsys):
    assert probe.main(["--world", "sphere_box:20:0", "--episodes", "1", "--positions", "16"]) == 0
    rec = json.loads(capsys.readouterr().out.strip())
    assert rec["world"] == "sphere_box:20:0" and rec["samples"] == 16 and rec["weights"]
    assert probe.main(["--world", "no_such_world"]) == 2
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert probe.main(["--world", "sphere_box:20:0", "--weights", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()     # one line per failure
    assert len(err) == 2 and all(line.startswith("training.probe: error: ") for line in err)
    assert "no_such_world" in err[0] and "bad.pt" in err[1]


def test_weights_flag_probes_the_given_checkpoint(capsys):
    """``--weights FILE`` (the flag every planner CLI takes) replaces ``--checkpoint``."""
    argv = ["--world", "sphere_box:20:0", "--episodes", "1", "--positions", "16"]
    assert probe.main([*argv, "--weights", str(weights_path("ffn"))]) == 0
    rec = json.loads(capsys.readouterr().out.strip())
    assert rec["samples"] == 16 and rec["weights"] == ""      # not the shipped weights' id
    with pytest.raises(SystemExit) as e:
        probe.main([*argv, "--checkpoint", str(weights_path("ffn"))])
    assert e.value.code == 2 and "--checkpoint" in capsys.readouterr().err
