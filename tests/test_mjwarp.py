"""MuJoCo Warp rays (sim.sensing.mjwarp) against MuJoCo's C ``mj_multiRay`` (the CPU sensor): primitives
with the vehicle excluded, rotated boxes, meshes through the BVH, and whole batch-loop episodes flown
on Warp rays against the per-episode loop. Runs on Warp's CPU backend (kernels compile once, ~30 s
each, cached under ~/.cache/warp)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import trimesh
import warp as wp

from scenes.generators import sphere_box
from scenes.mjcf import GROUP_PRIMITIVE, compile_world
from scenes.world import TriMesh, World
from sim import evaluate
from sim.config import resolve_config
from sim.configtree import ConfigError
from sim.eval.batch import Lockstep, run_batch
from sim.eval.flight import episode_of, fly
from sim.sensing.backends import CpuRays, ray_backend
from sim.sensing.mjwarp import WarpRays, warp_device
from sim.sensing.rays import DEFAULT_SENSOR, RaySensor, finalize
from tests.test_sensor import free_points, rotated_world, with_vehicle

pytestmark = pytest.mark.slow


def _compare(sensor: RaySensor, origins: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(warp, cpu) readings (B, N) m of ``sensor``'s rays from ``origins``."""
    got = finalize(WarpRays(sensor).read_batch(origins), DEFAULT_SENSOR)[0]
    want = finalize(CpuRays(sensor).read_batch(origins), DEFAULT_SENSOR)[0]
    return got, want


def _assert_float32_close(got: np.ndarray, want: np.ndarray) -> None:
    err = np.abs(got - want)
    assert err.max() < 1e-3                       # float32 on a grazing ray
    assert np.quantile(err, 0.999) < 1e-4
    assert (want < DEFAULT_SENSOR.max_range_m).mean() > 0.2   # the rays hit things: the test can fail


def test_warp_rays_match_mj_multiray_with_the_vehicle_excluded():
    world = sphere_box(20, 0)
    origins = free_points(world, 60, seed=12)
    model, vid = with_vehicle(world, free_points(world, 1, seed=13, margin_m=1.2)[0], 1.0, GROUP_PRIMITIVE)
    got, want = _compare(RaySensor(model, exclude_body=vid), origins)
    _assert_float32_close(got, want)
    seen = finalize(WarpRays(RaySensor(model)).read_batch(origins), DEFAULT_SENSOR)[0]
    assert np.abs(seen - want).max() > 0.5         # without the exclusion the vehicle is in view


def test_warp_rays_match_mj_multiray_on_rotated_boxes():
    world = rotated_world(3)
    got, want = _compare(RaySensor(compile_world(world)), free_points(world, 40, seed=4))
    _assert_float32_close(got, want)


def test_warp_rays_match_mj_multiray_on_meshes_through_the_bvh():
    ico = trimesh.creation.icosphere(3, 1.5).apply_translation((4.0, 5.0, 5.0))
    box = trimesh.creation.box((1.0, 6.0, 4.0)).apply_translation((7.0, 5.0, 5.0))
    room = trimesh.creation.box((10.0, 10.0, 10.0)).apply_translation((5.0, 5.0, 5.0))
    room.invert()                                   # a closed room seen from inside: every ray hits
    meshes = tuple(TriMesh(m.vertices, m.faces, n) for m, n in ((ico, "ico"), (box, "box"), (room, "room")))
    model = compile_world(World("meshes", (0, 0, 0), (10, 10, 10), meshes=meshes))
    origins = np.random.default_rng(5).uniform((0.5, 0.5, 0.5), (2.4, 9.5, 9.5), (30, 3))
    got, want = _compare(RaySensor(model), origins)
    _assert_float32_close(got, want)


def test_batch_loop_on_warp_rays_reproduces_the_loop(scene_cache):
    cfg = resolve_config([("world.spec", "sphere_box:120"), ("world.field.voxel_m", "0.2"),
                          ("planner.name", "baseline"), ("loop.max_steps", "280")])
    episodes = [episode_of(replace(cfg, episode=i)) for i in (0, 4, 9)]
    loop = [fly(replace(cfg, episode=ep.index), ep) for ep in episodes]
    batch = run_batch(cfg, episodes, rays=ray_backend("warp", "cpu"))
    assert [(b.outcome, b.steps) for b in batch] == [(a.outcome, a.steps) for a in loop]
    assert {a.outcome.value for a in loop} == {"success", "timeout"}
    for a, b in zip(loop, batch, strict=True):
        np.testing.assert_allclose(b.positions_m, a.positions_m, rtol=0, atol=1e-3)


@pytest.mark.parametrize("planner", ["baseline", "ffn"])
def test_torch_plan_on_warp_ranges_left_on_the_device_flies_the_loops_outcomes(scene_cache, planner):
    cfg = resolve_config([("world.spec", "sphere_box:120"), ("world.field.voxel_m", "0.2"),
                          ("planner.name", planner), ("loop.max_steps", "280")])
    episodes = [episode_of(replace(cfg, episode=i)) for i in (0, 4, 9)]
    loop = [fly(replace(cfg, episode=ep.index), ep) for ep in episodes]
    batch = Lockstep(cfg, episodes, rays=ray_backend("warp", "cpu"), rmp="torch")
    assert batch.rays_on_device                    # Warp's ranges go to the torch plan as tensors
    got = batch.run()
    assert [(b.outcome, b.steps) for b in got] == [(a.outcome, a.steps) for a in loop]
    for a, b in zip(loop, got, strict=True):
        np.testing.assert_allclose(b.positions_m, a.positions_m, rtol=0, atol=1e-3)


def test_devices_and_backends_are_checked():
    if wp.is_cuda_available():
        assert warp_device("gpu") == "cuda:0"
    else:
        with pytest.raises(ValueError, match="no CUDA device"):
            warp_device("gpu")
    with pytest.raises(ValueError, match="unknown device"):
        warp_device("tpu")
    with pytest.raises(ConfigError, match="unknown ray backend"):
        ray_backend("optix")


def test_evaluate_rays_need_the_batch_backend(tmp_path, capsys):
    argv = ["--world", "sphere_box:120", "--ray-backend", "warp", "--runs", "1",
            "--out", str(tmp_path / "w.csv")]
    assert evaluate.main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--backend batch" in err[0]
