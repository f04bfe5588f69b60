"""The MuJoCo scene against the World: ray distances, geom groups, materials, mesh worlds."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from scenes.generators import sphere_box
from scenes.geometry import quat_to_mat, ray_primitives, sdf_primitives
from scenes.mjcf import (
    CONTACT_BIT,
    GROUP_HULL,
    GROUP_PRIMITIVE,
    GROUP_RAY_MESH,
    RAY_GROUPS,
    build_spec,
    compile_world,
    world_from_model,
)
from scenes.scene import load_scene
from scenes.world import Box, Sphere, TriMesh, World


def _random_quat(rng) -> tuple[float, ...]:
    q = rng.normal(size=4)
    return tuple(q / np.linalg.norm(q))


@pytest.fixture(scope="module")
def rotated_world() -> World:
    rng = np.random.default_rng(7)
    prims = []
    for i in range(30):
        c = tuple(rng.uniform(1.0, 9.0, 3))
        if i % 3 == 0:
            prims.append(Sphere(c, float(rng.uniform(0.2, 1.0))))
        else:
            prims.append(Box(c, tuple(rng.uniform(0.1, 2.0, 3)), _random_quat(rng)))
    return World("rotated", (0.0, 0.0, 0.0), (10.0, 10.0, 10.0), tuple(prims))


def _mj_ray(model, data, origin, dirs) -> np.ndarray:
    geomid = np.zeros(1, np.int32)
    out = np.empty(len(dirs))
    for i, d in enumerate(dirs):
        t = mujoco.mj_ray(model, data, origin, d, RAY_GROUPS, 1, -1, geomid)
        out[i] = np.inf if t < 0 else t
    return out


def test_ray_distances_match_analytic(rotated_world):
    model = compile_world(rotated_world)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(8)
    origins = rng.uniform(0.0, 10.0, (400, 3))
    origins = origins[sdf_primitives(origins, rotated_world.primitives) > 0.01][:60]  # outside obstacles
    n_hits = 0
    for o in origins:
        dirs = rng.normal(size=(100, 3))
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        expected = ray_primitives(o, dirs, rotated_world.primitives)
        got = _mj_ray(model, data, o, dirs)
        assert np.array_equal(np.isinf(got), np.isinf(expected))
        hit = np.isfinite(expected)
        assert np.abs(got[hit] - expected[hit]).max(initial=0.0) < 1e-6
        n_hits += hit.sum()
    assert len(origins) == 60 and n_hits > 800


def test_geom_groups_and_materials():
    w = sphere_box(20, seed=1)
    model = compile_world(w)
    n_walls = w.meta["n_walls"]
    assert model.ngeom == len(w.primitives) == 20 + n_walls
    assert model.nmat >= 1 and (model.geom_matid >= 0).all()
    assert (model.geom_group == GROUP_PRIMITIVE).all()
    assert (model.geom_contype == CONTACT_BIT).all() and (model.geom_conaffinity == CONTACT_BIT).all()
    wall_mat = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_MATERIAL, "wall")
    assert (model.geom_matid[-n_walls:] == wall_mat).all() and (model.geom_matid[:-n_walls] != wall_mat).all()
    assert RAY_GROUPS[GROUP_PRIMITIVE] and RAY_GROUPS[GROUP_RAY_MESH] and not RAY_GROUPS[GROUP_HULL]


def test_model_reads_back_into_the_same_world(rotated_world):
    back = world_from_model(compile_world(rotated_world), "back")
    assert len(back.primitives) == len(rotated_world.primitives)
    pts = np.random.default_rng(9).uniform(0.0, 10.0, (5000, 3))
    assert np.allclose(sdf_primitives(pts, back.primitives), sdf_primitives(pts, rotated_world.primitives),
                       atol=1e-9)
    for a, b in zip(back.primitives, rotated_world.primitives, strict=True):
        assert type(a) is type(b)
        if isinstance(a, Box):
            assert np.allclose(quat_to_mat(a.quat_wxyz), quat_to_mat(b.quat_wxyz), atol=1e-9)
    # The read-back bounds are the geoms' tight AABB.
    corners = []
    for p in rotated_world.primitives:
        if isinstance(p, Sphere):
            corners += [np.asarray(p.center_m) - p.radius_m, np.asarray(p.center_m) + p.radius_m]
        else:
            half = np.abs(quat_to_mat(p.quat_wxyz)) @ (0.5 * np.asarray(p.size_m))
            corners += [np.asarray(p.center_m) - half, np.asarray(p.center_m) + half]
    corners = np.array(corners)
    assert np.allclose(back.bounds_min_m, corners.min(0)) and np.allclose(back.bounds_max_m, corners.max(0))


def _icosphere_mesh(center, radius) -> TriMesh:
    s = trimesh.creation.icosphere(subdivisions=2, radius=radius)
    return TriMesh(s.vertices + np.asarray(center), s.faces, name="ball")


def _ray_mesh(origin: np.ndarray, d: np.ndarray, mesh: TriMesh) -> float:
    """Nearest hit distance of a ray with a triangle mesh (Moller-Trumbore over all faces); inf on a miss."""
    a, b, c = (mesh.vertices_m[mesh.faces[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    p = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, p)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / det
        s = origin - a
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
    ok = (np.abs(det) > 1e-12) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return float(t[ok].min()) if ok.any() else np.inf


def test_mesh_world_groups():
    mesh = _icosphere_mesh((2.0, 2.0, 2.0), 1.0)
    convex = trimesh.Trimesh(mesh.vertices_m, mesh.faces).convex_hull
    hull = TriMesh(convex.vertices, convex.faces, name="hull")
    w = World("mesh", (0.0, 0.0, 0.0), (4.0, 4.0, 4.0), meshes=(mesh,))
    model = build_spec(w, hulls=(hull,)).compile()
    ray = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "raymesh_0")
    hul = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "hull_0")
    assert model.geom_group[ray] == GROUP_RAY_MESH and model.geom_contype[ray] == 0
    assert model.geom_conaffinity[ray] == 0
    assert model.geom_group[hul] == GROUP_HULL and model.geom_contype[hul] == CONTACT_BIT
    assert model.nmat >= 1 and (model.geom_matid >= 0).all()
    # Rays see the full-resolution mesh, never the hull: distances match trimesh's exact intersection.
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    rng = np.random.default_rng(10)
    origin = np.array([0.3, 0.4, 0.2])
    dirs = rng.normal(size=(200, 3)) + (np.array([2.0, 2.0, 2.0]) - origin)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    expected = np.array([_ray_mesh(origin, d, mesh) for d in dirs])
    geomid = np.zeros(1, np.int32)
    for d, e in zip(dirs, expected, strict=True):
        t = mujoco.mj_ray(model, data, origin, d, RAY_GROUPS, 1, -1, geomid)
        if np.isinf(e):
            assert t < 0
        else:
            assert geomid[0] == ray and abs(t - e) < 1e-5
    assert np.isfinite(expected).sum() > 50


def test_mesh_file_scene(tmp_path, monkeypatch):
    """A .ply on disk becomes a scene: six closing slabs, one ray mesh without contacts, CoACD hulls
    for contact, and an occupancy-based ESDF."""
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    path = tmp_path / "box.ply"
    trimesh.creation.box(extents=(2.0, 1.0, 1.0)).export(path)
    scene = load_scene(str(path))
    model = scene.model
    ray_mesh = [g for g in range(model.ngeom) if model.geom_group[g] == GROUP_RAY_MESH]
    assert len(ray_mesh) == 1 and model.geom_contype[ray_mesh[0]] == 0
    assert model.ngeom == 6 + 1  # the model rays see; hulls join in mj_spec()
    assert len(scene.hulls) > 0 and scene.mj_spec().compile().ngeom == 6 + 1 + len(scene.hulls)
    assert scene.esdf(np.zeros((1, 3)))[0] < 0  # the watertight box's inside is occupied
    assert len(scene.world.meshes[0].faces) == 12
