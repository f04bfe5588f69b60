"""OctoMap worlds (``fr079``, any ``.bt``/``.ot``): reading through pyoctomap, occupancy, ray mesh.

Synthetic tests build a small tree with the binding itself (a corridor of observed free leaves,
walls, unobserved space around, a stray unobserved voxel and a free pocket), so the oracle is what
was inserted. The real-data tests (marker ``data``) check the FR-079 leaf counts stated in the data
README, and that MuJoCo rays from the corridor end where the occupancy grid's observed free space
ends. The full build with CoACD hulls (23 min on the shared 2-core machine) is measured, not
tested: `results/scenes/README.md`.
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco
import numpy as np
import pytest
from scipy import ndimage
from scipy.spatial import cKDTree

from scenes import build
from scenes.mjcf import RAY_GROUPS, build_spec
from scenes.registry import OCTOMAP_NAMES, WorldSpecError, parse_world_spec
from scenes.scans.octomap import (
    FREE,
    OCCUPIED,
    OCTOMAP_WORLDS,
    UNKNOWN,
    OctomapConfig,
    octomap_path,
    rasterise,
    read_octomap,
    reconstruct_octomap,
)
from scenes.scans.readers import ScanDataError

pyoctomap = pytest.importorskip("pyoctomap")

RES = 0.1
# observed free corridor (voxel index box), walls of occupied leaves 2 voxels thick around it
FREE_BOX = ((2, 30), (2, 12), (2, 10))
SPECK = (15, 7, 6)          # one voxel the "laser" never observed, amid free space
POCKET = (40, 3, 3)         # a lone observed free voxel out in unknown space


def _centre(i, j, k):
    return np.array([i, j, k], float) * RES + 0.5 * RES


def _synthetic_tree(path: Path) -> dict:
    tree = pyoctomap.OcTree(RES)
    (x0, x1), (y0, y1), (z0, z1) = FREE_BOX
    n_free = n_occ = 0
    for i in range(x0 - 2, x1 + 2):
        for j in range(y0 - 2, y1 + 2):
            for k in range(z0 - 2, z1 + 2):
                inside = x0 <= i < x1 and y0 <= j < y1 and z0 <= k < z1
                if (i, j, k) == SPECK:
                    continue
                if inside:
                    tree.updateNode(_centre(i, j, k), False)
                    n_free += 1
                elif i >= x0 - 2 and not (i >= x1 and y0 <= j < y1 and z0 <= k < z1):
                    tree.updateNode(_centre(i, j, k), True)   # walls; the +x end stays unobserved
                    n_occ += 1
    tree.updateNode(_centre(*POCKET), False)
    n_free += 1
    assert tree.writeBinary(str(path))
    return {"free": n_free, "occupied": n_occ}


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    path = tmp_path_factory.mktemp("octomap") / "corridor.bt"
    counts = _synthetic_tree(path)
    return path, counts, reconstruct_octomap(path, progress=False)


def test_reads_leaves_and_rasterises(synthetic):
    path, counts, _ = synthetic
    leaves = read_octomap(path)
    assert leaves.resolution_m == pytest.approx(RES)
    labels, origin = rasterise(leaves)
    # pruning may merge leaves; the voxel counts are exact
    assert (labels == FREE).sum() == counts["free"] and (labels == OCCUPIED).sum() == counts["occupied"]
    idx = np.rint((_centre(*SPECK) - origin) / RES).astype(int)
    assert labels[tuple(idx)] == UNKNOWN
    np.testing.assert_allclose(origin % RES, 0.5 * RES, atol=1e-6)  # OctoMap's key grid


def test_occupancy_keeps_observed_free_only(synthetic):
    _, counts, world = synthetic
    occ = world.occupancy
    free = ~occ.occupied
    (x0, x1), (y0, y1), (z0, z1) = FREE_BOX

    def at(ijk):
        return free[tuple(np.rint((_centre(*ijk) - np.asarray(occ.origin_m)) / RES).astype(int))]

    assert at((10, 5, 5)) and at(SPECK)           # the stray unobserved voxel amid free is cleared
    assert not at(POCKET)                          # the lone pocket is not the largest component
    assert not at((x1 + 1, 5, 5)) and not at((x0 - 1, 5, 5))   # unobserved end, occupied wall
    assert free.sum() == (x1 - x0) * (y1 - y0) * (z1 - z0)
    assert world.meta["leaves_free"] >= 1 and world.meta["voxels_observed_free"] == counts["free"]


def test_ray_mesh_ends_where_observed_free_space_ends(synthetic):
    """mj_ray from the corridor, in all directions, ends where observed free space ends, also
    towards the unobserved (+x) end."""
    _, _, world = synthetic
    occ = world.occupancy
    rays = _cast_all(world, np.array([[1.0, 0.6, 0.55], [2.6, 0.35, 0.3], [0.4, 1.05, 0.9]]), 300)
    _check_rays_against_grid(occ, *rays)
    # straight down the corridor towards the unobserved end: the frontier is the face at x = 3.0 m
    model, data = _model(world)
    d = mujoco.mj_ray(model, data, np.array([1.0, 0.65, 0.55]), np.array([1.0, 0, 0]), RAY_GROUPS, 1, -1,
                      np.zeros(1, np.int32))
    assert d == pytest.approx(2.0, abs=1e-4)


def test_ot_file_and_world_spec(tmp_path, synthetic):
    path, _, world = synthetic
    tree = pyoctomap.OcTree(0.1)
    assert tree.readBinary(str(path))
    ot = tmp_path / "corridor.ot"
    assert tree.write(str(ot))
    spec = parse_world_spec(str(ot))
    assert (spec.kind, spec.path) == ("octomap", str(ot.resolve()))
    again = reconstruct_octomap(ot, progress=False)
    np.testing.assert_array_equal(again.occupancy.occupied, world.occupancy.occupied)
    assert parse_world_spec("fr079").kind == "octomap" and set(OCTOMAP_NAMES) == set(OCTOMAP_WORLDS)
    with pytest.raises(WorldSpecError, match="not found"):
        parse_world_spec(str(tmp_path / "missing.bt"))


def test_bad_files_are_one_line_errors(tmp_path):
    garbage = tmp_path / "garbage.bt"
    garbage.write_bytes(np.random.default_rng(0).bytes(4096))
    with pytest.raises(ScanDataError, match="cannot read OctoMap") as e:
        read_octomap(garbage)
    assert "\n" not in str(e.value)
    color = tmp_path / "color.ot"
    color.write_text("# Octomap OcTree file\nid ColorOcTree\nsize 1\nres 0.1\ndata\n")
    with pytest.raises(ScanDataError, match="only OcTree"):
        read_octomap(color)


def test_missing_data_is_one_line_with_source(tmp_path, monkeypatch, capsys):
    monkeypatch.delenv("SCAN_DATA_DIR", raising=False)
    with pytest.raises(ScanDataError) as e:
        octomap_path("fr079")
    msg = str(e.value)
    assert "\n" not in msg and "SCAN_DATA_DIR" in msg and OCTOMAP_WORLDS["fr079"] in msg
    assert "octomap/share/data/geb079.bt" in msg and "Hornung" in msg
    assert "python -m scenes.build fr079" in msg
    assert isinstance(e.value, FileNotFoundError)
    monkeypatch.setenv("SCENE_CACHE_DIR", str(tmp_path / "cache"))
    assert build.main(["fr079", "--data-dir", str(tmp_path)]) == 1
    out, err = capsys.readouterr()
    assert out == "" and len(err.strip().splitlines()) == 1 and "geb079.bt" in err


# --- helpers ---------------------------------------------------------------------------------------

def _fibonacci_dirs(n: int) -> np.ndarray:
    i = np.arange(n) + 0.5
    phi, theta = np.arccos(1 - 2 * i / n), np.pi * (1 + 5**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.sin(theta) * np.sin(phi), np.cos(phi)], 1)


def _model(world):
    model = build_spec(world).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _cast_all(world, starts: np.ndarray, n_dirs: int, max_range_m: float = 50.0):
    """(starts (S, 3), dirs (D, 3), distances (S, D)) of ``mj_multiRay`` against the ray groups."""
    model, data = _model(world)
    dirs = _fibonacci_dirs(n_dirs)
    dist = np.zeros((len(starts), n_dirs))
    geomid = np.zeros(n_dirs, np.int32)
    for i, p in enumerate(starts):
        mujoco.mj_multiRay(model, data, p, dirs.ravel().copy(), RAY_GROUPS, 1, -1, geomid, dist[i], None,
                           n_dirs, max_range_m)
    return starts, dirs, dist


def _blocked_at(occ, pts: np.ndarray) -> np.ndarray:
    idx = np.rint((pts - np.asarray(occ.origin_m)) / occ.voxel_m).astype(int)
    inside = np.all((idx >= 0) & (idx < np.asarray(occ.occupied.shape)), axis=-1)
    out = np.ones(pts.shape[:-1], bool)  # beyond the grid: blocked
    out[inside] = occ.occupied[tuple(idx[inside].T)]
    return out


def _check_rays_against_grid(occ, starts, dirs, dist, max_range_m: float = 50.0) -> None:
    """Rays and occupancy agree: (a) every ray from free space hits within range (nothing leaves
    observed free space); (b) every hit lies within 1.5 voxels of a blocked voxel that borders free
    space; (c) no ray crossed blocked space before its hit: the occupancy's signed distance along the
    ray (voxels, 0 on the free/blocked faces) stays above -1 (marching cubes' chamfers clip the
    corners of blocked voxels by less than that; a wall, or an unobserved slab, is deeper)."""
    v, origin = occ.voxel_m, np.asarray(occ.origin_m)
    assert ((dist > 0) & (dist < max_range_m)).all(), ((dist <= 0) | (dist >= max_range_m)).sum()
    hits = (starts[:, None] + dist[..., None] * dirs[None]).reshape(-1, 3)
    free = ~occ.occupied
    shell = occ.occupied & ndimage.binary_dilation(free, np.ones((3, 3, 3)))
    near, _ = cKDTree(origin + v * np.argwhere(shell)).query(hits)
    assert near.max() < 1.5 * v, np.percentile(near, [50, 99, 100]) / v
    edt = ndimage.distance_transform_edt
    blocked = np.pad(occ.occupied, 1, constant_values=True)
    sd = np.where(blocked, 0.5 - edt(blocked), edt(~blocked) - 0.5)   # padded: index 1 is voxel 0
    t = np.linspace(0.0, 1.0, 96)
    pts = starts[:, None, None] + (dist[..., None] * t)[..., None] * dirs[None, :, None]
    sd_along = ndimage.map_coordinates(sd, ((pts - origin) / v + 1).reshape(-1, 3).T, order=1, cval=-9.0)
    assert sd_along.min() > -1.0, np.sort(sd_along)[:5]


# --- real data: FR-079 -----------------------------------------------------------------------------

def _fr079() -> Path:
    root = os.environ.get("SCAN_DATA_DIR")
    if not root or not (Path(root) / OCTOMAP_WORLDS["fr079"]).is_file():
        pytest.skip("SCAN_DATA_DIR is not set or holds no octomap/fr079/geb079.bt")
    return octomap_path("fr079")


@pytest.fixture(scope="module")
def fr079_world():
    return reconstruct_octomap(_fr079(), OctomapConfig(), progress=False, name="fr079")


@pytest.mark.data
def test_fr079_leaf_counts_match_readme():
    leaves = read_octomap(_fr079())
    assert leaves.resolution_m == pytest.approx(0.08)
    assert (leaves.n_occupied, leaves.n_free) == (143_729, 284_415)
    lo = (leaves.centres_m - 0.5 * leaves.sizes_m[:, None]).min(0)
    hi = (leaves.centres_m + 0.5 * leaves.sizes_m[:, None]).max(0)
    np.testing.assert_allclose(lo, (-8.0, -7.52, -0.32), atol=0.01)
    np.testing.assert_allclose(hi, (30.96, 7.44, 2.8), atol=0.01)


@pytest.mark.data
def test_fr079_rays_end_at_observed_free_space(fr079_world):
    w = fr079_world
    occ = w.occupancy
    assert 0.9 * 480 < w.meta["free_volume_m3"] < 1.02 * 480       # ~937k of 950k observed free voxels
    assert len(w.meshes[0].faces) <= 200_000 and np.all(w.extent_m > (35, 12, 2.5))
    # start points: free cells at least 3 voxels from any blocked one, all over the floor
    clear = ndimage.distance_transform_edt(np.pad(~occ.occupied, 1))[1:-1, 1:-1, 1:-1] >= 3
    cand = np.argwhere(clear)
    rng = np.random.default_rng(0)
    starts = np.asarray(occ.origin_m) + occ.voxel_m * cand[rng.choice(len(cand), 40, replace=False)]
    _check_rays_against_grid(occ, *_cast_all(w, starts, 128))


@pytest.mark.data
def test_fr079_start_goal_sampling(fr079_world):
    from scenes.fields import compute_esdf
    from scenes.sampling import DEFAULT_SAMPLING, episode_rng, line_of_sight, sample_pair

    esdf = compute_esdf(fr079_world)
    occ = fr079_world.occupancy
    for ep in range(3):
        s, g = sample_pair(esdf, episode_rng(0, ep))
        assert np.linalg.norm(g - s) >= DEFAULT_SAMPLING.min_separation_m
        assert (esdf(np.stack([s, g])) > 0.4).all() and not line_of_sight(esdf, s, g)
        assert not _blocked_at(occ, np.stack([s, g])).any()
