"""World model, generators, spec registry, start/goal sampling, scene cache and bad input."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from scenes.fields import FieldConfig, compute_esdf, compute_geodesic
from scenes.generators import DEFAULT_GENERATOR, FIXED_GOAL_M, FIXED_START_M, generate, planes, sphere_box
from scenes.geometry import sdf_primitive, sdf_primitives
from scenes.registry import ACCEPTED_FORMS, WorldSpec, WorldSpecError, parse_world_spec
from scenes.sampling import (
    episode_rng,
    fixed_episode,
    line_of_sight,
    sample_random_episode,
)
from scenes.scene import load_scene
from scenes.world import Box, Sphere, TriMesh, VoxelGrid, World

SEEDS = range(30)
N = 150


def _obstacles(w: World):
    """The generated obstacles, without the boundary walls (listed last)."""
    return w.primitives[: len(w.primitives) - w.meta["n_walls"]]


# ---------------------------------------------------------------- generators


@pytest.mark.parametrize("kind", ["sphere_box", "planes"])
def test_counts_and_walls(kind):
    w = generate(kind, 37, seed=3)
    assert w.meta["n_obstacles"] == 37 and w.meta["n_requested"] == 37 and w.meta["n_walls"] == 6
    assert len(w.primitives) == 43
    lo, hi = DEFAULT_GENERATOR.limits_min_m, DEFAULT_GENERATOR.limits_max_m
    walls = w.primitives[-6:]
    # The six walls close the cube: a point just outside each face is inside exactly one wall.
    for axis in range(3):
        for side in (lo - 0.1, hi + 0.1):
            p = np.full(3, 0.5 * (lo + hi))
            p[axis] = side
            assert sum(sdf_primitive(p, b)[0] < 0 for b in walls) == 1
    inner = np.random.default_rng(0).uniform(lo, hi, (500, 3))
    assert (sdf_primitives(inner, walls) >= 0).all()
    assert generate(kind, 0, seed=1).meta["n_obstacles"] == 0


def test_sphere_box_statistics():
    prims = [p for s in SEEDS for p in _obstacles(sphere_box(N, s))]
    boxes = [p for p in prims if isinstance(p, Box)]
    spheres = [p for p in prims if isinstance(p, Sphere)]
    n = len(prims)
    assert n == N * len(SEEDS)
    assert abs(len(boxes) / n - 0.5) < 4 * np.sqrt(0.25 / n)  # 50/50 split, 4 sigma
    edges = np.array([b.size_m for b in boxes])
    assert np.allclose(edges, edges[:, :1])  # cubes
    radii = np.array([s.radius_m for s in spheres])
    for x, mean, std in ((edges[:, 0], 2.0, 0.2), (radii, 1.0, 0.2)):
        assert abs(x.mean() - mean) < 4 * std / np.sqrt(len(x))
        assert abs(x.std() - std) < 0.02
    assert all(b.quat_wxyz == (1.0, 0.0, 0.0, 0.0) for b in boxes)
    centers = np.array([p.center_m for p in prims])
    assert centers.min() >= -0.2 and centers.max() <= 10.2
    assert (centers.min(0) < 0.3).all() and (centers.max(0) > 9.7).all()  # uniform over the cube


def test_plane_statistics():
    prims = [p for s in SEEDS for p in _obstacles(planes(N, s))]
    assert all(isinstance(p, Box) for p in prims)
    sizes = np.array([p.size_m for p in prims])
    thin = sizes == DEFAULT_GENERATOR.plane_thickness_m
    assert (thin.sum(1) >= 1).all()
    normal_axis = np.argmax(thin, axis=1)
    counts = np.bincount(normal_axis, minlength=3)
    assert stats.chisquare(counts).pvalue > 1e-3  # normal axis uniform over x, y, z
    sides = sizes[~thin]
    assert len(sides) == 2 * len(prims)
    # N(3.0, 2.0) clipped at 0.05: P(clipped) = Phi(-1.475), median 3.0, IQR 2 * 0.6745 * 2.0.
    p_clip = stats.norm.cdf(0.05, 3.0, 2.0)
    assert abs(np.mean(sides == 0.05) - p_clip) < 4 * np.sqrt(p_clip * (1 - p_clip) / len(sides))
    assert sides.min() >= 0.05
    assert abs(np.median(sides) - 3.0) < 0.1
    q1, q3 = np.percentile(sides, [25, 75])
    assert abs((q3 - q1) - 2 * 0.6745 * 2.0) < 0.15
    centers = np.array([p.center_m for p in prims])
    assert centers.min() >= -0.2 and centers.max() <= 10.2


@pytest.mark.parametrize("kind", ["sphere_box", "planes"])
def test_determinism(kind):
    assert generate(kind, 40, 5).to_json() == generate(kind, 40, 5).to_json()
    assert generate(kind, 40, 5).content_hash() != generate(kind, 40, 6).content_hash()


@pytest.mark.parametrize("kind", ["sphere_box", "planes"])
def test_keepout_skips_without_resampling(kind):
    start, goal = np.array(FIXED_START_M), np.array(FIXED_GOAL_M)
    n_skipped = 0
    for seed in range(10):
        full = _obstacles(generate(kind, 200, seed))
        kept = _obstacles(generate(kind, 200, seed, start_m=start, goal_m=goal))
        for p in kept:
            assert sdf_primitive(start, p)[0] >= 0.5 and sdf_primitive(goal, p)[0] >= 0.5
        # Skipped, not resampled: the kept obstacles are the far-enough ones of the full world, in order.
        expected = [p for p in full if sdf_primitive(start, p)[0] >= 0.5 and sdf_primitive(goal, p)[0] >= 0.5]
        assert kept == tuple(expected)
        n_skipped += len(full) - len(kept)
    assert n_skipped > 0


# ---------------------------------------------------------------- world JSON


def test_world_json_round_trip_with_mesh_and_voxels():
    rng = np.random.default_rng(0)
    mesh = TriMesh(rng.normal(size=(10, 3)), rng.integers(0, 10, (7, 3)), name="m")
    occ = VoxelGrid((0.5, -1.0, 2.0), 0.05, rng.random((5, 6, 7)) < 0.3)
    w = World("w", (0.0, -1.0, 2.0), (3.0, 4.0, 5.5),
              (Sphere((1.0, 2.0, 3.0), 0.7), Box((0.1, 0.2, 0.3), (1.0, 2.0, 0.5), (0.9, 0.1, 0.3, 0.3))),
              (mesh,), occ, {"kind": "test", "n": 3})
    back = World.from_json(w.to_json())
    assert back.to_json() == w.to_json() and back.content_hash() == w.content_hash()
    assert back.primitives == w.primitives and back.meta == w.meta
    assert np.array_equal(back.meshes[0].vertices_m, mesh.vertices_m)
    assert np.array_equal(back.meshes[0].faces, mesh.faces) and back.meshes[0].name == "m"
    assert back.occupancy.occupied.shape == (5, 6, 7)
    assert np.array_equal(back.occupancy.occupied, occ.occupied)
    assert back.occupancy.origin_m == occ.origin_m and back.occupancy.voxel_m == occ.voxel_m


# ---------------------------------------------------------------- registry


def test_spec_generated_forms():
    assert parse_world_spec("sb120") == WorldSpec("sphere_box", "sphere_box:120:0", 120, 0)
    assert parse_world_spec("sphere_box:120") == parse_world_spec("sb120")
    assert parse_world_spec(" sphere_box:120:7 ") == WorldSpec("sphere_box", "sphere_box:120:7", 120, 7)
    assert parse_world_spec("planes:50") == WorldSpec("planes", "planes:50:0", 50, 0)
    assert parse_world_spec("pl50") == parse_world_spec("planes:50:0")
    assert parse_world_spec("planes:50:3").seed == 3 and parse_world_spec("sb5").is_generated


def test_spec_scans_and_paths(tmp_path):
    assert parse_world_spec("bf") == WorldSpec("scan", "bundlefusion_apt0")
    assert parse_world_spec("bundlefusion_apt0") == parse_world_spec("bf")
    assert parse_world_spec("sun3d") == WorldSpec("scan", "sun3d")
    for name, kind in (("room.ply", "mesh"), ("room.OBJ", "mesh"), ("room.stl", "mesh"), ("s.xml", "mjcf")):
        (tmp_path / name).write_text("x")
        s = parse_world_spec(str(tmp_path / name))
        assert (s.kind, s.path, s.name) == (kind, str((tmp_path / name).resolve()), s.path)
    s = parse_world_spec(str(tmp_path))
    assert (s.kind, s.path) == ("scan", str(tmp_path.resolve())) and not s.is_generated


@pytest.mark.parametrize("bad", ["garbage", "sb", "sphere_box:", "sphere_box:-3", "planes:1:2:3",
                                 "cubes:10", "sb12x", ""])
def test_spec_malformed(bad):
    with pytest.raises(WorldSpecError) as e:
        parse_world_spec(bad)
    assert all(form in str(e.value) for form in ACCEPTED_FORMS) and "\n" not in str(e.value)


def test_spec_missing_file(tmp_path):
    with pytest.raises(WorldSpecError, match="not found"):
        parse_world_spec(str(tmp_path / "nope.ply"))


# ---------------------------------------------------------------- sampling


@pytest.fixture(scope="module")
def wall_world_esdf():
    """A 6 m cube split by a wall at x = 3 with a 1.5 m gap at y > 4.5: many pairs lack line of sight."""
    w = World("wall", (0.0, 0.0, 0.0), (6.0, 6.0, 6.0),
              (Box((3.0, 2.0, 3.0), (0.3, 5.0, 7.0)), Sphere((1.5, 1.5, 4.5), 0.8)))
    return w, compute_esdf(w)


def test_random_protocol(wall_world_esdf):
    w, esdf = wall_world_esdf
    cfg = FieldConfig()
    for episode in range(3):
        s, g, geo = sample_random_episode(esdf, lambda goal: compute_geodesic(esdf, goal, cfg),
                                          episode_rng(11, episode))
        assert np.linalg.norm(g - s) >= 3.0
        assert esdf(s[None])[0] >= 0.4 and esdf(g[None])[0] >= 0.4
        for p in (s, g):  # the analytic margin agrees within interpolation error
            assert min(sdf_primitives(p, w.primitives)[0], p.min(), (6.0 - p).max()) >= 0.4 - 0.02
        assert not line_of_sight(esdf, s, g)
        seg = s + np.linspace(0, 1, 400)[:, None] * (g - s)
        assert sdf_primitives(seg, w.primitives).min() < 0.05  # really blocked, by the exact geometry
        assert np.isfinite(geo.distance(s[None])[0]) and np.allclose(geo.goal_m, g)


def test_random_protocol_is_reproducible(wall_world_esdf):
    _, esdf = wall_world_esdf
    geo_of = lambda goal: compute_geodesic(esdf, goal)  # noqa: E731
    a = sample_random_episode(esdf, geo_of, episode_rng(4, 2))
    b = sample_random_episode(esdf, geo_of, episode_rng(4, 2))
    c = sample_random_episode(esdf, geo_of, episode_rng(4, 3))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0])


def test_fixed_protocol():
    s, g = fixed_episode()
    assert np.array_equal(s, [1.0, 1.0, 1.0]) and np.array_equal(g, [9.0, 9.0, 9.0])


# ---------------------------------------------------------------- scene cache


def test_scene_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path))
    coarse = FieldConfig(voxel_m=0.25)  # keeps the test fast; the cache logic is resolution-agnostic
    cold = load_scene("sphere_box:8:2", field_cfg=coarse)
    assert not cold.from_cache and cold.cache_path.parent == tmp_path and cold.cache_path.is_dir()
    warm = load_scene("sphere_box:8:2", field_cfg=coarse)
    assert warm.from_cache and warm.cache_path == cold.cache_path
    assert warm.world.content_hash() == cold.world.content_hash()
    assert np.array_equal(warm.esdf.distance_m, cold.esdf.distance_m)  # bit-identical, not just close
    assert np.array_equal(warm.esdf.grid.origin_m, cold.esdf.grid.origin_m)
    assert warm.esdf.grid.shape == cold.esdf.grid.shape and warm.esdf.grid.voxel_m == cold.esdf.grid.voxel_m
    assert warm.model.ngeom == cold.model.ngeom == 8 + 6
    others = [load_scene("sphere_box:8:3", field_cfg=coarse),
              load_scene("sphere_box:8:2", field_cfg=coarse, keepout=(FIXED_START_M, FIXED_GOAL_M)),
              load_scene("sphere_box:8:2", field_cfg=FieldConfig(voxel_m=0.3))]
    paths = {cold.cache_path} | {o.cache_path for o in others}
    assert len(paths) == 4 and all(p.parent == tmp_path for p in paths)
    assert not any(o.from_cache for o in others)
    fresh = load_scene("sphere_box:8:2", field_cfg=coarse, use_cache=False)
    assert not fresh.from_cache and fresh.cache_path is None
    assert np.array_equal(fresh.esdf.distance_m, cold.esdf.distance_m)


def test_scene_cache_tracks_file_content(tmp_path, monkeypatch):
    """Editing a world file in place must rebuild it, not serve the stale cached scene."""
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    xml = tmp_path / "w.xml"
    xml.write_text('<mujoco><worldbody><geom type="sphere" size="0.5" pos="1 1 1"/></worldbody></mujoco>')
    first = load_scene(str(xml))
    assert load_scene(str(xml)).from_cache
    xml.write_text('<mujoco><worldbody><geom type="sphere" size="0.7" pos="1 1 1"/></worldbody></mujoco>')
    edited = load_scene(str(xml))
    assert not edited.from_cache and edited.cache_path != first.cache_path
    assert edited.world.primitives[0].radius_m == pytest.approx(0.7)


# ---------------------------------------------------------------- bad input


def test_corrupt_mesh_file(tmp_path, monkeypatch):
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    bad = tmp_path / "garbage.ply"
    bad.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ValueError, match="cannot read mesh"):
        load_scene(str(bad))
    truncated = tmp_path / "truncated.ply"
    truncated.write_text("ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1 2\n")
    with pytest.raises(ValueError, match="mesh"):
        load_scene(str(truncated))


def test_malformed_and_empty_mjcf(tmp_path, monkeypatch):
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><geom")
    with pytest.raises(ValueError, match="malformed MJCF") as e:
        load_scene(str(bad))
    assert "\n" not in str(e.value)
    empty = tmp_path / "empty.xml"
    empty.write_text("<mujoco><worldbody/></mujoco>")
    with pytest.raises(ValueError, match="empty"):
        load_scene(str(empty))
    plane = tmp_path / "plane.xml"
    plane.write_text('<mujoco><worldbody><geom type="plane" size="1 1 1"/></worldbody></mujoco>')
    with pytest.raises(ValueError, match="PLANE"):
        load_scene(str(plane))
    assert not list(tmp_path.glob("cache/*"))  # a failed build publishes no cache entry
