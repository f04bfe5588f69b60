"""Scanned-world pipeline: readers, TSDF fusion, surface, occupancy and CoACD hulls.

The synthetic end-to-end test renders depth from a MuJoCo room with ``mj_multiRay`` into the
BundleFusion format (in a tilted, shifted scan frame), reconstructs it and compares against the
analytic SDF of the same primitives; rays cast with MuJoCo from observed free space check that the
ray mesh closes free space where the occupancy (and the ESDF) does. Real-data tests need
``SCAN_DATA_DIR`` (marker ``data``).
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import ConvexHull, cKDTree
from scipy.spatial.transform import Rotation
from skimage import io as skio

from scenes.decompose import DecomposeConfig, convex_decompose
from scenes.fields import compute_esdf
from scenes.geometry import sdf_primitives
from scenes.mjcf import RAY_GROUPS, build_spec
from scenes.scans.pipeline import SCAN_WORLDS, ScanConfig, reconstruct_scan, resolve_data_dir
from scenes.scans.readers import (
    NumpyOnlyUnpickler,
    ScanDataError,
    detect_format,
    load_numpy_pickle,
    read_fragment,
    read_keyframe,
    read_sequence_frame,
)
from scenes.scans.surface import SurfaceConfig, extract_surface, free_space
from scenes.scans.tsdf import TsdfConfig, TsdfVolume
from scenes.world import Box, Sphere

VOXEL_M = 0.05
W, H, F_PX = 160, 120, 110.0
ROOM = (4.0, 3.0, 2.4)  # interior x, y and wall height, metres; floor top at z = 0
PRIMS = (
    Box((2.0, 1.5, -0.05), (4.2, 3.2, 0.1)),                       # floor slab
    Box((-0.05, 1.5, 1.2), (0.1, 3.2, 2.4)), Box((4.05, 1.5, 1.2), (0.1, 3.2, 2.4)),
    Box((2.0, -0.05, 1.2), (4.2, 0.1, 2.4)), Box((2.0, 3.05, 1.2), (4.2, 0.1, 2.4)),
    Box((2.7, 1.0, 0.375), (1.0, 0.6, 0.75)),                      # table
    Sphere((1.2, 2.0, 0.7), 0.35),
)
# Scan frame = a tilt about a horizontal axis (the smallest rotation from +z to the scan's floor
# normal) and a shift along the tilted normal, so that alignment must recover the world exactly.
R_TILT = Rotation.from_rotvec([-0.78, 0.05, 0.0]).as_matrix()
C_SCAN = R_TILT @ np.array([0.0, 0.0, 1.7])


def room_model() -> mujoco.MjModel:
    spec = mujoco.MjSpec()
    for p in PRIMS:
        if isinstance(p, Box):
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, pos=p.center_m,
                                    size=0.5 * np.asarray(p.size_m))
        else:
            spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=p.center_m,
                                    size=[p.radius_m, 0, 0])
    return spec.compile()


def camera_poses() -> list[np.ndarray]:
    """Camera-to-world (4, 4), OpenCV axes: 5 positions x 6 yaws, pitched 20 deg down."""
    poses = []
    for x, y in [(0.8, 0.7), (3.4, 0.5), (3.3, 2.4), (0.6, 2.6), (2.0, 1.9)]:
        for yaw in np.radians(np.arange(0, 360, 60) + 15):
            pitch = np.radians(-20)
            fwd = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
            right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])
            T = np.eye(4)
            T[:3, :3] = np.stack([right, np.cross(fwd, right), fwd], axis=1)
            T[:3, 3] = (x, y, 1.4)
            poses.append(T)
    return poses


def render_depth(model: mujoco.MjModel, data: mujoco.MjData, c2w: np.ndarray) -> np.ndarray:
    """z-depth (H, W) metres by ray casting, 0 where no geometry is hit."""
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    d_cam = np.stack([(u - W / 2) / F_PX, (v - H / 2) / F_PX, np.ones_like(u, float)], -1).reshape(-1, 3)
    d_cam /= np.linalg.norm(d_cam, axis=1, keepdims=True)
    vec = d_cam @ c2w[:3, :3].T
    dist, geomid = np.zeros(len(vec)), np.zeros(len(vec), np.int32)
    mujoco.mj_multiRay(model, data, c2w[:3, 3].copy(), vec.ravel().copy(), None, 1, -1,
                       geomid, dist, None, len(vec), 20.0)
    return np.where(dist > 0, dist * d_cam[:, 2], 0.0).reshape(H, W)


def write_keyframes(folder: Path) -> list[np.ndarray]:
    """Render the room and write BundleFusion keyframes in the scan frame; returns true poses."""
    model = room_model()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    poses = camera_poses()
    for i, c2w in enumerate(poses):
        depth = render_depth(model, data, c2w)
        skio.imsave(folder / f"depth_{i:02d}.png", np.round(depth * 1000).astype(np.uint16),
                    check_contrast=False)
        r_c2s = R_TILT @ c2w[:3, :3]
        R = r_c2s.T
        t = -R @ (R_TILT @ c2w[:3, 3] + C_SCAN)
        (folder / f"color_{i:02d}.cam").write_text(
            " ".join(f"{x:.9f}" for x in np.concatenate([t, R.ravel()])) + "\n"
            + f"{F_PX} 0 0 1 {W / 2} {H / 2}\n")
    return poses


SYN_CFG = ScanConfig(tsdf=TsdfConfig(voxel_m=VOXEL_M))


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    folder = tmp_path_factory.mktemp("bf_room")
    poses = write_keyframes(folder)
    world = reconstruct_scan(folder, SYN_CFG, progress=False)
    return folder, poses, world


def voxel_centres(grid) -> np.ndarray:
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in grid.occupied.shape], indexing="ij"), -1)
    return np.asarray(grid.origin_m) + idx.reshape(-1, 3) * grid.voxel_m


# --- synthetic end-to-end -------------------------------------------------------------------------

def test_synthetic_alignment_recovers_world_frame(synthetic):
    _, _, world = synthetic
    n_scan = np.asarray(world.meta["floor_normal_scan"])
    assert np.degrees(np.arccos(np.clip(n_scan @ (R_TILT @ [0, 0, 1.0]), -1, 1))) < 0.5
    T = np.asarray(world.meta["scan_to_world"])
    # the scan -> world transform must undo the synthetic one: world = T (R_TILT p + C_SCAN)
    p = np.array([[1.0, 2.0, 0.5], [3.0, 0.5, 2.0]])
    back = (p @ R_TILT.T + C_SCAN) @ T[:3, :3].T + T[:3, 3]
    assert np.abs(back - p).max() < 0.02


def _cast(world, starts: np.ndarray, dirs: np.ndarray, max_range_m: float) -> np.ndarray:
    """Ray distances (N,) from ``starts`` (N, 3) along unit ``dirs`` (N, 3) against the ray mesh,
    as the ray sensor casts them (-1: no hit)."""
    model = build_spec(world).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dist, geomid = np.zeros(len(starts)), np.zeros(1, np.int32)
    for i, (p, d) in enumerate(zip(starts, dirs, strict=True)):
        dist[i] = mujoco.mj_ray(model, data, p, d, RAY_GROUPS, 1, -1, geomid)
    return np.where(dist < max_range_m, dist, -1.0)


def test_synthetic_surface_matches_true_sdf(synthetic):
    """Where a real surface was observed, the mesh lies on it. The mesh also closes free space at
    the frontier to unknown space (above the walls, in shadows), so the surface is probed from
    free space: from points 2-4 voxels in front of a primitive, observed free from 1 voxel in front
    of the surface on, a ray down the true SDF gradient must hit at the true distance."""
    _, _, world = synthetic
    mesh, grid = world.meshes[0], world.occupancy
    assert len(mesh.faces) > 5000
    rng = np.random.default_rng(1)
    inner = ndimage.binary_erosion(~grid.occupied, np.ones((3, 3, 3)))  # 26-neighbours free too
    q = voxel_centres(grid)[inner.ravel()]
    q = q + rng.uniform(-0.3, 0.3, q.shape) * VOXEL_M  # off the voxel centres (= MC vertex lines)
    sdf = sdf_primitives(q, PRIMS)
    q = q[(sdf > 2 * VOXEL_M) & (sdf < 4 * VOXEL_M)]
    q = q[rng.choice(len(q), min(len(q), 4000), replace=False)]
    sdf, eps = sdf_primitives(q, PRIMS), 1e-4
    grad = np.stack([sdf_primitives(q + eps * e, PRIMS) - sdf_primitives(q - eps * e, PRIMS)
                     for e in np.eye(3)], 1)
    n = grad / np.linalg.norm(grad, axis=1, keepdims=True)
    observed = np.ones(len(q), bool)
    for front_vox in (1.0, 1.5, 2.0):
        front = q - (sdf - front_vox * VOXEL_M)[:, None] * n
        idx = np.rint((front - np.asarray(grid.origin_m)) / grid.voxel_m).astype(int)
        observed &= ~grid.occupied[tuple(idx.T)]
    assert observed.mean() > 0.7, observed.mean()
    err = np.abs(_cast(world, q[observed], -n[observed], 10.0) - sdf[observed])
    assert np.percentile(err, 95) < 0.5 * VOXEL_M, np.percentile(err, [50, 95, 99]) / VOXEL_M
    assert np.percentile(err, 99) < 1.0 * VOXEL_M, np.percentile(err, [99, 99.5, 100]) / VOXEL_M
    lo, hi = np.asarray(world.bounds_min_m), np.asarray(world.bounds_max_m)
    np.testing.assert_allclose(lo, mesh.vertices_m.min(0))
    assert lo[2] > -VOXEL_M and abs(lo[0]) < 2 * VOXEL_M and abs(lo[1]) < 2 * VOXEL_M
    assert abs(hi[0] - ROOM[0]) < 2 * VOXEL_M and abs(hi[1] - ROOM[1]) < 2 * VOXEL_M


def test_synthetic_occupancy_free_is_really_free(synthetic):
    _, _, world = synthetic
    grid = world.occupancy
    centres = voxel_centres(grid)
    sdf = sdf_primitives(centres, PRIMS)
    free = ~grid.occupied.ravel()
    assert free.sum() > 10_000
    assert (sdf[free] < 0).mean() < 1e-3 and sdf[free].min() > -VOXEL_M, np.sort(sdf[free])[:5]
    # never-observable space is occupied: outside the walls, below the floor, above the walls
    outside = (centres[:, 0] < -0.1 - VOXEL_M) | (centres[:, 0] > ROOM[0] + 0.1 + VOXEL_M) \
        | (centres[:, 1] < -0.1 - VOXEL_M) | (centres[:, 1] > ROOM[1] + 0.1 + VOXEL_M) \
        | (centres[:, 2] < -VOXEL_M) | (centres[:, 2] > ROOM[2] + 3 * VOXEL_M)
    assert outside.sum() > 1000 and not free[outside].any()
    # and most of the open room the cameras looked at is free
    room = (sdf > 0.2) & (centres[:, 2] > 0.3) & (centres[:, 2] < 1.8)
    assert free[room].mean() > 0.6, free[room].mean()


def _fibonacci_dirs(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * i / n), np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


def test_synthetic_ray_mesh_closes_observed_free_space(synthetic):
    """Rays from observed free space never escape through the unknown frontier, and every hit lies
    where the occupancy (and so the ESDF) turns occupied: sensor, collisions and fields agree."""
    _, _, world = synthetic
    grid, max_range_m = world.occupancy, 10.0  # the ray sensor's range (sim.sensing.rays)
    free = ~grid.occupied
    origin = np.asarray(grid.origin_m)
    # start points: free voxels at least 2 voxels from any occupied one, all over free space
    cand = np.argwhere(ndimage.distance_transform_edt(np.pad(free, 1))[1:-1, 1:-1, 1:-1] >= 2)
    rng = np.random.default_rng(0)
    starts = origin + grid.voxel_m * (cand[rng.choice(len(cand), 200, replace=False)]
                                      + rng.uniform(-0.3, 0.3, (200, 3)))
    dirs = _fibonacci_dirs(256)
    model = build_spec(world).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    dist = np.zeros((len(starts), len(dirs)))
    geomid = np.zeros(len(dirs), np.int32)
    for i, p in enumerate(starts):
        mujoco.mj_multiRay(model, data, p, dirs.ravel().copy(), RAY_GROUPS, 1, -1, geomid, dist[i],
                           None, len(dirs), max_range_m)
    # (a) no escape: every ray hits the ray mesh within range
    assert ((dist >= 0) & (dist < max_range_m)).all(), ((dist < 0) | (dist >= max_range_m)).sum()
    hits = (starts[:, None] + dist[..., None] * dirs).reshape(-1, 3)
    # (b) every hit lies within 1.5 voxels of an occupied voxel that borders free space
    shell = grid.occupied & ndimage.binary_dilation(free, np.ones((3, 3, 3)))
    near, _ = cKDTree(origin + grid.voxel_m * np.argwhere(shell)).query(hits)
    assert near.max() < 1.5 * grid.voxel_m, np.percentile(near, [50, 99, 100]) / grid.voxel_m
    # (c) the ESDF the planners and the collision check use is ~0 where the rays stop
    esdf = compute_esdf(world)(hits)
    assert np.abs(esdf).max() < 2 * grid.voxel_m, np.percentile(np.abs(esdf), [50, 99, 100])
    # and no ray crossed occupied space before its hit (no hole over an obstacle): the occupancy's
    # signed distance along every 8th ray stays above -1 voxel up to a voxel before the hit
    edt = ndimage.distance_transform_edt
    occ = np.pad(grid.occupied, 1, constant_values=True)
    sd = np.where(occ, 0.5 - edt(occ), edt(~occ) - 0.5)[1:-1, 1:-1, 1:-1]  # voxels, 0 on the boundary
    t = np.linspace(0.0, 1.0, 64)
    along = np.maximum(dist[:, ::8] - grid.voxel_m, 0)[..., None] * t
    pts = starts[:, None, None] + along[..., None] * dirs[::8, None]
    sd_along = ndimage.map_coordinates(sd, ((pts - origin) / grid.voxel_m).reshape(-1, 3).T, order=1)
    assert sd_along.min() > -1.0, np.sort(sd_along)[:5]


def test_free_space_cleanup_rules():
    """Small free pockets are sealed, tiny observed floaters cleared, unknown specks kept."""
    shape, vox = (40, 30, 20), 0.05
    tsdf, weight = np.ones(shape, np.float32), np.ones(shape, np.float32)
    weight[:, :, 15:] = 0                         # unknown above z index 15
    tsdf[[0, -1]], tsdf[:, [0, -1]], tsdf[:, :, 0] = -0.5, -0.5, -0.5   # observed walls, floor
    tsdf[5:8, 5:8, 5:8] = -0.5                    # fully observed floater of 27 voxels
    weight[20:22, 20:22, 5:7] = 0                 # an unknown speck inside free space
    tsdf[30:33, 5:8, 17:19], weight[30:33, 5:8, 17:19] = 1.0, 1.0   # free pocket in unknown
    vol = TsdfVolume(np.zeros(3), vox, 3 * vox, tsdf, weight)
    big = free_space(vol, 1 / 6, SurfaceConfig(max_noise_blob_m3=30 * vox**3))
    small = free_space(vol, 1 / 6, SurfaceConfig(max_noise_blob_m3=20 * vox**3))
    for sp in (big, small):
        assert not sp.free[30:33, 5:8, 17:19].any()          # pocket sealed
        assert not sp.free[20:22, 20:22, 5:7].any()          # unknown stays occupied
        assert not sp.free[:, :, 15:].any() and sp.free[10:30, 10:20, 2:14].all()
    assert big.free[5:8, 5:8, 5:8].all() and not small.free[5:8, 5:8, 5:8].any()
    verts, faces = extract_surface(small.values, vol.origin_m, vox)
    edges = np.sort(faces[:, [[0, 1], [1, 2], [2, 0]]].reshape(-1, 2), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert (uses == 2).all()                                 # closed: no boundary edge
    assert verts[:, 2].max() < 15 * vox                      # the frontier below unknown space


def _hull_distance(points: np.ndarray, hulls) -> np.ndarray:
    """max over a hull's face planes = 0 on it, < 0 inside; min over hulls. (N,) metres."""
    best = np.full(len(points), np.inf)
    for h in hulls:
        eq = ConvexHull(h.vertices_m).equations
        np.minimum(best, (points @ eq[:, :3].T + eq[:, 3]).max(1), out=best)
    return best


def test_synthetic_coacd_hulls_cover_surface(synthetic):
    _, _, world = synthetic
    cfg = DecomposeConfig(chunk_m=2.5)
    hulls = convex_decompose(world.meshes[0], cfg, progress=False)
    assert 4 <= len(hulls) < 1000   # 667 at the twelfth session's tighter defaults (137 before)
    for h in hulls:
        assert len(h.vertices_m) >= 4 and ConvexHull(h.vertices_m).volume > 0
    rng = np.random.default_rng(0)
    v = world.meshes[0].vertices_m
    pts = v[rng.choice(len(v), 4000, replace=False)]
    assert (_hull_distance(pts, hulls) < 0.05).mean() > 0.95
    again = convex_decompose(world.meshes[0], cfg, progress=False)
    assert len(again) == len(hulls) and np.allclose(again[0].vertices_m, hulls[0].vertices_m)


def test_sequence_reader_matches_keyframes(synthetic, tmp_path):
    folder, poses, _ = synthetic
    seq = tmp_path / "seq-01"
    seq.mkdir()
    kf = read_keyframe(folder / "depth_03.png")
    np.savetxt(tmp_path / "camera-intrinsics.txt", kf.K)
    skio.imsave(seq / "frame-000000.depth.png", np.round(kf.depth_m * 1000).astype(np.uint16),
                check_contrast=False)
    np.savetxt(seq / "frame-000000.pose.txt", kf.cam_to_world)
    assert detect_format(tmp_path) == "rgbd_sequence"
    fr = read_sequence_frame(seq / "frame-000000.depth.png")
    np.testing.assert_allclose(fr.depth_m, kf.depth_m)
    np.testing.assert_allclose(fr.cam_to_world, kf.cam_to_world, atol=1e-9)
    # the .cam pose, read as world-to-camera, is the rendered pose in the scan frame
    np.testing.assert_allclose(kf.cam_to_world[:3, :3], R_TILT @ poses[3][:3, :3], atol=1e-6)


# --- restricted unpickler -------------------------------------------------------------------------

def _write_legacy_pth(path: Path, payload) -> None:
    with open(path, "wb") as fh:
        for obj in (0x1950A86A20F9469CFC6C, 1001, {"protocol_version": 1001, "little_endian": True}):
            pickle.dump(obj, fh, protocol=2)
        pickle.dump(payload, fh, protocol=2)


class _Evil:
    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_unpickler_rejects_code_execution(tmp_path):
    evil = _Evil()
    evil.marker = str(tmp_path / "pwned")
    _write_legacy_pth(tmp_path / "cloud_bin_0.pth", evil)
    with pytest.raises(ScanDataError, match=r"refusing to load global (posix|os|nt)\.system"):
        load_numpy_pickle(tmp_path / "cloud_bin_0.pth")
    assert not (tmp_path / "pwned").exists()
    with pytest.raises(pickle.UnpicklingError):
        NumpyOnlyUnpickler.find_class(None, "builtins", "eval")


def test_unpickler_roundtrip_and_truncation(tmp_path):
    pts = np.random.default_rng(1).normal(size=(500, 3))
    _write_legacy_pth(tmp_path / "a.pth", pts)
    np.testing.assert_array_equal(load_numpy_pickle(tmp_path / "a.pth"), pts)
    blob = (tmp_path / "a.pth").read_bytes()
    (tmp_path / "b.pth").write_bytes(blob[: len(blob) // 2])
    with pytest.raises(ScanDataError, match="truncated or corrupt"):
        load_numpy_pickle(tmp_path / "b.pth")


def _data_dir() -> Path:
    if not os.environ.get("SCAN_DATA_DIR"):
        pytest.skip("SCAN_DATA_DIR is not set (CI sets it to ../shared/data)")
    if not Path(os.environ["SCAN_DATA_DIR"]).is_dir():
        pytest.skip(f"SCAN_DATA_DIR={os.environ['SCAN_DATA_DIR']} does not exist (no scan data here)")
    return resolve_data_dir(None)


@pytest.mark.data
def test_real_fragment_loads_and_matches_gt_log():
    folder = _data_dir() / SCAN_WORLDS["sun3d"]
    f0, f1 = read_fragment(folder / "cloud_bin_0.pth"), read_fragment(folder / "cloud_bin_1.pth")
    assert f0.points_m.dtype == np.float64 and 5_000 < len(f0.points_m) < 40_000
    assert np.abs(f0.points_m[:, :2]).max() <= 1.5 + 1e-6 and f0.points_m[:, 2].max() <= 3.5 + 1e-6
    first = (folder / "gt.log").read_text().splitlines()
    i, j = (int(x) for x in first[0].split()[:2])
    gt = np.array([[float(x) for x in ln.split()] for ln in first[1:5]])
    assert (i, j) == (0, 1)
    np.testing.assert_allclose(np.linalg.inv(f0.cam_to_world) @ f1.cam_to_world, gt, atol=1e-6)


# --- real-data subsets ------------------------------------------------------------------------------

def _angle_deg(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.degrees(np.arccos(abs(a @ b) / np.linalg.norm(a) / np.linalg.norm(b))))


def _aligned_floor_tilt_deg(world) -> float:
    v = world.meshes[0].vertices_m
    floor = v[np.abs(v[:, 2]) < 0.05]
    assert len(floor) > 500
    normal = np.linalg.svd(floor - floor.mean(0), full_matrices=False)[2][2]
    return _angle_deg(normal, [0, 0, 1])


@pytest.mark.data
@pytest.mark.parametrize("world_name, stride, scan_normal", [
    ("bundlefusion_apt0", 20, (-0.02, 0.71, 0.70)),   # README: floor normal in the scan frame
    ("sun3d", 10, (0.0, 1.0, 0.0)),                    # README: y up, level within ~2 deg
])
def test_real_subset_reconstructs_with_floor(world_name, stride, scan_normal):
    folder = _data_dir() / SCAN_WORLDS[world_name]
    world = reconstruct_scan(folder, ScanConfig(frame_stride=stride), progress=False)
    assert world.meta["frames_used"] == len(range(0, world.meta["frames_available"], stride))
    assert _angle_deg(world.meta["floor_normal_scan"], scan_normal) < 5.0
    assert _aligned_floor_tilt_deg(world) < 5.0
    ext = world.extent_m
    assert len(world.meshes[0].faces) > 10_000
    assert 2.0 < ext[0] < 9.0 and 2.0 < ext[1] < 9.0 and 1.5 < ext[2] < 3.5, ext
    assert abs(world.bounds_min_m[2]) < 0.25
    assert 0.01 < (~world.occupancy.occupied).mean() < 0.8


# --- bad input ---------------------------------------------------------------------------------------

def _one_line(exc: pytest.ExceptionInfo) -> str:
    msg = str(exc.value)
    assert "\n" not in msg and msg
    return msg


def test_missing_directory_is_one_line_error(tmp_path, monkeypatch):
    with pytest.raises(ScanDataError) as exc:
        reconstruct_scan(tmp_path / "nope")
    msg = _one_line(exc)
    assert "python -m scenes.build" in msg and "3dmatch.cs.princeton.edu" in msg
    assert "sun3d.cs.princeton.edu" in msg and "bundlefusion" in msg.lower()
    monkeypatch.delenv("SCAN_DATA_DIR", raising=False)
    with pytest.raises(ScanDataError) as exc:
        resolve_data_dir(None, "sun3d")
    msg = _one_line(exc)
    assert "SCAN_DATA_DIR" in msg and SCAN_WORLDS["sun3d"] in msg
    assert isinstance(exc.value, FileNotFoundError)


def test_unknown_layout_is_error(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(ScanDataError, match="unknown scan layout") as exc:
        detect_format(tmp_path)
    _one_line(exc)


def test_corrupt_png_is_clear_error(tmp_path):
    (tmp_path / "depth_00.png").write_bytes(b"\x89PNG\r\n\x1a\n" + b"garbage" * 20)
    (tmp_path / "color_00.cam").write_text("0 0 0 1 0 0 0 1 0 0 0 1\n500 0 0 1 320 240\n")
    with pytest.raises(ScanDataError, match="cannot read depth image .*depth_00.png") as exc:
        reconstruct_scan(tmp_path, progress=False)
    _one_line(exc)


def _workers_in_pool(_: int) -> int:
    from scenes.decompose import DecomposeConfig, _n_workers
    return _n_workers(DecomposeConfig(workers=4, min_parallel_chunks=1), 10)


def test_decomposition_runs_serially_inside_an_evaluation_worker():
    # A scan converted on a cold cache inside sim.evaluate's (daemonic) pool may not start a pool of
    # its own ("daemonic processes are not allowed to have children"): it runs its cells serially.
    import multiprocessing as mp

    from scenes.decompose import DecomposeConfig, _n_workers
    assert _n_workers(DecomposeConfig(workers=4, min_parallel_chunks=1), 10) == 4
    with mp.get_context("spawn").Pool(1) as pool:
        assert pool.map(_workers_in_pool, [0]) == [1]
