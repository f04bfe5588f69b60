"""World -> MuJoCo scene through ``mujoco.MjSpec``.

Geom groups (the contract every sensor and vehicle relies on):

- ``GROUP_PRIMITIVE`` (0): native sphere/box geoms; sensed by rays and collided with.
- ``GROUP_RAY_MESH`` (1): full-resolution scan meshes; sensed by rays, no contacts.
- ``GROUP_HULL`` (2): CoACD convex pieces of the scan meshes; contacts only, never ray-cast.
- ``GROUP_VEHICLE`` (3): the vehicle's own geoms.

``RAY_GROUPS`` is the ``geomgroup`` mask for ``mj_ray``/``mj_multiRay``. MJX's ``ray`` indexes
``mat_rgba``, so every scene defines at least one material.
"""

from __future__ import annotations

import mujoco
import numpy as np

from scenes.constants import PHYSICS_DT_S
from scenes.world import Box, Sphere, TriMesh, World

GROUP_PRIMITIVE, GROUP_RAY_MESH, GROUP_HULL, GROUP_VEHICLE = 0, 1, 2, 3
RAY_GROUPS = np.array([1, 1, 0, 0, 0, 0], dtype=np.uint8)
CONTACT_BIT = 1  # contype/conaffinity bit shared by obstacles and the vehicle

_RGBA = {"obstacle": (0.55, 0.6, 0.7, 1.0), "scan": (0.8, 0.75, 0.65, 1.0),
         "hull": (0.3, 0.7, 0.4, 0.35), "wall": (0.7, 0.7, 0.7, 0.08)}


def _add_materials(spec: mujoco.MjSpec) -> None:
    for name, rgba in _RGBA.items():
        spec.add_material(name=name, rgba=list(rgba))


def _is_wall(i: int, world: World) -> bool:
    """Generated worlds list their ``meta['n_walls']`` boundary walls last."""
    return i >= len(world.primitives) - int(world.meta.get("n_walls", 0))


def _add_primitive(body, p, i: int, material: str) -> None:
    if isinstance(p, Sphere):
        body.add_geom(name=f"sphere_{i}", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=list(p.center_m),
                      size=[p.radius_m, 0, 0], material=material, group=GROUP_PRIMITIVE,
                      contype=CONTACT_BIT, conaffinity=CONTACT_BIT)
    else:
        body.add_geom(name=f"box_{i}", type=mujoco.mjtGeom.mjGEOM_BOX, pos=list(p.center_m),
                      quat=list(p.quat_wxyz), size=[0.5 * s for s in p.size_m], material=material,
                      group=GROUP_PRIMITIVE, contype=CONTACT_BIT, conaffinity=CONTACT_BIT)


def _add_mesh_geom(spec: mujoco.MjSpec, mesh: TriMesh, name: str, group: int, material: str,
                   collide: bool) -> None:
    asset = spec.add_mesh(name=name)
    asset.uservert = mesh.vertices_m.astype(np.float32).ravel().tolist()
    asset.userface = mesh.faces.astype(np.int32).ravel().tolist()
    asset.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL  # scans are open surfaces
    bit = CONTACT_BIT if collide else 0
    spec.worldbody.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name,
                            material=material, group=group, contype=bit, conaffinity=bit)


def build_spec(world: World, hulls: tuple[TriMesh, ...] = ()) -> mujoco.MjSpec:
    """An ``MjSpec`` of the world: primitives as native geoms, meshes as ray meshes plus hulls."""
    spec = mujoco.MjSpec()
    spec.modelname = world.name.replace(":", "_").replace("/", "_")
    spec.option.timestep = PHYSICS_DT_S
    spec.compiler.degree = False
    _add_materials(spec)
    for i, p in enumerate(world.primitives):
        _add_primitive(spec.worldbody, p, i, "wall" if _is_wall(i, world) else "obstacle")
    for i, m in enumerate(world.meshes):
        _add_mesh_geom(spec, m, f"raymesh_{i}", GROUP_RAY_MESH, "scan", collide=False)
    for i, h in enumerate(hulls):
        _add_mesh_geom(spec, h, f"hull_{i}", GROUP_HULL, "hull", collide=True)
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    spec.worldbody.add_light(name="sun", pos=[*(0.5 * (lo + hi))[:2], hi[2] + 5.0], dir=[0, 0, -1],
                             type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL)
    spec.stat.center = (0.5 * (lo + hi)).tolist()
    spec.stat.extent = float(np.linalg.norm(hi - lo))
    return spec


def compile_world(world: World, hulls: tuple[TriMesh, ...] = ()) -> mujoco.MjModel:
    """Compiled model of the world alone (no vehicle)."""
    return build_spec(world, hulls).compile()


def world_from_model(model: mujoco.MjModel, name: str) -> World:
    """Read a static MJCF model back into a ``World``: spheres, boxes and meshes of the world body.

    Planes and other geom types are not represented and raise, so nothing is silently dropped.
    """
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    prims, meshes = [], []
    for g in range(model.ngeom):
        gtype, pos = model.geom_type[g], data.geom_xpos[g].copy()
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.geom_xmat[g])
        if gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
            prims.append(Sphere(tuple(pos), float(model.geom_size[g, 0])))
        elif gtype == mujoco.mjtGeom.mjGEOM_BOX:
            prims.append(Box(tuple(pos), tuple(2 * model.geom_size[g]), tuple(quat)))
        elif gtype == mujoco.mjtGeom.mjGEOM_MESH:
            meshes.append(_mesh_in_world(model, data, g))
        else:
            raise ValueError(f"MJCF geom {g} has type {mujoco.mjtGeom(gtype).name}; "
                             "only sphere, box and mesh geoms can form a world")
    if not prims and not meshes:
        raise ValueError("MJCF holds no sphere, box or mesh geoms: the world would be empty")
    lo, hi = _geom_bounds(model, data)
    return World(name=name, bounds_min_m=tuple(lo), bounds_max_m=tuple(hi), primitives=tuple(prims),
                 meshes=tuple(meshes), meta={"kind": "mjcf"})


def _mesh_in_world(model: mujoco.MjModel, data: mujoco.MjData, g: int) -> TriMesh:
    mid = model.geom_dataid[g]
    v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
    f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
    verts = model.mesh_vert[v0:v0 + nv] @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
    return TriMesh(verts, model.mesh_face[f0:f0 + nf], name=f"mesh_{g}")


def _geom_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    """Tight world-frame AABB (lo, hi) of all geoms, from their local AABBs (``geom_aabb``)."""
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for g in range(model.ngeom):
        rot = data.geom_xmat[g].reshape(3, 3)
        center = data.geom_xpos[g] + rot @ model.geom_aabb[g, :3]
        half = np.abs(rot) @ model.geom_aabb[g, 3:]
        lo, hi = np.minimum(lo, center - half), np.maximum(hi, center + half)
    return lo, hi
