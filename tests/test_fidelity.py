"""The fidelity study's parts against oracles: sensor patterns (analytic angles, ``mj_ray``), the
reading model's dropouts and minimum range, the loop's frame rate, latency and state noise, the
point mass's acceleration lag, drag and wind (analytic forces, OU statistics, the steady drift in
a wind), planning from the body state, the learned planners' ray binning, config-hash stability,
and the ``sim.fidelity`` CLI."""

from __future__ import annotations

import math
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from planner.raymemory import HaltonBins, RayMemory, RayMemoryConfig, bin_points
from scenes.halton import halton_directions
from scenes.mjcf import RAY_GROUPS
from scenes.scene import load_scene
from sim.config import resolve_config
from sim.eval.fidelity import Study, cell_config, lever_applies
from sim.eval.rungs import GROUPS, LEVERED_LADDER, QUAD_LADDER, RUNGS, select_rungs
from sim.fidelity import main as fidelity_main
from sim.loop import EpisodeConfig, Senses, StateNoiseConfig, run_episode
from sim.sensing.patterns import camera_grid, pattern_directions
from sim.sensing.rays import RaySensor, SensorConfig, finalize
from sim.vehicles import PointMass, PointMassConfig, Quadrotor, QuadrotorConfig
from sim.vehicles.aero import ROTOR_DRAG_NSPM, Wind, WindConfig, ou_step, parasitic_drag, rotor_drag
from sim.vehicles.control import ControllerGains, integral_step

EMPTY = "sphere_box:0:0"   # the closed 10 m cube, no obstacles
DT = 0.04


@pytest.fixture(scope="module", autouse=True)
def _use_scene_cache(scene_cache):
    return scene_cache


@pytest.fixture(scope="module")
def empty():
    return load_scene(EMPTY)


# ---------------------------------------------------------------- patterns


def test_lidar_pattern_spans_its_vertical_field_of_view():
    d = pattern_directions(SensorConfig(pattern="lidar"))
    elev = np.degrees(np.arcsin(d[:, 2]))
    assert d.shape == (1024, 3) and np.allclose(np.linalg.norm(d, axis=1), 1.0)
    assert elev.min() == pytest.approx(-45.0) and elev.max() == pytest.approx(45.0)
    assert len(np.unique(np.round(elev, 6))) == 16                      # 16 channels
    az = np.degrees(np.arctan2(d[:, 1], d[:, 0])) % 360
    assert len(np.unique(np.round(az, 6))) == 64                        # 64 columns over the turn


def test_depth_camera_pattern_is_a_pinhole_grid_inside_its_field_of_view():
    cfg = SensorConfig(pattern="depth_camera")
    cols, rows = camera_grid(cfg.n_rays, 87.0, 58.0)
    d = pattern_directions(cfg)
    assert len(d) == cols * rows and abs(len(d) - 1024) < 40
    u, v = -d[:, 1] / d[:, 0], d[:, 2] / d[:, 0]                         # image-plane coordinates
    tx, ty = math.tan(math.radians(43.5)), math.tan(math.radians(29.0))
    assert np.abs(u).max() == pytest.approx(tx * (1 - 1 / cols))
    assert np.abs(v).max() == pytest.approx(ty * (1 - 1 / rows))
    assert np.allclose(np.diff(np.unique(np.round(u, 9))), 2 * tx / cols)  # evenly spaced pixels
    turned = pattern_directions(cfg, heading_rad=math.pi / 2)
    assert np.allclose(turned.mean(axis=0) / np.linalg.norm(turned.mean(axis=0)), [0, 1, 0], atol=1e-9)


def test_pattern_rays_match_mj_ray(empty):
    """Every ray of the turning camera and of the LiDAR reads what MuJoCo's C ``mj_ray`` reads."""
    origin = np.array([3.0, 4.0, 5.0])
    geomid = np.zeros(1, np.int32)
    for cfg, heading in ((SensorConfig(pattern="lidar"), 0.0), (SensorConfig(pattern="depth_camera"), 2.0)):
        sensor = RaySensor(empty.model, cfg)
        reading = sensor.read(origin, heading_rad=heading)
        assert np.allclose(reading.dirs, pattern_directions(cfg, heading))
        data = mujoco.MjData(empty.model)
        mujoco.mj_kinematics(empty.model, data)
        for d, r in zip(reading.dirs[::37], reading.distance_m[::37], strict=True):
            ref = mujoco.mj_ray(empty.model, data, origin, d, RAY_GROUPS, 1, -1, geomid)
            assert r == pytest.approx(min(ref, cfg.max_range_m) if ref >= 0 else cfg.max_range_m, abs=1e-9)


# ---------------------------------------------------------------- reading model


def test_min_range_and_dropouts():
    raw = np.array([0.1, 0.3, 5.0, -1.0, 12.0])
    d, hit = finalize(raw, SensorConfig(min_range_m=0.2))
    assert d.tolist() == [10.0, 0.3, 5.0, 10.0, 10.0] and hit.tolist() == [False, True, True, False, False]
    many = np.full(20000, 4.0)
    d, hit = finalize(many, SensorConfig(dropout_prob=0.1), rng=np.random.default_rng(0))
    assert abs((~hit).mean() - 0.1) < 0.01 and set(np.unique(d)) == {4.0, 10.0}
    with pytest.raises(ValueError, match="Generator"):
        finalize(many, SensorConfig(dropout_prob=0.1))


def test_dropouts_leave_the_noise_stream_alone():
    raw = np.linspace(1.0, 9.0, 50)
    a, _ = finalize(raw, SensorConfig(noise_std=0.1), rng=np.random.default_rng(3))
    b, hit = finalize(raw, SensorConfig(noise_std=0.1, dropout_prob=0.2), rng=np.random.default_rng(3))
    assert np.array_equal(a[hit], b[hit])


# ---------------------------------------------------------------- the loop's timing and state


class Recorder:
    """A planner commanding acceleration (k, 0, 0) at step k, recording each observation."""

    name = "recorder"

    def reset(self, scene, goal_m, geodesic=None):
        self.obs, self.k = [], 0

    def step(self, obs):
        from planner.base import PlanStep

        self.obs.append(obs)
        self.k += 1
        return PlanStep(accel_mps2=np.array([float(self.k - 1), 0.0, 0.0]), terms=(), query_s=0.0)


def _fly_recorder(scene, cfg: EpisodeConfig, vehicle=None, rng=None):
    planner, vehicle = Recorder(), vehicle or PointMass(scene)
    sensor = RaySensor(vehicle.model, SensorConfig(n_rays=16))
    result = run_episode(scene, planner, vehicle, sensor, [2.0, 5.0, 5.0], [8.0, 5.0, 5.0], cfg, rng=rng)
    return planner, result


def test_a_slow_sensor_reuses_its_frame_from_where_it_was_cast(empty):
    planner, _ = _fly_recorder(empty, EpisodeConfig(max_steps=12, sensor_rate_hz=10.0))
    origins = [tuple(o.ray_origin_m) for o in planner.obs]
    new = [k for k in range(len(origins)) if k == 0 or origins[k] != origins[k - 1]]
    frame = [math.floor(k * DT * 10 + 1e-9) for k in range(12)]
    assert new == [k for k in range(12) if k == 0 or frame[k] != frame[k - 1]]
    assert new[:4] == [0, 3, 5, 8]
    assert all(np.array_equal(planner.obs[k].ray_origin_m, planner.obs[k].position_m) for k in new)


def test_latency_delays_the_command_by_whole_periods(empty):
    _, now = _fly_recorder(empty, EpisodeConfig(max_steps=10))
    _, late = _fly_recorder(empty, EpisodeConfig(max_steps=10, latency_steps=2))
    # the late vehicle flies command k-2 at step k: its x is the on-time run's with two zero steps in front
    vehicle = PointMass(empty)
    vehicle.reset(np.array([2.0, 5.0, 5.0]))
    xs = [vehicle.step(np.array([max(k - 2, 0) * (k >= 2) * 1.0, 0, 0])).position_m[0] for k in range(10)]
    assert np.allclose(late.positions_m[1:, 0], xs) and not np.allclose(now.positions_m[1:, 0], xs)


@pytest.mark.parametrize("latency", [1, 2])
def test_latency_prediction_plans_from_the_state_the_commands_lead_to(empty, latency):
    """A Smith predictor is exact on the point mass: with ``predict_latency`` the planner at step k
    sees the state the vehicle has at step k + latency, when its command starts to act."""
    cfg = EpisodeConfig(max_steps=12, latency_steps=latency, predict_latency=True)
    planner, result = _fly_recorder(empty, cfg)
    seen = np.array([o.position_m for o in planner.obs])
    np.testing.assert_allclose(seen[:-latency], result.positions_m[latency:-1], rtol=0, atol=1e-12)
    plain, plain_result = _fly_recorder(empty, EpisodeConfig(max_steps=12, latency_steps=latency))
    assert np.array_equal([o.position_m for o in plain.obs], plain_result.positions_m[:-1])
    assert not np.allclose(seen[:-latency], plain_result.positions_m[:-1 - latency])


def test_thrust_envelope_hand_solved():
    """Inside the envelope a command passes; beyond it the specific thrust a + g e3 is held to the
    controller's lift floor and tilt cap and the rotors' thrust (X2: 4 x (13 - 1) N / 1.325 kg)."""
    quad = Quadrotor(load_scene(EMPTY), QuadrotorConfig())
    g, f_max = 9.81, 4 * 12.0 / 1.325
    np.testing.assert_allclose(quad.envelope(np.array([1.0, -2.0, 3.0])), [1.0, -2.0, 3.0])
    np.testing.assert_allclose(quad.envelope(np.array([0.0, 0.0, -20.0])), [0, 0, 0.1 * g - g])
    h = g * math.tan(1.2217)                       # 70 deg cap at hover lift: |f| = 28.7 < f_max
    np.testing.assert_allclose(quad.envelope(np.array([100.0, 0.0, 0.0])), [h, 0, 0], rtol=1e-12)
    np.testing.assert_allclose(quad.envelope(np.array([0.0, 0.0, 100.0])), [0, 0, f_max - g], rtol=1e-12)


def test_state_noise_reaches_the_point_mass_planner_only_as_configured(empty):
    cfg = EpisodeConfig(max_steps=20, state_noise=StateNoiseConfig(0.05, 0.05))
    planner, result = _fly_recorder(empty, cfg, rng=np.random.default_rng(1))
    err = np.array([o.position_m for o in planner.obs]) - result.positions_m[:-1]
    assert 0.02 < err.std() < 0.08
    clean, clean_result = _fly_recorder(empty, EpisodeConfig(max_steps=20), rng=np.random.default_rng(1))
    seen = np.array([o.position_m for o in clean.obs])
    assert np.array_equal(seen, clean_result.positions_m[:-1])
    with pytest.raises(ValueError, match="Generator"):
        _fly_recorder(empty, cfg, rng=None)


def test_turning_sensor_heading_is_rate_limited():
    senses = Senses(None, EpisodeConfig(heading_rate_max_radps=math.radians(45)), None, 0.0, DT)
    senses._turn(np.array([0.0, 1.0, 0.0]))
    assert senses.heading == pytest.approx(math.radians(45) * DT)
    free = Senses(None, EpisodeConfig(), None, 0.0, DT)
    free._turn(np.array([-1.0, 0.0, 0.0]))
    assert abs(free.heading) == pytest.approx(math.pi)


# ---------------------------------------------------------------- dynamics


def test_pointmass_acceleration_lag_is_first_order(empty):
    tau = 0.13
    pm = PointMass(empty, PointMassConfig(accel_tau_s=tau))
    pm.reset(np.array([5.0, 5.0, 5.0]))
    v_prev, alpha = 0.0, 1 - math.exp(-DT / tau)
    for k in range(1, 30):
        v = pm.step(np.array([1.0, 0.0, 0.0])).velocity_mps[0]
        a_k, a_prev = 1 - (1 - alpha) ** k, 1 - (1 - alpha) ** (k - 1)   # felt acceleration after k periods
        assert v - v_prev == pytest.approx(0.5 * DT * (a_prev + a_k), rel=1e-9)
        v_prev = v


def test_rotor_drag_is_in_plane_and_parasitic_drag_quadratic():
    rot = np.eye(3)
    f = rotor_drag(rot, np.array([2.0, 0.0, 1.0]), np.full(4, 3.0), 3.0, 0.4)
    assert np.allclose(f, [-0.8, 0.0, 0.0])                     # no drag along the rotor axis
    f4 = rotor_drag(rot, np.array([2.0, 0.0, 0.0]), np.full(4, 12.0), 3.0, 0.4)
    assert np.allclose(f4, 2.0 * f)                              # omega ~ sqrt(thrust)
    tilt = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # body z along world -y
    p = parasitic_drag(tilt, np.array([0.0, 3.0, 0.0]), (0.1, 0.2, 0.3))
    assert np.allclose(p, [0.0, -0.3 * 9.0, 0.0])
    assert ROTOR_DRAG_NSPM == pytest.approx(0.364, abs=1e-3)


def test_ou_gusts_have_their_stationary_deviation_and_correlation():
    rng, x, xs = np.random.default_rng(0), np.zeros(3), []
    for _ in range(20000):
        x = ou_step(x, 0.04, 1.0, 2.0, rng)
        xs.append(x[0])
    xs = np.array(xs[500:])
    assert xs.std() == pytest.approx(1.0, rel=0.15)
    lag = int(2.0 / 0.04)
    assert np.corrcoef(xs[:-lag], xs[lag:])[0, 1] == pytest.approx(math.exp(-1), abs=0.12)
    w = Wind(WindConfig(mean_speed_mps=2.0), np.random.default_rng(1))
    assert np.linalg.norm(w.velocity_mps) == pytest.approx(2.0) and w.velocity_mps[2] == 0.0
    with pytest.raises(ValueError, match="Generator"):
        Wind(WindConfig(mean_speed_mps=2.0), None)


def test_quadrotor_hovering_in_wind_drifts_by_the_drag_over_the_position_gain(empty):
    """Steady state of Lee's controller under a constant force F: e_x = F / (m k_x)."""
    cfg = QuadrotorConfig(drag_coeff_nspm=ROTOR_DRAG_NSPM, wind=WindConfig(mean_speed_mps=2.0))
    q = Quadrotor(empty, cfg)
    start = np.array([5.0, 5.0, 5.0])
    q.reset(start, rng=np.random.default_rng(2))
    for _ in range(150):
        state = q.step(np.zeros(3))
    expected = cfg.drag_coeff_nspm * q.wind.velocity_mps / (cfg.mass_kg * cfg.gains.k_x_per_s2)
    assert np.allclose(state.position_m - start, expected, atol=3e-3)
    assert state.tracking_error_m == pytest.approx(np.linalg.norm(expected), abs=3e-3)


def test_integral_action_removes_the_drift_and_carries_the_drag(empty):
    """With k_i the steady offset under the constant drag goes to 0 and the integral term holds
    the horizontal force, a_int = -F / m; ``integral_step`` by hand, with its cap."""
    gains = ControllerGains(k_i_per_s3=8.0)
    cfg = QuadrotorConfig(drag_coeff_nspm=ROTOR_DRAG_NSPM, wind=WindConfig(mean_speed_mps=2.0), gains=gains)
    q = Quadrotor(empty, cfg)
    start = np.array([5.0, 5.0, 5.0])
    q.reset(start, rng=np.random.default_rng(2))
    for _ in range(250):  # 10 s: the slowest pole, 0.76 1/s, has decayed to 5e-4
        state = q.step(np.zeros(3))
    drag_n = cfg.drag_coeff_nspm * q.wind.velocity_mps
    assert np.linalg.norm(state.position_m - start) < 2e-3 and state.tracking_error_m < 2e-3
    # horizontally the integral holds the drag (vertically a few cm/s^2 of the tilt's lift change)
    np.testing.assert_allclose(q._a_int[:2], -drag_n[:2] / cfg.mass_kg, atol=0.01)
    a = integral_step(np.zeros(3), np.array([0.1, 0.0, 0.0]), 0.5, gains)  # -8 * 0.5 * 0.1
    np.testing.assert_allclose(a, [-0.4, 0.0, 0.0])
    capped = integral_step(np.array([0.0, -1.9, 0.0]), np.array([0.0, 1.0, 0.0]), 0.5, gains)
    np.testing.assert_allclose(capped, [0.0, -gains.max_integral_mps2, 0.0])


def test_planning_from_the_state_pulls_the_reference_toward_the_estimate(empty):
    q = Quadrotor(empty, QuadrotorConfig(plan_from="state", state_blend_tau_s=0.5))
    state = q.reset(np.array([5.0, 5.0, 5.0]))
    k = 1 - math.exp(-DT / 0.5)
    x, v = q.planner_state(state, (np.array([5.1, 5.0, 5.0]), np.array([0.0, 0.2, 0.0])))
    assert np.allclose(x, [5.0 + 0.1 * k, 5.0, 5.0]) and np.allclose(v, [0.0, 0.2 * k, 0.0])
    assert np.allclose(q.reference[0], x)
    raw = Quadrotor(empty, QuadrotorConfig(plan_from="state", state_blend_tau_s=0.0))
    s = raw.reset(np.array([5.0, 5.0, 5.0]))
    assert np.allclose(raw.planner_state(s, (np.array([6.0, 5, 5]), np.zeros(3)))[0], [6.0, 5, 5])


# ---------------------------------------------------------------- learned planners' input


def test_halton_bins_find_the_nearest_direction():
    dirs = halton_directions(1024)
    bins = HaltonBins(dirs)
    rng = np.random.default_rng(0)
    u = rng.normal(size=(2000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    exact = np.argmax(u @ dirs.T, axis=1)
    got = bins(u)
    cos_gap = (u * dirs[exact]).sum(1) - (u * dirs[got]).sum(1)
    assert (got == exact).mean() > 0.995 and cos_gap.max() < 1e-3   # misses only at bin borders
    assert np.array_equal(bins(dirs), np.arange(1024))


def test_bin_points_reads_the_nearest_hit_and_marks_coverage():
    dirs = halton_directions(1024)
    bins = HaltonBins(dirs)
    pos = np.zeros(3)
    pts = np.array([dirs[7] * 3.0, dirs[7] * 2.0, dirs[9] * 10.0, dirs[11] * 4.0])
    out, covered = bin_points(bins, 1024, pos, pts, np.array([True, True, False, True]), 10.0)
    assert out[7] == pytest.approx(2.0) and out[9] == 10.0 and out[11] == pytest.approx(4.0)
    assert covered[[7, 9, 11]].all() and covered.sum() == 3 and (out[~covered] == 10.0).all()


class Obs:
    def __init__(self, position, origin, dirs, dist, t):
        self.position_m, self.ray_origin_m = np.asarray(position, float), np.asarray(origin, float)
        self.ray_dirs = dirs
        self.ray_distance_m, self.max_range_m, self.time_s = np.asarray(dist, float), 10.0, t


def test_ray_memory_passes_the_paper_sensor_through_and_remembers_for_its_horizon():
    dirs = halton_directions(1024)
    mem = RayMemory(dirs, RayMemoryConfig(horizon_s=1.0))
    d = np.linspace(1.0, 9.0, 1024)
    assert mem.ranges(Obs([1, 2, 3], [1, 2, 3], dirs, d, 0.0)) is not None
    assert np.array_equal(mem.ranges(Obs([1, 2, 3], [1, 2, 3], dirs, d, 0.0)), d)
    # a camera-like frame seeing one wall point straight ahead, then a frame looking away
    ahead = np.array([[1.0, 0.0, 0.0]])
    first = mem.ranges(Obs([0, 0, 0], [0, 0, 0], ahead, [3.0], 0.0))
    i = int(np.argmax(dirs @ ahead[0]))
    assert first[i] == pytest.approx(3.0)
    behind = np.array([[-1.0, 0.0, 0.0]])
    later_in = mem.ranges(Obs([0.5, 0, 0], [0.5, 0, 0], behind, [10.0], 0.5))
    assert later_in[i] == pytest.approx(2.5, abs=0.02)                 # the wall, re-projected by odometry
    gone = mem.ranges(Obs([0.5, 0, 0], [0.5, 0, 0], behind, [10.0], 1.6))
    assert gone[i] == 10.0                                              # forgotten after the horizon
    none = RayMemory(dirs).ranges(Obs([0.5, 0, 0], [0.5, 0, 0], behind, [10.0], 0.5))
    assert (none == 10.0).all()


# ---------------------------------------------------------------- configs and the CLI


def test_new_fields_leave_earlier_config_hashes_alone():
    """Hashes recorded before the fidelity fields existed (CSV rows in results/) still match."""
    base = resolve_config([("world.spec", "sphere_box:120"), ("planner.name", "ffn")])
    assert base.identity_hash() == "e96bb796a7f85b03"
    quad = resolve_config([("world.spec", "sphere_box:120"), ("planner.name", "baseline"),
                           ("vehicle.dynamics", "quadrotor")])
    assert quad.identity_hash() == "d42f1239a4e36615"
    lidar = resolve_config([("world.spec", "sphere_box:120"), ("planner.name", "ffn"),
                            ("sensor.pattern", "lidar")])
    assert lidar.identity_hash() != base.identity_hash()
    assert "pattern" in lidar.identity()["sensor"] and "pattern" not in base.identity()["sensor"]


def test_turn_rungs_change_only_the_turn_rate():
    """Each ``BASE+turnN`` rung flies its base rung's config with only the goal direction's turn
    rate set to N rad/s, for the body-lever rungs with and without the network's body input."""
    study = Study("sphere_box:120", max_steps=1000)
    for base in ("point+body", "full+body+predict", "point+body+net", "full+body+predict+net"):
        b = cell_config(study, RUNGS[base], "rnn")
        for tag, rate in (("turn2", 2.0), ("turn4", 4.0), ("turn8", 8.0)):
            c = cell_config(study, RUNGS[f"{base}+{tag}"], "rnn")
            assert c.planner.goal.turn_rate_max_radps == rate
            assert replace(c, planner=replace(c.planner, goal=b.planner.goal)) == b
            assert c.identity_hash() != b.identity_hash()


def test_goal_gain_rungs_scale_alpha_and_beta_together():
    """Each ``BASE+goalN`` rung flies its base rung's config (``point`` being the paper's) with only
    the goal attractor's alpha and beta scaled by one factor, so the terminal speed alpha/beta is
    rmp_dl's; the hash of one is the one its CSV in results/fidelity/sb120_confirm records."""
    study = Study("sphere_box:120", max_steps=1000)
    default = cell_config(study, RUNGS["paper"], "ffn_body64_hold").planner.goal
    for base in ("point", "point+body", "full+body+predict+turn2", "full+body+predict+net+turn2"):
        b = cell_config(study, RUNGS["paper" if base == "point" else base], "ffn_body64_hold")
        for tag, scale in (("goal15", 1.5), ("goal20", 2.0)):
            c = cell_config(study, RUNGS[f"{base}+{tag}"], "ffn_body64_hold")
            g = c.planner.goal
            assert (g.alpha, g.beta) == (default.alpha * scale, default.beta * scale)
            assert math.isclose(g.alpha / g.beta, default.alpha / default.beta)
            assert replace(c, planner=replace(c.planner, goal=b.planner.goal)) == b
    confirm = Study("sphere_box:120:2000", seed=2, max_steps=1000)
    assert cell_config(confirm, RUNGS["point+body+net+turn2+goal15"],
                       "ffn_body64_hold").identity_hash() == "30d63789a1d84af0"


def test_levered_ladder_adds_only_the_body_levers():
    """Each rung of the ``levered`` group is its quadrotor rung plus the 0.1 m body in the policies
    and the network, with latency compensation exactly where the rung has latency; its top is the
    committed full-realism lever rung (the hash in results/fidelity/sb120's CSV)."""
    study = Study("sphere_box:120", max_steps=1000)
    for base, lev in zip(QUAD_LADDER, LEVERED_LADDER, strict=False):
        b, c = cell_config(study, base, "ffn"), cell_config(study, lev, "ffn")
        assert c.vehicle == b.vehicle and c.sensor == b.sensor
        assert (c.planner.body.radius_m, c.planner.body.for_network) == (0.1, True)
        assert c.loop.predict_latency == (b.loop.latency_steps > 0)
    assert len(LEVERED_LADDER) == len(QUAD_LADDER) - 1
    assert GROUPS["levered"][-1] == "full+body+predict+net"
    top = cell_config(study, RUNGS["full+body+predict+net"], "ffn_body64_hold")
    assert top.identity_hash() == "155a3988d8c6fbf0"
    margin = cell_config(study, RUNGS["full+body+predict+net+margin3"], "ffn_body64_hold")
    assert margin.planner.body.obstacle_radius_m == pytest.approx(0.13)
    assert margin.identity_hash() != top.identity_hash()


def test_noise_draw_redraws_the_noise_over_the_same_episodes():
    """``world.noise_draw`` 0 is the recorded noise stream (the committed full-realism cell's hash
    stands); another draw changes the stream (ray noise, state noise, wind) but not the start/goal."""
    from dataclasses import replace

    from sim.eval.flight import episode_of, noise_rng
    study = Study("sphere_box:120", max_steps=1000)
    top = replace(cell_config(study, RUNGS["full+body+predict+net"], "ffn_body64_hold"), episode=3)
    assert top.world.noise_draw == 0 and top.identity_hash() == "155a3988d8c6fbf0"
    other = replace(top, world=replace(top.world, noise_draw=1))
    assert other.identity_hash() != top.identity_hash()
    recorded = noise_rng(top).standard_normal(4)
    np.testing.assert_array_equal(recorded, np.random.default_rng([0, 3, 1]).standard_normal(4))
    assert np.abs(noise_rng(other).standard_normal(4) - recorded).min() > 1e-6
    a, b = episode_of(top), episode_of(other)
    np.testing.assert_array_equal(a.start_m, b.start_m)
    np.testing.assert_array_equal(a.goal_m, b.goal_m)


def test_every_rung_resolves_for_every_planner_kind():
    study = Study("sphere_box:120")
    for rung in RUNGS.values():
        for planner in ("baseline", "ffn", "rnn"):
            if lever_applies(rung, planner):
                cfg = cell_config(study, rung, planner)
                assert cfg.world.spec == "sphere_box:120" and cfg.planner.name == planner
    assert lever_applies(RUNGS["depth_camera+view"], "baseline")
    assert not lever_applies(RUNGS["depth_camera+memory"], "rrt_star")    # map-based: no ray memory
    full = cell_config(study, RUNGS["full"], "ffn")
    assert full.vehicle.params.plan_from == "state" and full.vehicle.params.wind.mean_speed_mps == 2.0
    assert full.loop.latency_steps == 1 and full.loop.state_noise.position_std_m == 0.05
    assert [r.name for r in select_rungs("scan")] == GROUPS["scan"]
    with pytest.raises(KeyError, match="unknown rung"):
        select_rungs("paper,warp_drive")


def test_fidelity_cli_flies_pairs_and_reports(tmp_path, capsys):
    out = tmp_path / "fid"
    args = ["--world", "sphere_box:40", "--planners", "baseline", "--rungs", "paper,lidar", "--runs", "2",
            "--max-steps", "60", "--jobs", "1", "--out", str(out)]
    assert fidelity_main(args) == 0
    text = (out / "fidelity.md").read_text()
    assert "| lidar |" in text and "| paper |" in text and (out / "fidelity.png").is_file()
    assert len((out / "lidar" / "baseline.csv").read_text().splitlines()) == 3
    assert fidelity_main(args + ["--report-only"]) == 0
    # paired with another rung: its own file; the paper table stays as it was
    paper_table = (out / "fidelity.md").read_text()
    assert fidelity_main(args + ["--report-only", "--against", "lidar"]) == 0
    vs = (out / "fidelity_vs_lidar.md").read_text()
    assert "Δ vs lidar" in vs and "| paper |" in vs and (out / "fidelity.md").read_text() == paper_table
    assert fidelity_main(["--rungs", "warp_drive", "--out", str(out)]) == 2
    assert "unknown rung" in capsys.readouterr().err
    # a later run of one rung into the folder adds its rows and keeps the table's others
    one = ["--world", "sphere_box:40", "--planners", "baseline", "--rungs", "rate_10hz", "--runs", "2",
           "--max-steps", "60", "--jobs", "1", "--out", str(out)]
    assert fidelity_main(one) == 0
    kept = (out / "fidelity.md").read_text()
    assert all(f"| {r} |" in kept for r in ("paper", "lidar", "rate_10hz"))
    assert "| lidar |" not in capsys.readouterr().out   # what it prints: this run's cells


def test_fidelity_cli_bad_override_writes_nothing(tmp_path, capsys):
    """A bad ``--set`` value is a one-line error and exit 2, and no cell folder is left behind."""
    out = tmp_path / "fid"
    args = ["--world", "sphere_box:40", "--planners", "baseline", "--rungs", "paper,lidar", "--runs", "1",
            "--max-steps", "20", "--jobs", "1", "--out", str(out), "--set", "planner.body.lead_s=-1"]
    assert fidelity_main(args) == 2
    err = capsys.readouterr().err
    assert "lead_s must be finite and >= 0" in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_batch_backend_refuses_what_only_the_loop_flies():
    from sim.configtree import ConfigError
    from sim.eval.batch import check_supported, fidelity_keys
    from sim.eval.flight import build_planner

    plain = resolve_config([("world.spec", "sphere_box:120"), ("planner.name", "baseline")])
    assert fidelity_keys(plain) == []
    late = resolve_config([("world.spec", "sphere_box:120"), ("planner.name", "baseline"),
                           ("loop.latency_steps", 1), ("sensor.pattern", "lidar"),
                           ("planner.goal.turn_rate_max_radps", 4.0)])
    keys = "loop.latency_steps, planner.goal.turn_rate_max_radps, sensor.pattern"
    with pytest.raises(ConfigError, match=keys):
        check_supported(late, build_planner(late.planner))


# ---------------------------------------------------------------- hulls against the mesh


def _cube(edge_m: float, centre=(2.0, 2.0, 2.0)):
    import trimesh

    from scenes.world import TriMesh

    tm = trimesh.creation.box(extents=(edge_m,) * 3)
    return TriMesh(tm.vertices + np.asarray(centre), tm.faces, f"cube{edge_m}")


def test_surface_distance_matches_the_analytic_cube_distance():
    from scenes.hullcheck import SurfaceDistance

    surface = SurfaceDistance((_cube(1.0),), spacing_m=0.01)
    rng = np.random.default_rng(0)
    p = rng.uniform(0.5, 3.5, (500, 3))
    q = np.abs(p - 2.0) - 0.5                                    # box SDF, half-edge 0.5
    exact = np.abs(np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0))
    assert np.abs(surface(p) - exact).max() < 0.015          # random samples: gaps up to ~ the spacing


def test_an_oversized_hull_overfills_by_the_analytic_volume():
    """A 1.2 m hull around a 1 m mesh cube: the part farther than 0.05 m from the cube is the hull less
    the cube's 0.05 m Minkowski sum, a^3 + 6 a^2 r + 3 pi a r^2 + 4/3 pi r^3."""
    from scenes.fields import compute_esdf
    from scenes.hullcheck import SurfaceDistance, hull_overfill
    from scenes.registry import WorldSpec
    from scenes.scene import Scene
    from scenes.world import Box, World

    mesh, hull = _cube(1.0), _cube(1.2)
    # the solid box gives the ESDF its sign (a scan's unobserved inside reads negative, as here)
    world = World("cube", (0.0, 0.0, 0.0), (4.0, 4.0, 4.0), (Box((2.0, 2.0, 2.0), (1.0, 1.0, 1.0)),), (mesh,))
    scene = Scene(WorldSpec("mjcf", "cube"), world, (hull,), compute_esdf(world))
    a, r = 1.0, 0.05
    inflated = a**3 + 6 * a * a * r + 3 * math.pi * a * r * r + 4 / 3 * math.pi * r**3
    expect = (1.2**3 - inflated) / 1.2**3
    fill = hull_overfill(scene, SurfaceDistance((mesh,)), margin_m=r, per_hull=20000)
    assert fill.hull_volume_m3 == pytest.approx(1.728, rel=1e-9)
    assert fill.fraction == pytest.approx(expect, abs=0.03)
    tight = hull_overfill(Scene(WorldSpec("mjcf", "cube"), world, (mesh,), scene.esdf),
                          SurfaceDistance((mesh,)), margin_m=r, per_hull=4000)
    assert tight.fraction == 0.0


def test_phantom_cli_refuses_a_world_without_hulls(capsys):
    from sim.phantom import main as phantom_main

    assert phantom_main(["--world", EMPTY, "--runs", "1"]) == 2
    assert "contact hulls" in capsys.readouterr().err


def test_unseen_directions_read_as_near_obstacles_until_seen():
    dirs = halton_directions(1024)
    mem = RayMemory(dirs, RayMemoryConfig(horizon_s=1.0, unseen_m=1.0))
    ahead, i = np.array([[1.0, 0.0, 0.0]]), int(np.argmax(dirs[:, 0]))
    first = mem.ranges(Obs([0, 0, 0], [0, 0, 0], ahead, [10.0], 0.0))       # free straight ahead
    assert first[i] == 10.0 and np.sum(first == 1.0) == 1023                 # all else unseen: 1 m
    behind = np.array([[-1.0, 0.0, 0.0]])
    later = mem.ranges(Obs([0.1, 0, 0], [0.1, 0, 0], behind, [10.0], 0.5))
    j = int(np.argmax(-dirs[:, 0]))
    assert later[i] == 10.0 and later[j] == 10.0 and np.sum(later == 1.0) == 1022   # ahead still seen
    gone = mem.ranges(Obs([0.1, 0, 0], [0.1, 0, 0], behind, [10.0], 1.6))
    assert gone[i] == 1.0                                                     # seen too long ago


def test_paired_files_pairs_two_folders_episode_by_episode(tmp_path):
    """Hand-counted: 4 common episodes, ref solves 0,1,2 and this 1,2,3 -> +0 [lost 1, gained 1];
    a common episode with another goal is refused."""
    from sim.eval.fidelity import EPISODE_KEYS, paired_files

    def write(name, outcomes, goal_x=9.0):
        path = tmp_path / name
        head = ["episode", *EPISODE_KEYS, "outcome", "wall_s"]   # read_rows keeps complete rows
        lines = [",".join(head)] + [",".join([str(i), "1", "1", "1", str(goal_x), "9", "9", o, "1.0"])
                                    for i, o in enumerate(outcomes)]
        path.write_text("\n".join(lines) + "\n")
        return path

    mine = write("a.csv", ["collision", "success", "success", "success", "success"])
    ref = write("b.csv", ["success", "success", "success", "timeout"])
    p = paired_files(mine, ref)
    assert (p["n"], p["lost"], p["gained"], p["delta"]) == (4, 1, 1, 0.0)
    assert p["rate"] == (0.75, 0.75) and p["collisions"] == (1, 0) and p["p"] == 1.0
    with pytest.raises(ValueError, match="different episodes"):
        paired_files(mine, write("c.csv", ["success"], goal_x=8.0))


def test_run_flag_rung_flies_the_committed_cells_config():
    """``--rung NAME`` on the run CLIs resolves to exactly the config of that rung's ``sim.fidelity``
    cell (the hash in results/fidelity/sb120's committed +turn2 CSV), a later ``--set`` wins over
    the rung, and an unknown rung is a one-line ``ConfigError``."""
    import argparse

    from sim.config import add_run_arguments, config_from_args
    from sim.configtree import ConfigError
    ap = argparse.ArgumentParser()
    add_run_arguments(ap, single=False)
    cli = ["--world", "sphere_box:120", "--planner", "ffn_body64_hold", "--max-steps", "1000"]
    cfg = config_from_args(ap.parse_args(cli + ["--rung", "full+body+predict+net+turn2"]))
    cell = cell_config(Study("sphere_box:120", max_steps=1000), RUNGS["full+body+predict+net+turn2"],
                       "ffn_body64_hold")
    assert cfg.identity_hash() == cell.identity_hash() == "a3a39e2a521b6a92"
    later_set = config_from_args(ap.parse_args(cli + ["--rung", "full+body+predict+net+turn2", "--set",
                                                      "planner.goal.turn_rate_max_radps=4"]))
    assert later_set.planner.goal.turn_rate_max_radps == 4.0 and later_set.vehicle.dynamics == "quadrotor"
    with pytest.raises(ConfigError, match="unknown rung 'warp_drive'"):
        config_from_args(ap.parse_args(cli + ["--rung", "warp_drive"]))
