"""Bring-your-own mesh worlds (``.ply/.obj/.stl``) get the scan pipeline: hulls, free and blocked space.

Rooms are generated with trimesh, so the oracle is analytic: an open room (thin single-sided walls
facing inward, one wall with a window hole, not watertight), a closed room (the same, no hole) and
a room of thick watertight wall slabs with a solid table. MuJoCo rays against the built model must
agree with trimesh's ray casts on the file's mesh, and rays through the window end at the bounding
box; the outside, the wall slabs and the table's inside are not free; the CoACD hulls collide.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from scenes.mjcf import GROUP_HULL, GROUP_PRIMITIVE, GROUP_RAY_MESH, RAY_GROUPS
from scenes.scans.meshes import MeshConfig, mesh_occupancy, surface_voxels, winding_number
from scenes.scene import load_scene

ROOM = np.array([1.6, 1.2, 1.2])   # interior, metres, from the origin (small: one or two CoACD cells)
CELL = 0.4
WINDOW = ((1, 1),)                  # cell (y, z) missing from the x = 1.6 wall: y, z in [0.4, 0.8]
TABLE = ((1.2, 0.6, 0.3), (0.4, 0.4, 0.6))   # centre, extents of the slab room's solid table
CENTRE = np.array([0.5, 0.6, 0.7])


def _wall(origin, u, v, nu, nv, skip=()):
    quads = [[origin + a * u + b * v for a, b in ((i, j), (i + 1, j), (i + 1, j + 1), (i, j + 1))]
             for i in range(nu) for j in range(nv) if (i, j) not in skip]
    verts = np.asarray(quads).reshape(-1, 3)
    k = 4 * np.arange(len(quads))[:, None]
    return verts, np.concatenate([k + [0, 1, 2], k + [0, 2, 3]])


def thin_room(window: bool) -> trimesh.Trimesh:
    """The room's six walls as quads of ``CELL`` m, normals (u x v) pointing into the room."""
    (lx, ly, lz), n = ROOM, np.rint(ROOM / CELL).astype(int)
    ex, ey, ez = np.eye(3) * CELL
    parts = [_wall(np.zeros(3), ex, ey, n[0], n[1]), _wall(np.array([0, 0, lz]), ey, ex, n[1], n[0]),
             _wall(np.zeros(3), ez, ex, n[2], n[0]), _wall(np.array([0, ly, 0]), ex, ez, n[0], n[2]),
             _wall(np.zeros(3), ey, ez, n[1], n[2]),
             _wall(np.array([lx, 0, 0]), ez, ey, n[2], n[1], skip=WINDOW if window else ())]
    off = np.cumsum([0] + [len(v) for v, _ in parts])
    faces = np.concatenate([f + o for (_, f), o in zip(parts, off, strict=False)])
    return trimesh.Trimesh(np.concatenate([v for v, _ in parts]), faces, process=True)


def slab_room() -> trimesh.Trimesh:
    """Walls, floor and ceiling as 0.2 m boxes around the room, and a solid table (``TABLE``)."""
    t, (lx, ly, lz) = 0.2, ROOM
    boxes = [((lx / 2, ly / 2, -t / 2), (lx + 2 * t, ly + 2 * t, t)),
             ((lx / 2, ly / 2, lz + t / 2), (lx + 2 * t, ly + 2 * t, t)),
             ((-t / 2, ly / 2, lz / 2), (t, ly, lz)), ((lx + t / 2, ly / 2, lz / 2), (t, ly, lz)),
             ((lx / 2, -t / 2, lz / 2), (lx, t, lz)), ((lx / 2, ly + t / 2, lz / 2), (lx, t, lz)),
             TABLE]
    return trimesh.util.concatenate([trimesh.creation.box(extents=e, transform=trimesh.transformations
                                                          .translation_matrix(c)) for c, e in boxes])


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meshworlds")
    out = {}
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SCENE_CACHE_DIR", str(folder / "cache"))
        for name, mesh, suffix in (("open", thin_room(True), ".ply"), ("closed", thin_room(False), ".obj"),
                                   ("slabs", slab_room(), ".stl")):
            path = folder / f"{name}{suffix}"
            mesh.export(path)
            out[name] = (load_scene(str(path)), trimesh.load(path, force="mesh"))
    return out


def _model(scene):
    model = scene.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _rays(n: int, seed: int):
    rng = np.random.default_rng(seed)
    starts = rng.uniform([0.1, 0.1, 0.1], ROOM - 0.1, (n, 3))
    starts = starts[~np.all(np.abs(starts - TABLE[0]) < 0.5 * np.asarray(TABLE[1]) + 0.05, axis=1)]
    dirs = rng.normal(size=(len(starts), 3))
    return starts, dirs / np.linalg.norm(dirs, axis=1, keepdims=True)


def _ray_cast(tri: np.ndarray, starts: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Nearest hit distance (N,) of each ray on the triangles (T, 3, 3), nan if none (Moller-Trumbore,
    both faces; trimesh's own ray casts need rtree or embree, which the project does not install)."""
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    out = np.full(len(starts), np.nan)
    for i, (o, d) in enumerate(zip(starts, dirs, strict=True)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        ok = np.abs(det) > 1e-12
        inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
        s = o - tri[:, 0]
        u = np.einsum("ij,ij->i", s, p) * inv
        q = np.cross(s, e1)
        v = (q @ d) * inv
        t = np.einsum("ij,ij->i", e2, q) * inv
        hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
        if hit.any():
            out[i] = t[hit].min()
    return out


def _box_exit(starts, dirs, lo, hi) -> np.ndarray:
    with np.errstate(divide="ignore"):
        t = np.where(dirs > 0, (hi - starts) / dirs, (lo - starts) / dirs)
    return t.min(1)


@pytest.mark.parametrize("name", ["open", "closed", "slabs"])
def test_mj_ray_agrees_with_trimesh(scenes, name):
    scene, tm = scenes[name]
    model, data = _model(scene)
    starts, dirs = _rays(300, 1)
    expected = _ray_cast(np.asarray(tm.triangles), starts, dirs)
    got, geomid = np.zeros(len(starts)), np.zeros(1, np.int32)
    for i, (p, d) in enumerate(zip(starts, dirs, strict=True)):
        got[i] = mujoco.mj_ray(model, data, p, d, RAY_GROUPS, 1, -1, geomid)
    hit = np.isfinite(expected)
    assert hit.mean() > (0.8 if name == "open" else 0.99)
    np.testing.assert_allclose(got[hit], expected[hit], atol=1e-4)
    # through the window: the ray ends at the bounding box (the slab closing the world)
    lo, hi = np.asarray(scene.world.bounds_min_m), np.asarray(scene.world.bounds_max_m)
    np.testing.assert_allclose(got[~hit], _box_exit(starts[~hit], dirs[~hit], lo, hi), atol=1e-4)
    assert (got > 0).all()


def test_hulls_exist_and_collide(scenes):
    for name, (scene, _) in scenes.items():
        assert not (scene.model.geom_group == GROUP_HULL).any(), name  # rays' model: no hulls
        model = scene.mj_spec().compile()
        groups = model.geom_group
        n_hull = int((groups == GROUP_HULL).sum())
        assert n_hull == len(scene.hulls) > 0, name
        assert (groups == GROUP_PRIMITIVE).sum() == 6 and (groups == GROUP_RAY_MESH).sum() == 1
        assert (model.geom_contype[groups == GROUP_HULL] == 1).all()
        assert (model.geom_contype[groups == GROUP_RAY_MESH] == 0).all()
    # a sphere pushed into the floor of the open room touches a hull
    scene, _ = scenes["open"]
    spec = scene.mj_spec()
    body = spec.worldbody.add_body(name="probe", pos=[0.8, 0.6, 0.05])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0], group=3, contype=1, conaffinity=1)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geoms = {int(g) for c in data.contact[: data.ncon] for g in (c.geom1, c.geom2)}
    assert any(model.geom_group[g] == GROUP_HULL for g in geoms), geoms


def test_inside_is_free_and_outside_is_not(scenes):
    interior = float(np.prod(ROOM))
    for name, (scene, _) in scenes.items():
        esdf, w = scene.esdf, scene.world
        # free: the room minus about one voxel layer along every wall (and the table)
        table = float(np.prod(TABLE[1])) if name == "slabs" else 0.0
        assert 0.7 * (interior - table) < w.meta["free_volume_m3"] < interior - table, name
        assert esdf(CENTRE[None])[0] > 0.3, name
        outside = np.array([[2.0, 0.6, 0.6], [-0.5, 0.6, 0.6], [0.8, 0.6, 1.6]])   # beyond the window too
        assert (esdf(outside) <= 0).all(), (name, esdf(outside))
    slabs = scenes["slabs"][0].esdf
    assert slabs(np.array([TABLE[0]]))[0] < -0.1                             # inside the solid table
    assert slabs(np.array([[-0.1, 0.6, 0.6], [0.8, 0.6, 1.3]])).max() < 0   # inside wall and ceiling slabs


def test_closed_body_with_outward_normals_is_solid():
    """A closed box with outward normals is a solid object: no free space inside; the same box
    facing inward is a room; winding numbers are +1 / -1 inside and 0 outside."""
    box = trimesh.creation.box(extents=(2.0, 1.0, 1.0))
    np.testing.assert_allclose(winding_number(box.triangles, np.array([[0, 0, 0.0], [3, 0, 0]])), [1, 0],
                               atol=1e-9)
    free, _, counts = mesh_occupancy(box)
    assert not free.any() and counts["solid_components"] == 1
    room = box.copy()
    room.invert()
    free, _, counts = mesh_occupancy(room)
    assert counts["solid_components"] == 0 and free.sum() > 0.7 * free.size


def test_surface_voxels_do_not_leak():
    """A thin slanted plane across the whole box separates it into two 6-connected parts."""
    from scipy import ndimage

    cfg = MeshConfig(voxel_m=0.05)
    plane = trimesh.Trimesh([[0, 0, 0], [1, 0, 0.37], [1, 1, 0.91], [0, 1, 0.54]], [[0, 1, 2], [0, 2, 3]])
    lo = np.array([0.0, 0.0, -0.2])
    shape = (21, 21, 27)
    surf = surface_voxels(plane, lo, cfg.voxel_m, shape)
    labels, n = ndimage.label(~surf)
    assert n == 2, n
