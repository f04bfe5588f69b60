"""Reading a frame from the planner's own position (``BodyConfig.reexpress``, ``EpisodeConfig
.frame_origin``; issue 14, thirty-first session): hand-solved shifts, an analytic plane, the loop's
pose stamps and the rungs that carry them."""

from __future__ import annotations

import numpy as np
import pytest

from planner.base import Observation, PlanStep
from planner.reactive import RmpPlanner, StraightLineDirection, frame_offset
from planner.sweep import BodyConfig, network_ranges, reexpressed_ranges, swept_sphere_ranges
from scenes.halton import halton_directions
from scenes.scene import load_scene
from sim.config import resolve_config
from sim.eval.rungs import RUNGS
from sim.loop import EpisodeConfig, StateNoiseConfig, run_episode
from sim.sensing.rays import RaySensor, SensorConfig
from sim.vehicles import Quadrotor, QuadrotorConfig
from tests.test_sweep import MISS, R
from tests.test_sweep import _wall as _floor  # ranges from a point that far above a plane


def test_reexpressed_ranges_hand_solved():
    """A hit head-on moves by the offset along its ray; a miss, a NaN and a range past zero stay
    what they must be."""
    dirs = np.array([[0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    d = np.array([0.5, MISS, np.nan, 0.02])
    offset = np.array([0.0, 0.3, 0.05])   # the sensor 5 cm above and 0.3 m beside the planner
    got = reexpressed_ranges(dirs, d, offset, MISS)
    assert got[0] == pytest.approx(0.45)   # the planner is 5 cm nearer the floor
    assert got[1] == MISS and np.isnan(got[2])
    assert got[3] == pytest.approx(0.07)   # the ceiling 5 cm farther
    assert reexpressed_ranges(dirs[3:], np.array([0.02]), -offset, MISS)[0] == 0.0  # held at 0


def test_swept_ranges_from_the_planner_read_its_own_inflated_plane():
    """A floor 0.4 m under the sensor, the planner 0.1 m lower: the body's head-on swept range from
    the planner is 0.3 - R (analytic), to the Halton samples' resolution; read as cast (no offset)
    it is 0.4 - R, and a zero offset changes nothing."""
    dirs = halton_directions(1024)
    d = _floor(dirs, 0.4)
    offset = np.array([0.0, 0.0, 0.1])
    got = swept_sphere_ranges(dirs, d, R, MISS, cutoff_m=2.4, offset_m=offset)
    exact = _floor(dirs, 0.3 - R)
    near = exact < 0.3
    assert near.sum() > 100
    err = np.abs(got[near] - exact[near])
    assert err.mean() < 0.005 and err.max() < 0.06
    cast = swept_sphere_ranges(dirs, d, R, MISS, cutoff_m=2.4)
    assert np.abs(cast[near] - exact[near]).mean() > 0.05
    np.testing.assert_array_equal(swept_sphere_ranges(dirs, d, R, MISS, 2.4, np.zeros(3)), cast)
    body = BodyConfig(R, for_network=True)
    np.testing.assert_allclose(network_ranges(dirs, d, body, MISS, offset)[near], exact[near], atol=0.06)


def _planner(**body) -> RmpPlanner:
    p = RmpPlanner("baseline", StraightLineDirection(), body=BodyConfig(R, near_field_m=0.6, **body))
    p.reset(None, np.array([5.0, 0.0, 0.3]))
    return p


def test_planner_reads_the_frame_from_where_it_is():
    """Rays cast 0.1 m above the planner over a floor: with ``reexpress`` the obstacle term is the
    one a frame cast at the planner would give (within the first-order error of the far rays),
    without it the term of a planner 0.1 m higher; a frame cast where the planner is changes
    nothing."""
    dirs = halton_directions(1024)
    here = np.array([0.0, 0.0, 0.3])
    above = Observation(here, np.zeros(3), dirs, _floor(dirs, 0.4), MISS, ray_origin_m=here + [0, 0, 0.1])
    at = Observation(here, np.zeros(3), dirs, _floor(dirs, 0.3), MISS)
    want = _planner().step(at).terms[0].f
    got = _planner(reexpress=True).step(above).terms[0].f
    stale = _planner().step(above).terms[0].f
    assert abs(got[2] - want[2]) < 0.05 * abs(want[2]) < abs(stale[2] - want[2]) / 2
    assert abs(stale[2] - want[2]) > 3 * abs(got[2] - want[2])
    np.testing.assert_array_equal(_planner(reexpress=True).step(at).terms[0].f, want)
    assert frame_offset(at) is None and frame_offset(above) == pytest.approx([0, 0, 0.1])


class _Recorder:
    """A planner that hovers (zero command) and records what it is handed."""

    name = "recorder"

    def reset(self, scene, goal_m, geodesic=None):
        self.obs = []

    def step(self, obs):
        self.obs.append(obs)
        return PlanStep(accel_mps2=np.zeros(3), terms=(), query_s=0.0)


@pytest.mark.parametrize("origin", ["planner", "estimate", "true"])
def test_frames_carry_the_pose_they_are_stamped_with(scene_cache, origin):
    """The quadrotor plans from a reference pulled toward a noisy estimate; each frame is stamped
    with the planner's state, the measured body position (off the truth by the 0.05 m noise), or
    the body's true position (where the sensor was)."""
    scene = load_scene("sphere_box:0:0")
    vehicle = Quadrotor(scene, QuadrotorConfig(plan_from="state"))
    sensor = RaySensor(vehicle.model, SensorConfig(n_rays=16))
    cfg = EpisodeConfig(max_steps=15, state_noise=StateNoiseConfig(0.05, 0.0), frame_origin=origin)
    planner = _Recorder()
    result = run_episode(scene, planner, vehicle, sensor, [5.0, 5.0, 5.0], [8.0, 5.0, 5.0], cfg,
                         rng=np.random.default_rng(4))
    stamps = np.array([o.ray_origin_m for o in planner.obs])
    plan = np.array([o.position_m for o in planner.obs])
    truth = result.positions_m[:-1]
    if origin == "planner":
        np.testing.assert_array_equal(stamps, plan)
    elif origin == "true":
        np.testing.assert_allclose(stamps, truth, atol=1e-12)
    else:
        err = stamps - truth
        assert 0.02 < err.std() < 0.08 and np.abs(stamps - plan).max() > 0.01


def test_frame_origin_is_checked_and_the_rungs_set_both_halves():
    with pytest.raises(ValueError, match="frame_origin"):
        EpisodeConfig(frame_origin="gps")
    base = resolve_config([("planner.name", "baseline"), *RUNGS["full+body+predict+near6"].overrides])
    for tag, pose in (("reexpress", "estimate"), ("reexpress_true", "true")):
        cfg = resolve_config([("planner.name", "baseline"),
                              *RUNGS[f"full+body+predict+near6+{tag}"].overrides])
        assert cfg.planner.body.reexpress and cfg.loop.frame_origin == pose
        assert cfg.identity_hash() != base.identity_hash()
        assert cfg.planner.body.near_field_m == base.planner.body.near_field_m == 0.6
    assert not base.planner.body.reexpress and base.loop.frame_origin == "planner"
