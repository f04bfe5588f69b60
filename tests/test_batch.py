"""The lockstep batch loop (sim.eval.batch) against the per-episode loop (sim.loop): its batched kernels
against the per-episode kernels, whole episodes (outcome, steps, positions) and the CSV rows of
``sim.evaluate --backend batch``."""

from __future__ import annotations

import copy
import csv
from dataclasses import replace

import numpy as np
import pytest
import torch

from planner.decoding import DEFAULT_STALL, DEFAULT_TRAIL, StallConfig
from planner.networks import DirectionStep, HaltonDirectionNet, LearnedDirection, network_config
from planner.npnet import NumpyEnsemble, decode_topk_one
from planner.policies import (
    DEFAULT_GOAL,
    DEFAULT_OBSTACLE,
    EXPERT_OBSTACLE,
    StraightLineDirection,
    goal_policy,
    raycast_obstacle_policy,
)
from planner.reactive import RmpPlanner
from planner.registry import make_planner
from planner.rmp import DEFAULT_RMP, resolve_with_identity
from planner.sweep import BodyConfig
from scenes.halton import halton_directions
from sim import evaluate
from sim.config import resolve_config
from sim.configtree import ConfigError
from sim.eval import runner
from sim.eval.batch import Lockstep, run_batch
from sim.eval.batch_numpy import (
    NetworkDirections,
    goal_batch,
    obstacle_batch,
    resolve_batch,
    straight_line_batch,
)
from sim.eval.flight import episode_of, fly

WORLD = ("world.spec", "sphere_box:120")
COARSE = ("world.field.voxel_m", "0.2")    # a coarser ESDF/geodesic grid: cheap worlds for the test
EPISODES = (0, 4, 9, 11)                   # a timeout and three successes within 280 steps


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    return scene_cache


def _readings(rng: np.random.Generator, b: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Halton rays (n, 3), distances (b, n) m with misses at 10 m, contacts at 0 and the cut-off 2.4 m,
    velocities (b, 3) m/s."""
    dist = np.where(rng.random((b, n)) < 0.3, 10.0, rng.uniform(0.0, 4.0, (b, n)))
    dist[:, :3] = (0.0, 2.4, 10.0)
    return halton_directions(n), dist, rng.normal(0.0, 1.5, (b, 3))


@pytest.mark.parametrize("cfg", [DEFAULT_OBSTACLE, EXPERT_OBSTACLE])
def test_obstacle_batch_is_the_kernel_row_by_row(cfg):
    dirs, dist, vel = _readings(np.random.default_rng(1), 6, 1024)
    Af, A = obstacle_batch(dirs, dist, vel, cfg, 10.0)
    for b in range(len(dist)):
        ob = raycast_obstacle_policy(dirs, dist[b], vel[b], cfg, 10.0)
        np.testing.assert_array_equal(Af[b], ob.Af)
        np.testing.assert_array_equal(A[b], ob.A)


def _goal_case(rng: np.random.Generator):
    """``_readings`` of 8 x 256 rays, and positions and goals (8, 3) m: row 0 at its goal, row 1
    within ``direct_radius_m`` of it."""
    dirs, dist, vel = _readings(rng, 8, 256)
    pos, goal = rng.uniform(0, 10, (8, 3)), rng.uniform(0, 10, (8, 3))
    goal[0], goal[1] = pos[0], pos[1] + 0.1
    return dirs, dist, vel, pos, goal


def test_goal_and_resolve_batch_are_the_kernels_row_by_row():
    dirs, dist, vel, pos, goal = _goal_case(np.random.default_rng(2))
    y = straight_line_batch(pos, goal)
    y[2] = 0.0                                         # an undefined direction: pure damping
    Af, A = obstacle_batch(dirs, dist, vel, DEFAULT_OBSTACLE, 10.0)
    f = goal_batch(pos, vel, goal, y, DEFAULT_GOAL)
    accel = resolve_batch(Af, A, f, DEFAULT_RMP.rtol, DEFAULT_RMP.atol)
    line = StraightLineDirection()
    for b in range(8):
        ref_y = y[b] if b == 2 else line.direction(_Obs(pos[b]), goal[b])[0]
        np.testing.assert_array_equal(y[b], ref_y)
        np.testing.assert_array_equal(f[b], goal_policy(pos[b], vel[b], goal[b], DEFAULT_GOAL, y[b])[0])
        ref = resolve_with_identity(Af[b], A[b], f[b], DEFAULT_RMP.rtol, DEFAULT_RMP.atol)[1]
        np.testing.assert_allclose(accel[b], ref, rtol=1e-12, atol=1e-12)  # LAPACK eigh on both sides


class _Obs:
    def __init__(self, position_m):
        self.position_m = position_m


# ------------------------------------------------------------------------------ whole episodes


def _cfg(planner: str, *extra: tuple[str, str]):
    return resolve_config([WORLD, COARSE, ("planner.name", planner), *extra])


@pytest.fixture(scope="module")
def episodes():
    cfg = _cfg("baseline")
    return [episode_of(replace(cfg, episode=i)) for i in EPISODES]


def _same_episodes(loop, batch, atol: float = 1e-9) -> None:
    for a, b in zip(loop, batch, strict=True):
        assert (b.outcome, b.steps) == (a.outcome, a.steps)
        np.testing.assert_allclose(b.positions_m, a.positions_m, rtol=0, atol=atol)
        assert b.sim_time_s == a.sim_time_s
        np.testing.assert_allclose([b.path_length_m, b.min_clearance_m], [a.path_length_m, a.min_clearance_m],
                                   rtol=1e-12)
        assert b.series.keys() == a.series.keys()
        for name in a.series:
            np.testing.assert_allclose(b.series[name], a.series[name], rtol=1e-9, atol=1e-12)


def _loop(cfg, episodes, planner_of=None):
    return [fly(replace(cfg, episode=ep.index), ep, planner=planner_of() if planner_of else None)
            for ep in episodes]


@pytest.mark.parametrize("planner, lanes, steps, extra, outcomes", [
    ("baseline", 3, "280", (("sensor.noise_std", "0.05"),), {"success", "timeout"}),  # own noise streams
    ("baseline", 4, "280", (("planner.obstacle.eta_rep", "0"), ("planner.obstacle.eta_damp", "0")),
     {"collision"}),
    ("expert", 2, "230", (), {"success", "timeout"}),   # one geodesic direction source per episode
    ("baseline", 4, "280", (("planner.body.radius_m", "0.1"), ("vehicle.params.robot_radius_m", "0.1")),
     {"success", "timeout"}),                           # swept-sphere ranges per lane (planner.sweep)
    ("baseline", 4, "280", (("planner.body.radius_m", "0.1"), ("vehicle.params.robot_radius_m", "0.1"),
                            ("planner.body.near_field_m", "0.3"), ("planner.body.near_field_brakes", "true")),
     {"success", "timeout"}),                           # the near field and its brakes per lane
    ("baseline", 3, "280", (("planner.body.radius_m", "0.1"), ("vehicle.params.robot_radius_m", "0.1"),
                            ("planner.body.near_field_m", "0.6"), ("planner.body.lead_s", "0.15")),
     {"success", "timeout"}),                           # the lead along each lane's velocity
])
def test_batch_reproduces_the_loop(episodes, planner, lanes, steps, extra, outcomes):
    cfg = _cfg(planner, ("loop.max_steps", steps), *extra)
    loop, batch = _loop(cfg, episodes[:lanes]), run_batch(cfg, episodes[:lanes])
    _same_episodes(loop, batch)
    assert {r.outcome.value for r in loop} == outcomes


class Float64Direction(LearnedDirection):
    """The network in float64 at batch 1, decoded as ``planner.npnet`` decodes: the per-episode
    reference of the batch's float64 forward."""

    def __init__(self, model64, decode, trail=DEFAULT_TRAIL, stall=DEFAULT_STALL):
        super().__init__(model64, decode, engine="torch", trail=trail, stall=stall)
        self.dirs = self.model.directions.numpy().astype(np.float32).astype(np.float64)

    @torch.inference_mode()
    def step(self, rays_m, rel_goal_m, position_m=None) -> DirectionStep:
        if self._state is None and self.model.cfg.recurrent:
            self._state = tuple(torch.zeros(1, 1, self.model.cfg.lstm_hidden, dtype=torch.float64)
                                for _ in range(2))
        out = self.model(torch.as_tensor(rays_m, dtype=torch.float64)[None],
                         torch.as_tensor(rel_goal_m, dtype=torch.float64)[None], self._state)
        self._state = out.state
        direction, probs = decode_topk_one(out.logits[0].numpy(), self.dirs, self.top_k)
        infl = None if out.lstm_influence is None else float(out.lstm_influence[0])
        return self._by_mode(DirectionStep(direction, probs, infl), position_m)


# a stall every 10 steps (5 m of progress is never made in 10): the blocks, per lane, matter
EVERY_10 = StallConfig(window_steps=10, min_progress_m=5.0)


# a 0.1 m body whose swept-sphere ranges the network reads too (planner.sweep.network_ranges)
NET_BODY = BodyConfig(0.1, for_network=True)
NET_BODY_SETS = (("planner.body.radius_m", "0.1"), ("planner.body.for_network", "true"),
                 ("vehicle.params.robot_radius_m", "0.1"))
# ... with a 0.03 m tracking margin for the obstacle policies alone (the ``+margin3`` rungs)
MARGIN_BODY = BodyConfig(0.1, for_network=True, margin_m=0.03)
MARGIN_SETS = (*NET_BODY_SETS, ("planner.body.margin_m", "0.03"))


@pytest.mark.parametrize("name, steps, stall, body", [
    ("ffn", "80", None, None), ("rnn_modes", "50", None, None), ("ffn_trail", "60", None, None),
    ("ffn_stall", "60", EVERY_10, None), ("ffn", "80", None, NET_BODY), ("ffn", "80", None, MARGIN_BODY)])
def test_float64_network_batch_reproduces_the_loop(episodes, name, steps, stall, body):
    """One torch forward of the batch (LSTM state and mode choice per episode) in float64 against the
    float64 batch-1 forward, episode by episode."""
    sets = () if body is None else MARGIN_SETS if body.margin_m else NET_BODY_SETS
    cfg = _cfg(name, ("loop.max_steps", steps), *sets)
    proto = make_planner(name, **({"stall": stall} if stall else {}), **({"body": body} if body else {}))
    model64 = copy.deepcopy(proto.direction_source.model).double()

    def planner():
        src = proto.direction_source
        return RmpPlanner(name, Float64Direction(model64, src.decode_cfg, src.trail_cfg, src.stall_cfg),
                          proto.obstacle_cfg, proto.goal_cfg, proto.rmp_cfg, body=proto.body_cfg)

    loop = _loop(cfg, episodes, planner)
    _same_episodes(loop, Lockstep(cfg, episodes, planner(), net_dtype=torch.float64).run())


def test_batch_refuses_the_quadrotor(episodes):
    with pytest.raises(ConfigError, match="point mass"):
        run_batch(_cfg("baseline", ("vehicle.dynamics", "quadrotor")), episodes[:1])


# ------------------------------------------------------------------------------ the CLI


def _rows(path) -> list[dict]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


TIMING = {"query_ms_mean", "query_ms_p95", "query_ms_max", "wall_s"}


def test_evaluate_backend_batch_writes_the_loop_rows(tmp_path):
    argv = ["--world", "sphere_box:120", "--set", "world.field.voxel_m=0.2", "--planner", "baseline",
            "--max-steps", "60", "--jobs", "1", "--backend", "batch", "--batch-size", "2"]
    out = tmp_path / "batch.csv"
    assert evaluate.main([*argv, "--runs", "2", "--out", str(out)]) == 0
    assert evaluate.main([*argv, "--runs", "3", "--out", str(out)]) == 0   # resumes: one more row
    rows = sorted(_rows(out), key=lambda r: int(r["episode"]))
    cfg = _cfg("baseline", ("loop.max_steps", "60"))
    ref = [runner.run_one(cfg, i) for i in range(3)]
    assert [int(r["episode"]) for r in rows] == [0, 1, 2]
    for got, want in zip(rows, ref, strict=True):
        assert {k: v for k, v in got.items() if k not in TIMING} == \
            {k: str(v) for k, v in want.items() if k not in TIMING}


def test_evaluate_backend_batch_refuses_the_quadrotor_in_one_line(tmp_path, capsys):
    argv = ["--world", "sphere_box:120", "--dynamics", "quadrotor", "--backend", "batch", "--runs", "1",
            "--out", str(tmp_path / "q.csv")]
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "point mass" in err[0]


def test_batched_ensemble_logits_are_its_networks_mean_softmax():
    """An ensemble's batched forward against ``planner.npnet.NumpyEnsemble`` (batch 1), row by row."""
    nets = []
    for seed in (3, 4):
        torch.manual_seed(seed)
        nets.append(HaltonDirectionNet(network_config("ffn"), halton_directions(1024)).eval())
    source, ref = LearnedDirection(nets[0], members=(nets[1],)), NumpyEnsemble(tuple(nets))
    rng = np.random.default_rng(5)
    dist, goal = rng.uniform(0.1, 10.0, (3, 1024)), rng.uniform(-8.0, 8.0, (3, 3))
    logits, _ = NetworkDirections(source, 3).logits(np.arange(3), goal, dist)
    for j in range(3):
        want = ref.decode(ref.step(dist[j], goal[j]).logits, 50)[1]
        np.testing.assert_allclose(ref.decode(logits[j], 50)[1], want, atol=1e-6)
