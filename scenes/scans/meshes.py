"""Bring-your-own meshes (``.ply``/``.obj``/``.stl``) -> ``World``, with the scan pipeline's rules.

A mesh file is a world the way a scan is: a ray mesh for the sensor, an occupancy grid in which only
the flyable free space is free (for the fields and start/goal sampling), and CoACD hulls for contact
(``scenes.scene`` decomposes ``World.meshes`` as it does for scans). Rooms scanned as open meshes
(Replica/Habitat-like: not watertight, holes, open windows) work as well as closed ones.

What is inside (free), on a ``MeshConfig.voxel_m`` grid over the mesh's axis-aligned bounding box:

1. The world ends at the bounding box: everything beyond is blocked. Six slabs just outside the
   box (``World.primitives``, the last ``meta['n_walls']``, as the generated worlds' boundary
   walls) close it for rays, contacts and fields alike, so a ray through a window or a hole in the
   mesh ends at the box, as a scan's ray ends where observed space ends.
2. Voxels the surface passes through are occupied (``surface_voxels``: no 6-connected leak).
3. A closed body of the mesh (a watertight part with outward normals, positive volume) is solid:
   the voxels it encloses are occupied. Open surfaces and inward-facing closed shells (a room
   modelled from inside) enclose nothing.
4. Of the remaining voxels only the largest 6-connected component is free: the inside, the one
   space a vehicle can reach. Every other component (the inside of a closed cabinet, a cavity in
   a double wall, outdoor space cut off by closed walls) is sealed, as the scan pipeline seals
   pockets (``scenes.scans.surface.free_space`` with ``largest_free_only``).

The ray mesh is the file's own surface (decimated above ``target_faces``), so rays hit the true
geometry; the occupancy is conservative by up to a voxel next to it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from scenes.geometry import closing_walls
from scenes.scans.surface import SurfaceConfig, decimate, free_space
from scenes.scans.tsdf import TsdfVolume
from scenes.world import TriMesh, VoxelGrid, World


@dataclass(frozen=True)
class MeshConfig:
    voxel_m: float = 0.05              # occupancy grid of a mesh world
    wall_thickness_m: float = 0.2      # the slabs closing the bounding box (as the generated worlds)
    target_faces: int = 200_000        # larger ray meshes are decimated (as the fused scans)
    max_voxels: int = 60_000_000       # refuse denser grids (memory guard, as TsdfConfig)


DEFAULT_MESH = MeshConfig()


def load_trimesh(path: Path):
    """The file as one ``trimesh.Trimesh``; ``ValueError`` naming the file if unreadable or empty."""
    import trimesh

    try:
        tm = trimesh.load(path, force="mesh", process=True)
    except Exception as e:  # trimesh raises many types on bad files
        raise ValueError(f"cannot read mesh {path}: {e}") from e
    if tm.is_empty or len(tm.faces) == 0:
        raise ValueError(f"mesh {path} has no faces")
    return tm


def surface_voxels(tm, origin_m: np.ndarray, voxel_m: float, shape: tuple[int, ...]) -> np.ndarray:
    """(X, Y, Z) bool: voxels that the surface passes through, 6-separating.

    Every line through voxel centres along x, y or z marks the voxel holding each point where it
    crosses the surface, so no two 6-adjacent free voxels have the surface between them (no
    6-connected leak through a wall, however thin or slanted); voxels of the vertices are marked
    too (parts smaller than a voxel). Faces are first subdivided to at most two voxels.
    """
    import trimesh

    shape_a = np.asarray(shape)
    v, f = trimesh.remesh.subdivide_to_size(tm.vertices, tm.faces, max_edge=2.0 * voxel_m, max_iter=20)
    occ = np.zeros(shape, bool)
    occ[tuple(np.clip(np.rint((v - origin_m) / voxel_m).astype(np.int64), 0, shape_a - 1).T)] = True
    tri = (v[f] - origin_m) / voxel_m                       # (T, 3 corners, 3) in voxel units
    for a in range(3):
        b, c = [x for x in range(3) if x != a]
        p = tri[:, :, [b, c]]                               # projection along axis a, (T, 3, 2)
        e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        ok = np.abs(det) > 1e-12                            # edge-on faces: the other axes see them
        p, t3, e1, e2, det = p[ok], tri[ok], e1[ok], e2[ok], det[ok]
        first = np.ceil(p.min(1) - 1e-9).astype(np.int64)   # integer line coordinates (b, c)
        span = int((np.floor(p.max(1) + 1e-9).astype(np.int64) - first).max(initial=-1)) + 1
        for i in range(span):
            for j in range(span):
                q = first + (i, j)
                d = q - p[:, 0]
                u = (d[:, 0] * e2[:, 1] - d[:, 1] * e2[:, 0]) / det
                w = (e1[:, 0] * d[:, 1] - e1[:, 1] * d[:, 0]) / det
                hit = (u >= -1e-9) & (w >= -1e-9) & (u + w <= 1 + 1e-9)
                t = (t3[hit, 0, a] + u[hit] * (t3[hit, 1, a] - t3[hit, 0, a])
                     + w[hit] * (t3[hit, 2, a] - t3[hit, 0, a]))
                idx = np.empty((int(hit.sum()), 3), np.int64)
                idx[:, a], idx[:, b], idx[:, c] = np.rint(t), q[hit, 0], q[hit, 1]
                inside = np.all((idx >= 0) & (idx < shape_a), axis=1)
                occ[tuple(idx[inside].T)] = True
    return occ


def _solid_bodies(tm) -> list[np.ndarray]:
    """Triangles (T, 3, 3) of each closed body of the mesh (watertight, winding-consistent)."""
    bodies = [tm] if tm.is_watertight else tm.split(only_watertight=True)
    return [np.asarray(b.triangles, float) for b in bodies if b.is_watertight and b.is_winding_consistent]


def winding_number(triangles: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Generalised winding number (N,) of a closed triangle set at ``points`` (N, 3): +1 inside a body
    with outward normals, -1 inside one facing inward, 0 outside (van Oosterom-Strackee solid angles)."""
    out = np.zeros(len(points))
    for i, q in enumerate(points):
        a, b, c = (triangles[:, k] - q for k in range(3))
        la, lb, lc = (np.linalg.norm(x, axis=1) for x in (a, b, c))
        det = np.einsum("ij,ij->i", a, np.cross(b, c))
        den = (la * lb * lc + np.einsum("ij,ij->i", a, b) * lc + np.einsum("ij,ij->i", b, c) * la
               + np.einsum("ij,ij->i", c, a) * lb)
        out[i] = np.arctan2(det, den).sum() / (2 * np.pi)
    return out


def _inside_solid(bodies: list[np.ndarray], points: np.ndarray) -> np.ndarray:
    inside = np.zeros(len(points), bool)
    for tri in bodies:
        lo, hi = tri.reshape(-1, 3).min(0), tri.reshape(-1, 3).max(0)
        cand = ~inside & np.all((points >= lo) & (points <= hi), axis=1)
        if cand.any():
            inside[cand] = winding_number(tri, points[cand]) > 0.5
    return inside


def mesh_occupancy(tm, cfg: MeshConfig = DEFAULT_MESH) -> tuple[np.ndarray, np.ndarray, dict]:
    """Free voxels (X, Y, Z) bool, the centre (3,) of voxel 0 and counts, by the module's rules 2-4.

    Components of non-surface voxels are visited from the largest down: one enclosed by a solid
    body is occupied; the first that is not is the inside, and ``free_space`` keeps it alone.
    """
    lo, hi = (np.asarray(b, float) for b in tm.bounds)
    # voxel centres from lo to at most hi: no layer beyond the box (beyond it is blocked)
    shape = tuple(int(s) for s in np.floor((hi - lo) / cfg.voxel_m + 1e-4).astype(int) + 1)
    if min(shape) < 3:
        raise ValueError(f"mesh bounding box {tuple(hi - lo)} m is flat: no volume to fly in")
    if int(np.prod(shape)) > cfg.max_voxels:
        raise ValueError(f"mesh grid {shape} at {cfg.voxel_m} m exceeds max_voxels={cfg.max_voxels}")
    surface = surface_voxels(tm, lo, cfg.voxel_m, shape)
    blocked = surface.copy()
    labels, n = ndimage.label(~surface)
    sizes = np.bincount(labels.ravel(), minlength=n + 1)
    bodies = _solid_bodies(tm)
    n_solid = 0
    if bodies:
        rng = np.random.default_rng(0)
        for comp in np.argsort(sizes[1:])[::-1] + 1:
            cells = np.flatnonzero(labels.ravel() == comp)
            pick = np.unravel_index(rng.choice(cells, min(5, len(cells)), replace=False), shape)
            if _inside_solid(bodies, lo + cfg.voxel_m * np.stack(pick, 1)).mean() <= 0.5:
                break
            blocked |= labels == comp
            n_solid += 1
    vol = TsdfVolume(lo, cfg.voxel_m, cfg.voxel_m, np.where(blocked, -1.0, 1.0).astype(np.float32),
                     np.ones(shape, np.float32))
    space = free_space(vol, 0.0, SurfaceConfig(min_free_m3=0.0, max_noise_blob_m3=0.0,
                                               largest_free_only=True))
    counts = {"voxels_surface": int(surface.sum()), "components": int(n), "solid_components": n_solid,
              "solid_bodies": len(bodies), "voxels_sealed": space.sealed_voxels}
    return space.free, lo, counts


def hull_input(mesh: TriMesh, max_edge_m: float = 0.1) -> TriMesh:
    """``mesh`` with its faces subdivided to at most ``max_edge_m``, as CoACD's chunked input.

    ``scenes.decompose`` files faces by centroid into cells and skips cells with few faces, which
    suits dense scan meshes; a hand-made mesh's few large faces (a wall of two triangles) would be
    skipped or land in one cell, so they are split first. The ray mesh is left as it is.
    """
    import trimesh

    v, f = trimesh.remesh.subdivide_to_size(mesh.vertices_m, mesh.faces, max_edge=max_edge_m, max_iter=20)
    return TriMesh(v, f, name=mesh.name)


def reconstruct_mesh(path: str | Path, cfg: MeshConfig = DEFAULT_MESH) -> World:
    """A mesh file as a ``World``: the mesh as ray mesh, the box's slabs, the occupancy of the rules."""
    path = Path(path)
    tm = load_trimesh(path)
    free, origin, counts = mesh_occupancy(tm, cfg)
    lo, hi = (np.asarray(b, float) for b in tm.bounds)
    verts, faces = decimate(np.asarray(tm.vertices, float), np.asarray(tm.faces, np.int64), cfg.target_faces)
    walls = closing_walls(lo, hi, cfg.wall_thickness_m)
    meta = {"kind": "mesh", "watertight": bool(tm.is_watertight), "n_walls": len(walls),
            "voxel_m": cfg.voxel_m, "faces_file": len(tm.faces), "faces": len(faces), **counts,
            "free_volume_m3": float(free.sum() * cfg.voxel_m ** 3)}
    return World(name=str(path), bounds_min_m=tuple(float(x) for x in lo),
                 bounds_max_m=tuple(float(x) for x in hi), primitives=walls,
                 meshes=(TriMesh(verts, faces, path.stem),),
                 occupancy=VoxelGrid(tuple(float(x) for x in origin), cfg.voxel_m, ~free), meta=meta)
