"""planner.decoding: top-k decoding unchanged, mode clustering and selection on hand-solved cases."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from planner.base import Observation
from planner.decoding import (
    DEFAULT_DECODE,
    MODES_DECODE,
    TRAIL,
    DecodeConfig,
    ModeDecoder,
    cluster_modes,
    select_mode,
    top_k_order,
)
from planner.networks import HaltonDirectionNet, LearnedDirection, network_config
from planner.npnet import NumpyNet, decode_topk_one
from scenes.halton import halton_directions

torch.set_num_threads(1)
C10, S10 = np.cos(np.radians(10.0)), np.sin(np.radians(10.0))


def unit(v) -> np.ndarray:
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def two_opposite_modes() -> tuple[np.ndarray, np.ndarray]:
    """Mode A around +x, its mirror B around -x (equal masses), and two faint directions ±z."""
    dirs = np.array([[1, 0, 0], [C10, S10, 0], [C10, 0, S10],
                     [-1, 0, 0], [-C10, -S10, 0], [-C10, 0, -S10], [0, 0, 1], [0, 0, -1]], np.float64)
    p = np.array([0.2, 0.1, 0.05, 0.2, 0.1, 0.05, 0.01, 0.01])
    return dirs, np.log(p / p.sum()).astype(np.float32)


def test_two_opposite_equal_modes_average_to_nothing_but_decode_to_one_mode():
    dirs, logits = two_opposite_modes()
    _, probs = decode_topk_one(logits, dirs, 6)
    top = top_k_order(probs, 6)
    assert sorted(top) == [0, 1, 2, 3, 4, 5]
    assert np.linalg.norm(probs[top] @ dirs[top]) < 1e-7          # the top-6 sum cancels
    mode_dirs, mass = cluster_modes(probs, dirs, 6, DecodeConfig(mode="modes").cluster_cos)
    np.testing.assert_allclose(mass, [0.5, 0.5], atol=1e-7)
    choice = ModeDecoder(DecodeConfig(mode="modes", top_k=6), dirs).decode(probs)
    want = unit(0.2 * dirs[0] + 0.1 * dirs[1] + 0.05 * dirs[2])  # tie: the mode of the lower seed index
    assert abs(np.linalg.norm(choice.direction) - 1) < 1e-12
    np.testing.assert_allclose(choice.direction, want, atol=1e-6)
    np.testing.assert_allclose(mode_dirs[1], -want, atol=1e-6)
    assert choice.n_modes == 2 and not choice.switched


def test_a_single_mode_decodes_as_top_k():
    """Logits κ u·d: the top 50 are the 50 directions nearest u (a ~26° cap), all within 45° of the
    seed, so one mode of mass 1 whose mean is the top-k mean. With noise, fringe directions may
    seed a tiny mode (below ``min_mode_mass``: not counted) and move the direction a little."""
    dirs = halton_directions(1024).astype(np.float64)
    rng = np.random.default_rng(0)
    for kappa in (3.0, 10.0, 30.0, 100.0):
        u = unit(rng.normal(size=3))
        d_topk, probs = decode_topk_one((kappa * dirs @ u).astype(np.float32), dirs, 50)
        choice = ModeDecoder(MODES_DECODE, dirs).decode(probs)
        assert choice.mode_mass.tolist() == [pytest.approx(1.0, abs=1e-12)] and choice.n_modes == 1
        np.testing.assert_allclose(choice.direction, d_topk, atol=1e-12)
    for _ in range(20):
        u = unit(rng.normal(size=3))
        logits = (12.0 * dirs @ u + rng.normal(0, 0.3, 1024)).astype(np.float32)
        d_topk, probs = decode_topk_one(logits, dirs, 50)
        choice = ModeDecoder(MODES_DECODE, dirs).decode(probs)
        assert choice.n_modes == 1 and np.degrees(np.arccos(min(1.0, choice.direction @ d_topk))) < 3.0


def test_all_mass_in_one_direction():
    dirs = halton_directions(1024).astype(np.float64)
    logits = np.zeros(1024, np.float32)
    logits[137] = 1000.0                                       # softmax: exactly one-hot in float32
    d_topk, probs = decode_topk_one(logits, dirs, 50)
    assert probs[137] == 1.0 and probs.sum() == 1.0
    choice = ModeDecoder(MODES_DECODE, dirs).decode(probs)
    np.testing.assert_allclose(choice.direction, dirs[137] / np.linalg.norm(dirs[137]), atol=1e-12)
    np.testing.assert_array_equal(choice.mode_mass, [1.0])
    np.testing.assert_allclose(d_topk, choice.direction, atol=1e-12)


def test_ties_at_the_kth_place_and_between_modes():
    """Probabilities (1, 2, 2, 2, 4) / 11 (npnet's hand case): the top 3 are index 4, then the
    lowest tied indices 1, 2; each is its own mode (90° apart); the heaviest, +z, is chosen."""
    logits = np.log(np.array([1.0, 2.0, 2.0, 2.0, 4.0], np.float32))
    dirs = np.array([[0, 0, -1], [1, 0, 0], [0, 1, 0], [-1, 0, 0], [0, 0, 1]], np.float64)
    _, probs = decode_topk_one(logits, dirs, 3)
    np.testing.assert_array_equal(top_k_order(probs, 3), [4, 1, 2])
    mode_dirs, mass = cluster_modes(probs, dirs, 3, DecodeConfig(mode="modes").cluster_cos)
    np.testing.assert_allclose(mode_dirs, dirs[[4, 1, 2]], atol=1e-12)
    np.testing.assert_allclose(mass, [0.5, 0.25, 0.25], rtol=1e-6)
    assert select_mode(mode_dirs, mass, np.zeros(3), 0.7, 3.0, 0.05) == (0, False, 3)
    assert select_mode(mode_dirs, np.array([0.25, 0.5, 0.25]), np.zeros(3), 0.7, 3.0, 0.05)[0] == 1
    # equally heavy modes: the lower index (the more probable seed); equally near: the lower index too
    assert select_mode(mode_dirs, np.array([0.2, 0.4, 0.4]), np.zeros(3), 0.7, 3.0, 0.05)[0] == 1
    between = unit([0.0, 1.0, 1.0])                            # 45° from +z and from +y
    assert select_mode(mode_dirs, np.array([0.4, 0.2, 0.4]), between, 0.7, 3.0, 0.05) == (0, False, 3)


def two_modes_90deg(mass_b: float) -> np.ndarray:
    """Probabilities over (+x, +y, and faint -z) with mass 1 on +x and ``mass_b`` on +y."""
    p = np.array([1.0, mass_b, 1e-3])
    return (p / p.sum()).astype(np.float32)


def test_hysteresis_keeps_the_followed_mode_until_the_margin():
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, -1]], np.float64)
    cfg = DecodeConfig(mode="modes", top_k=2, switch_margin=1.5)
    dec = ModeDecoder(cfg, dirs)
    picks = []
    for mass_b in (0.5, 0.9, 1.2, 1.45, 1.55, 1.2, 0.8, 0.7, 0.6):  # +y grows past 1.5x, then fades
        c = dec.decode(two_modes_90deg(mass_b))
        picks.append((int(np.argmax(c.direction)), c.switched, c.n_modes))
    x, y = 0, 1
    assert picks == [(x, False, 2), (x, False, 2), (x, False, 2), (x, False, 2), (y, True, 2),
                     (y, False, 2), (y, False, 2), (y, False, 2), (x, True, 2)]  # 1 > 1.5 * 0.6
    dec.reset()                                                # a new episode: the heaviest, no switch
    c = dec.decode(two_modes_90deg(1.2))
    assert int(np.argmax(c.direction)) == y and not c.switched


def test_a_vanished_mode_or_a_tiny_one_is_not_followed():
    mode_dirs, y, z = np.array([[1.0, 0, 0], [0, 1.0, 0]]), np.array([0.0, 1, 0]), np.array([0.0, 0, -1])
    mass = np.array([0.97, 0.03])
    # previous direction at +y: the +y mode is below min_mode_mass, so it is ignored -> +x, a switch
    assert select_mode(mode_dirs, mass, y, 0.7, 3.0, 0.05) == (0, True, 1)
    assert select_mode(mode_dirs, mass, y, 0.7, 3.0, 0.0) == (0, True, 2)  # counted, but 0.97 > 3 x 0.03
    assert select_mode(mode_dirs, np.array([0.6, 0.4]), y, 0.7, 3.0, 0.05) == (1, False, 2)
    # previous direction at -z: no mode within keep_angle_deg -> the heaviest, a switch
    assert select_mode(mode_dirs, np.array([0.4, 0.6]), z, 0.7, 3.0, 0.05) == (1, True, 2)


@pytest.mark.parametrize("bad", [dict(mode="argmax"), dict(top_k=0), dict(top_k=2.5), dict(top_k=True),
                                 dict(cluster_angle_deg=90), dict(keep_angle_deg=0), dict(switch_margin=0.9),
                                 dict(min_mode_mass=1.0), dict(switch_margin=float("nan"))])
def test_decode_config_rejects_bad_values(bad):
    with pytest.raises(ValueError):
        DecodeConfig(**bad)


def make(arch: str, seed: int = 0) -> HaltonDirectionNet:
    torch.manual_seed(seed)
    return HaltonDirectionNet(network_config(arch), halton_directions(1024)).eval()


@pytest.mark.parametrize("engine", ["numpy", "torch"])
def test_topk_mode_is_todays_decoding_bit_for_bit(engine):
    net, rng = make("ffn"), np.random.default_rng(1)
    fast, src = NumpyNet(net), LearnedDirection(net, DEFAULT_DECODE, engine=engine)
    for _ in range(5):
        rays, goal = rng.uniform(0.0, 12.0, 1024), rng.uniform(-9.0, 9.0, 3)
        s = src.step(rays, goal)
        assert s.mode is None
        if engine == "numpy":
            d, p = decode_topk_one(fast.step(rays, goal).logits, fast.directions, 50)
            np.testing.assert_array_equal(s.direction, d)
            np.testing.assert_array_equal(s.probs, p)


def test_learned_direction_with_modes_reports_them_and_resets():
    net, rng = make("rnn", 2), np.random.default_rng(2)
    src, ref = LearnedDirection(net, MODES_DECODE), LearnedDirection(net)
    for t in range(3):
        rays_m = rng.uniform(0.0, 12.0, 1024)
        obs = Observation(np.zeros(3), np.zeros(3), halton_directions(1024), rays_m, 10.0)
        y, outputs = src.direction(obs, np.array([5.0, 1.0, 0.0]))
        y_ref, out_ref = ref.direction(obs, np.array([5.0, 1.0, 0.0]))
        names = [o.name for o in outputs]
        assert names == ["output", "lstm_influence", "mode_direction", "mode_count", "mode_switch"]
        assert [o.name for o in out_ref] == ["output", "lstm_influence"]
        np.testing.assert_array_equal(outputs[0].probs, out_ref[0].probs)     # same network, same state
        np.testing.assert_array_equal(outputs[2].vector, y)
        assert abs(np.linalg.norm(y) - 1) < 1e-9 and outputs[3].value >= 1 and outputs[4].value in (0.0, 1.0)
        if t == 0:
            assert outputs[4].value == 0.0
    src.reset()
    assert src._modes._prev.tolist() == [0.0, 0.0, 0.0] and src._state is None
    with pytest.raises(TypeError, match="DecodeConfig"):
        LearnedDirection(net, 50)


# ------------------------------------------------------------------ the shipped FFN at a wall

def _box_rays_m(dirs: np.ndarray, lo, hi) -> np.ndarray:
    """Distance (n,) from the origin along each unit direction to the box [lo, hi] (inf: a miss)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (np.asarray(lo) - 0.0) / dirs, (np.asarray(hi) - 0.0) / dirs
    t_in, t_out = np.nanmax(np.minimum(t1, t2), axis=1), np.nanmin(np.maximum(t1, t2), axis=1)
    return np.where((t_out >= t_in) & (t_out > 0), np.maximum(t_in, 0.0), np.inf)


@pytest.fixture(scope="module")
def shipped_ffn():
    from planner.registry import is_available, make_planner
    if not is_available("ffn"):
        pytest.skip("no shipped ffn weights")
    return make_planner("ffn").direction_source.model


def test_shipped_ffn_before_a_wall_averages_into_it_but_modes_go_round(shipped_ffn):
    """A 3 x 3 m wall 1 m ahead across the line to the goal (3 m behind it): the network puts its
    mass on the four edges; their top-k mean points into the wall, the chosen mode past an edge."""
    src, modes = LearnedDirection(shipped_ffn), LearnedDirection(shipped_ffn, MODES_DECODE)
    dirs = shipped_ffn.directions.numpy().astype(np.float64)
    rays = _box_rays_m(dirs, [1.0, -1.5, -1.5], [1.2, 1.5, 1.5])
    goal = np.array([4.0, 0.0, 0.0])
    mean, chosen = src.step(rays, goal), modes.step(rays, goal)
    assert mean.direction[0] > np.cos(np.radians(15.0))                    # at the wall's face
    assert _box_rays_m(mean.direction[None], [1.0, -1.5, -1.5], [1.2, 1.5, 1.5])[0] < 1.1
    assert chosen.mode.n_modes >= 2 and chosen.direction[0] < np.cos(np.radians(45.0))
    edge = chosen.direction / chosen.direction[0]                         # where it crosses x = 1 m
    assert np.abs(edge[1:]).max() > 1.2                                   # near or past an edge
    np.testing.assert_array_equal(chosen.probs, mean.probs)


def test_closed_loop_wall_trap_stops_the_mean_but_not_the_modes(shipped_ffn):
    """A 5 x 5 m wall across the start -> goal line: ``ffn`` (top-k mean) hovers at its face,
    ``ffn_modes`` follows one edge's mode over the top and reaches the goal."""
    from planner.registry import make_planner
    from scenes.fields import compute_esdf
    from scenes.generators import boundary_walls
    from scenes.registry import WorldSpec
    from scenes.scene import Scene
    from scenes.world import Box, World
    from sim.loop import EpisodeConfig, Outcome, run_episode
    from sim.sensing.rays import RaySensor, SensorConfig
    from sim.vehicles import make_vehicle

    prims = (Box((6.0, 5.0, 5.0), (0.2, 5.0, 5.0)), *boundary_walls(-0.2, 10.2, 0.2))
    world = World("wall_trap", (-0.2,) * 3, (10.2,) * 3, prims, meta={"n_walls": 5})
    scene = Scene(WorldSpec("mjcf", "wall_trap"), world, (), compute_esdf(world))
    out = {}
    for name in ("ffn", "ffn_modes"):
        v = make_vehicle("pointmass", scene)
        sensor = RaySensor(v.model, SensorConfig(), exclude_body=v.body_id)
        out[name] = run_episode(scene, make_planner(name), v, sensor, [3.0, 5.0, 5.0], [8.5, 5.0, 5.0],
                                EpisodeConfig(max_steps=450))
    assert out["ffn"].outcome is Outcome.TIMEOUT and out["ffn"].positions_m[:, 0].max() < 5.9
    assert out["ffn_modes"].outcome is Outcome.SUCCESS and out["ffn_modes"].min_clearance_m > 0.0
    assert set(out["ffn_modes"].series) >= {"mode_count", "mode_switch"}


def test_modes_planners_fly_the_shipped_weights_under_their_own_name(shipped_ffn):
    from planner.learned import planner_label, weights_id
    from planner.registry import make_planner, planner_identity

    p = make_planner("ffn_modes")
    assert p.name == "ffn_modes" and p.direction_source.decode_cfg == MODES_DECODE
    assert planner_identity("ffn_modes") == planner_identity("ffn") == weights_id("ffn") != ""
    assert planner_identity("rnn_modes") == weights_id("rnn")
    assert make_planner("ffn").direction_source.decode_cfg == DEFAULT_DECODE
    assert planner_label("ffn", "int8", MODES_DECODE) == "ffn_int8_modes"
    tuned = make_planner("ffn_modes", decode=DecodeConfig(mode="modes", switch_margin=2.0))
    assert tuned.name == "ffn_modes" and tuned.direction_source.decode_cfg.switch_margin == 2.0


def test_ensemble_planners_mix_the_shipped_weights_they_name(shipped_ffn):
    from planner.learned import ENSEMBLES, weights_id
    from planner.registry import make_planner, planner_identity

    assert ENSEMBLES["ffn_ens"] == ("ffn", "ffn_mix")
    assert planner_identity("ffn_ens_trail") == f"{weights_id('ffn')}+{weights_id('ffn_mix')}"
    p = make_planner("ffn_ens_trail")
    assert p.name == "ffn_ens_trail" and p.direction_source.trail_cfg == TRAIL
    assert len(p.direction_source._np.members) == 2
    assert ENSEMBLES["ffn_bens"] == ("ffn_body64", "ffn_body128")   # the body-aware pair (issue 14)
    assert planner_identity("ffn_bens_hold") == f"{weights_id('ffn_body64')}+{weights_id('ffn_body128')}"
    assert ENSEMBLES["ffn_bmix"] == ("ffn_body64", "ffn_bodymix")   # ffn_ens's pairing, body-aware
    assert planner_identity("ffn_bmix_hold") == f"{weights_id('ffn_body64')}+{weights_id('ffn_bodymix')}"
    assert len(make_planner("ffn_bmix_hold").direction_source._np.members) == 2


# ------------------------------------------------------------------ the breadcrumb trail (*_trail)
def test_trail_score_counts_crumbs_at_each_modes_probe_point():
    from planner.decoding import TrailConfig, trail_score
    trail = TrailConfig(weight=2.0, probe_m=1.5, radius_m=1.0)
    dirs = np.array([[1.0, 0, 0], [-1.0, 0, 0]])
    mass = np.array([0.7, 0.3])
    # crumbs at x = 1.2, 1.8, 2.4 (within 1 m of the +x probe at 1.5: three) and x = -3 (none)
    crumbs = np.array([[1.2, 0, 0], [1.8, 0, 0], [2.4, 0, 0], [-3.0, 0, 0]])
    score = trail_score(dirs, mass, crumbs, np.zeros(3), trail)
    np.testing.assert_allclose(score, [0.7 / (1 + 2 * 3), 0.3])
    assert np.array_equal(trail_score(dirs, mass, crumbs[:0].reshape(0, 3), np.zeros(3), trail), mass)


def test_trail_turns_mode_selection_away_from_explored_space():
    """Two modes, +x heavier (2:1). Plain mode selection follows +x; after the vehicle has flown
    x = 4 .. 0 (crumbs every 0.5 m), +x points into explored space (5 crumbs near its probe: score
    0.67 / 11 against 0.33, past the switch margin of 3) and the trail picks -x."""
    from planner.decoding import TrailConfig
    dirs, logits = two_opposite_modes()
    p = np.exp(logits.astype(np.float64))
    p[3:6] *= 0.5                                           # -x: half the mass of +x
    probs = p / p.sum()
    cfg = DecodeConfig(mode="modes", top_k=6)
    plain = ModeDecoder(cfg, dirs)
    trail = ModeDecoder(cfg, dirs, TrailConfig(weight=2.0))
    with pytest.raises(ValueError, match="position"):
        trail.decode(probs)
    for x in np.arange(4.0, -0.01, -0.25):                  # fly in from +x towards the origin
        a, b = plain.decode(probs, np.array([x, 0, 0])), trail.decode(probs, np.array([x, 0, 0]))
    assert a.direction[0] > 0.9 and b.direction[0] < -0.9
    trail.reset()                                           # a new episode forgets the crumbs
    assert trail.decode(probs, np.zeros(3)).direction[0] > 0.9


def test_trail_config_checks_and_planner_identity():
    from planner.decoding import DEFAULT_TRAIL, TRAIL, TrailConfig
    from planner.registry import make_planner
    from sim.config import resolve_config
    for bad in ({"weight": -1.0}, {"spacing_m": 0.0}, {"radius_m": float("nan")}):
        with pytest.raises(ValueError, match="TrailConfig"):
            TrailConfig(**bad)
    p = make_planner("ffn_trail")
    assert p.name == "ffn_trail" and p.direction_source.trail_cfg == TRAIL
    assert make_planner("ffn_modes").direction_source.trail_cfg == DEFAULT_TRAIL
    with pytest.raises(ValueError, match="mode selection|modes"):
        LearnedDirection(p.direction_source.model, DEFAULT_DECODE, trail=TRAIL)

    def ident(name, sets=()):
        return resolve_config([("planner.name", name), *sets]).identity()["planner"]
    assert "trail" not in ident("ffn_modes")            # no trail: the recorded hashes stand
    assert ident("ffn_trail")["trail"]["weight"] == TRAIL.weight
    assert ident("ffn_trail", [("planner.trail.weight", "3")])["trail"]["weight"] == 3.0
