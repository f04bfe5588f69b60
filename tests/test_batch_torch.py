"""The batch loop's torch plan (sim.eval.batch_torch, ``--rmp torch``) against the NumPy kernels (which
tests/test_batch.py holds to the per-episode policies bit for bit) and against ``sim.loop``: each
kernel in float64 on the CPU, then whole sphere_box:120 episodes (baseline, ffn, rnn)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from planner.npnet import decode_topk_one
from planner.policies import DEFAULT_GOAL, DEFAULT_OBSTACLE, EXPERT_OBSTACLE
from planner.rmp import DEFAULT_RMP
from sim import evaluate
from sim.configtree import ConfigError
from sim.eval import runner
from sim.eval.batch import run_batch
from sim.eval.batch_numpy import goal_batch, obstacle_batch, resolve_batch, straight_line_batch
from sim.eval.batch_torch import (
    decode_topk_torch,
    finalize_torch,
    goal_torch,
    obstacle_torch,
    resolve_torch,
    straight_line_torch,
)
from sim.eval.flight import build_planner, episode_of
from sim.sensing.rays import DEFAULT_SENSOR, finalize
from tests.test_batch import EPISODES, TIMING, _cfg, _goal_case, _loop, _readings, _rows, _same_episodes

TIGHT = {"rtol": 1e-11, "atol": 1e-12}   # float64 sums in another order


def _t(a: np.ndarray) -> torch.Tensor:
    return torch.tensor(a, dtype=torch.float64)


@pytest.mark.parametrize("cfg", [DEFAULT_OBSTACLE, EXPERT_OBSTACLE])
def test_obstacle_torch_is_the_numpy_kernel(cfg):
    dirs, dist, vel = _readings(np.random.default_rng(1), 6, 1024)
    Af, A = obstacle_batch(dirs, dist, vel, cfg, 10.0)
    tAf, tA = obstacle_torch(_t(dirs), _t(dist), _t(vel), cfg, 10.0)
    assert np.abs(Af).max() > 1.0                       # rays within the cut-off: the RMPs are not zero
    np.testing.assert_allclose(tAf.numpy(), Af, **TIGHT)
    np.testing.assert_allclose(tA.numpy(), A, **TIGHT)


def test_obstacle_torch_rejects_nan_ranges():
    dirs, dist, vel = _readings(np.random.default_rng(3), 2, 64)
    dist[1, 5] = np.nan
    with pytest.raises(ValueError, match="NaN or negative"):
        obstacle_torch(_t(dirs), _t(dist), _t(vel), DEFAULT_OBSTACLE, 10.0)


def test_goal_line_and_resolve_torch_are_the_numpy_kernels():
    dirs, dist, vel, pos, goal = _goal_case(np.random.default_rng(2))
    y = straight_line_batch(pos, goal)
    np.testing.assert_allclose(straight_line_torch(_t(pos), _t(goal)).numpy(), y, **TIGHT)
    assert (y[0] == 0).all()
    y[2] = 0.0                                         # an undefined direction: pure damping
    f = goal_batch(pos, vel, goal, y, DEFAULT_GOAL)
    got = goal_torch(_t(pos), _t(vel), _t(goal), _t(y), DEFAULT_GOAL).numpy()
    np.testing.assert_allclose(got, f, **TIGHT)
    Af, A = obstacle_batch(dirs, dist, vel, DEFAULT_OBSTACLE, 10.0)
    accel = resolve_batch(Af, A, f, DEFAULT_RMP.rtol, DEFAULT_RMP.atol)
    got = resolve_torch(_t(Af), _t(A), _t(f), DEFAULT_RMP.rtol, DEFAULT_RMP.atol).numpy()
    np.testing.assert_allclose(got, accel, rtol=1e-10, atol=1e-10)


def test_decode_topk_torch_is_decode_topk_one():
    rng = np.random.default_rng(4)
    dirs = _readings(rng, 1, 1024)[0].astype(np.float32).astype(np.float64)
    logits = rng.normal(0, 3, (5, 1024)).astype(np.float32)
    got = decode_topk_torch(torch.as_tensor(logits), _t(dirs), 16).numpy()
    for b in range(5):
        np.testing.assert_allclose(got[b], decode_topk_one(logits[b], dirs, 16)[0], rtol=0, atol=1e-6)
    assert np.abs(got[0] - got[1]).max() > 0.1          # the rows decode to different directions


# ------------------------------------------------------------------------------ whole episodes


@pytest.fixture(scope="module")
def episodes(scene_cache):
    cfg = _cfg("baseline")
    return [episode_of(replace(cfg, episode=i)) for i in EPISODES]


@pytest.mark.parametrize("planner, atol", [("baseline", 1e-9), ("ffn", 1e-5), ("rnn", 1e-5)])
def test_torch_plan_flies_the_loops_episodes(episodes, planner, atol):
    """Outcomes and step counts as ``sim.loop``'s; positions to ``atol`` m (the networks' float32
    roundings differ between a batched and a batch-1 forward, as in tests/test_batch.py)."""
    cfg = _cfg(planner, ("loop.max_steps", "280"))
    loop = _loop(cfg, episodes)
    batch = run_batch(cfg, episodes, build_planner(cfg.planner), rmp="torch")
    if planner == "baseline":
        _same_episodes(loop, batch, atol)
        return
    for a, b in zip(loop, batch, strict=True):
        assert (b.outcome, b.steps) == (a.outcome, a.steps)
        np.testing.assert_allclose(b.positions_m, a.positions_m, rtol=0, atol=atol)
    assert ("lstm_influence" in batch[0].series) == (planner == "rnn")


@pytest.mark.parametrize("planner, extra, match", [
    ("expert", (), "straight line or a top-k network"),
    ("baseline", (("planner.body.radius_m", "0.1"),), "point robot"),
    ("baseline", (("planner.body.lead_s", "0.15"),), "a lead"),
])
def test_torch_plan_refuses_what_it_does_not_port(episodes, planner, extra, match):
    cfg = _cfg(planner, *extra)
    with pytest.raises(ConfigError, match=match):
        run_batch(cfg, episodes[:1], rmp="torch")


def test_unknown_plan_backend_is_refused(episodes):
    with pytest.raises(ConfigError, match="unknown plan backend"):
        run_batch(_cfg("baseline"), episodes[:1], rmp="jax")


def test_evaluate_rmp_torch_writes_the_loop_rows(tmp_path):
    argv = ["--world", "sphere_box:120", "--set", "world.field.voxel_m=0.2", "--planner", "baseline",
            "--max-steps", "60", "--jobs", "1", "--backend", "batch", "--batch-size", "2", "--rmp", "torch",
            "--runs", "2", "--out", str(tmp_path / "t.csv")]
    assert evaluate.main(argv) == 0
    rows = sorted(_rows(tmp_path / "t.csv"), key=lambda r: int(r["episode"]))
    cfg = _cfg("baseline", ("loop.max_steps", "60"))
    for got, want in zip(rows, [runner.run_one(cfg, i) for i in range(2)], strict=True):
        assert {k: v for k, v in got.items() if k not in TIMING} == \
            {k: str(v) for k, v in want.items() if k not in TIMING}


@pytest.mark.parametrize("extra, match", [
    (["--planner", "expert", "--backend", "batch"], "straight line or a top-k network"),
    (["--planner", "baseline"], "--backend batch"),
])
def test_evaluate_rmp_torch_refusals_are_one_line(tmp_path, capsys, extra, match):
    argv = ["--world", "sphere_box:120", "--rmp", "torch", "--runs", "1", *extra,
            "--out", str(tmp_path / "r.csv")]
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and match in err[0]
    assert not (tmp_path / "r.csv").exists()


@pytest.mark.parametrize("cfg", [DEFAULT_SENSOR,
                                 replace(DEFAULT_SENSOR, min_range_m=0.3, robot_radius_m=0.1)])
def test_finalize_torch_is_finalize(cfg):
    rng = np.random.default_rng(5)
    raw = np.where(rng.random((4, 256)) < 0.2, -1.0, rng.uniform(0.0, 14.0, (4, 256)))
    want = finalize(raw, cfg)[0]
    assert (want == cfg.max_range_m).any() and (want < cfg.max_range_m).any()
    np.testing.assert_array_equal(finalize_torch(torch.tensor(raw), cfg).numpy(), want)
    with pytest.raises(ValueError, match="on the host"):
        finalize_torch(torch.tensor(raw), replace(cfg, noise_std=0.1))
