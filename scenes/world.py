"""The typed world model: bounds, primitives, scan meshes and an optional occupancy grid.

Frames and units: everything is in the world frame, metres, z up. Quaternions are MuJoCo's
``[w, x, y, z]`` (scalar first) everywhere in this project.

A ``World`` is pure data. It becomes an MJCF scene in ``scenes.mjcf`` and distance fields in
``scenes.fields``. Scanned worlds carry ``meshes`` (the reconstructed surface) and an
``occupancy`` grid in which unobserved space is marked occupied, so that no field ever takes
unknown space for free space.
"""

from __future__ import annotations

import base64
import hashlib
import io
import json
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Sphere:
    """A sphere: ``center_m`` (3,) in the world frame, ``radius_m``."""

    center_m: tuple[float, float, float]
    radius_m: float


@dataclass(frozen=True)
class Box:
    """An oriented box: ``center_m`` (3,), full edge lengths ``size_m`` (3,), ``quat_wxyz`` (4,)."""

    center_m: tuple[float, float, float]
    size_m: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)


Primitive = Sphere | Box


@dataclass(frozen=True, eq=False)
class TriMesh:
    """A triangle mesh: ``vertices_m`` (V, 3) float64 world frame, ``faces`` (F, 3) int32 indices."""

    vertices_m: np.ndarray
    faces: np.ndarray
    name: str = "scan"

    def __post_init__(self) -> None:
        v = np.asarray(self.vertices_m, dtype=np.float64)
        f = np.asarray(self.faces, dtype=np.int32)
        if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
            raise ValueError(f"mesh '{self.name}': expected (V,3) vertices and (F,3) faces, "
                             f"got {v.shape} and {f.shape}")
        if len(f) == 0 or len(v) < 3:
            raise ValueError(f"mesh '{self.name}' is empty ({len(v)} vertices, {len(f)} faces)")
        if not np.isfinite(v).all():
            raise ValueError(f"mesh '{self.name}' has non-finite vertices")
        if f.min() < 0 or f.max() >= len(v):
            raise ValueError(f"mesh '{self.name}' has face indices outside [0, {len(v)})")
        object.__setattr__(self, "vertices_m", v)
        object.__setattr__(self, "faces", f)


@dataclass(frozen=True, eq=False)
class VoxelGrid:
    """Boolean occupancy on a regular grid.

    ``occupied[i, j, k]`` is the voxel whose centre is ``origin_m + (i, j, k) * voxel_m``.
    For scans, *occupied* means "surface or never observed": only observed free space is False.
    """

    origin_m: tuple[float, float, float]
    voxel_m: float
    occupied: np.ndarray

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied, dtype=bool)
        if occ.ndim != 3:
            raise ValueError(f"occupancy must be 3-D, got shape {occ.shape}")
        object.__setattr__(self, "occupied", occ)


@dataclass(frozen=True, eq=False)
class World:
    """A world: axis-aligned bounds, primitives, optional scan meshes and occupancy.

    ``bounds_min_m``/``bounds_max_m`` (3,) bound the flyable volume in the world frame.
    """

    name: str
    bounds_min_m: tuple[float, float, float]
    bounds_max_m: tuple[float, float, float]
    primitives: tuple[Primitive, ...] = ()
    meshes: tuple[TriMesh, ...] = ()
    occupancy: VoxelGrid | None = None
    meta: dict = field(default_factory=dict)

    @property
    def spheres(self) -> tuple[Sphere, ...]:
        return tuple(p for p in self.primitives if isinstance(p, Sphere))

    @property
    def boxes(self) -> tuple[Box, ...]:
        return tuple(p for p in self.primitives if isinstance(p, Box))

    @property
    def extent_m(self) -> np.ndarray:
        return np.asarray(self.bounds_max_m) - np.asarray(self.bounds_min_m)

    def to_json(self) -> str:
        return json.dumps(world_to_dict(self), sort_keys=True)

    @staticmethod
    def from_json(text: str) -> World:
        return world_from_dict(json.loads(text))

    def content_hash(self) -> str:
        """A stable 16-hex-digit hash of the world's full content."""
        return hashlib.sha256(self.to_json().encode()).hexdigest()[:16]


def _array_to_b64(a: np.ndarray) -> str:
    buf = io.BytesIO()
    np.save(buf, np.ascontiguousarray(a), allow_pickle=False)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _array_from_b64(s: str) -> np.ndarray:
    return np.load(io.BytesIO(base64.b64decode(s)), allow_pickle=False)


def _primitive_to_dict(p: Primitive) -> dict:
    if isinstance(p, Sphere):
        return {"type": "sphere", "center_m": list(p.center_m), "radius_m": p.radius_m}
    return {"type": "box", "center_m": list(p.center_m), "size_m": list(p.size_m),
            "quat_wxyz": list(p.quat_wxyz)}


def _primitive_from_dict(d: dict) -> Primitive:
    if d["type"] == "sphere":
        return Sphere(tuple(d["center_m"]), float(d["radius_m"]))
    if d["type"] == "box":
        return Box(tuple(d["center_m"]), tuple(d["size_m"]), tuple(d["quat_wxyz"]))
    raise ValueError(f"unknown primitive type {d['type']!r}")


def world_to_dict(w: World) -> dict:
    occ = None
    if w.occupancy is not None:
        occ = {"origin_m": list(w.occupancy.origin_m), "voxel_m": w.occupancy.voxel_m,
               "occupied": _array_to_b64(np.packbits(w.occupancy.occupied.ravel())),
               "shape": list(w.occupancy.occupied.shape)}
    return {
        "name": w.name,
        "bounds_min_m": list(w.bounds_min_m),
        "bounds_max_m": list(w.bounds_max_m),
        "primitives": [_primitive_to_dict(p) for p in w.primitives],
        "meshes": [{"name": m.name, "vertices_m": _array_to_b64(m.vertices_m),
                    "faces": _array_to_b64(m.faces)} for m in w.meshes],
        "occupancy": occ,
        "meta": w.meta,
    }


def world_from_dict(d: dict) -> World:
    occ = None
    if d.get("occupancy"):
        o = d["occupancy"]
        shape = tuple(o["shape"])
        bits = np.unpackbits(_array_from_b64(o["occupied"]))[: int(np.prod(shape))]
        occ = VoxelGrid(tuple(o["origin_m"]), float(o["voxel_m"]), bits.reshape(shape).astype(bool))
    return World(
        name=d["name"],
        bounds_min_m=tuple(d["bounds_min_m"]),
        bounds_max_m=tuple(d["bounds_max_m"]),
        primitives=tuple(_primitive_from_dict(p) for p in d["primitives"]),
        meshes=tuple(TriMesh(_array_from_b64(m["vertices_m"]), _array_from_b64(m["faces"]), m["name"])
                     for m in d["meshes"]),
        occupancy=occ,
        meta=d.get("meta", {}),
    )
