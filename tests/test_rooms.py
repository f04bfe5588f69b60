"""Structured indoor worlds (``scenes.structured``): rooms, rooms2, corridors, traps.

Every oracle measures the built geometry (signed distances, ray casts, flood fills of a rasterised
slice, the geodesic field), not the generator's own bookkeeping, except where it needs to know where
a door was meant to be.
"""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy import ndimage

from scenes.fields import reachable_fraction
from scenes.generators import MAX_COUNT, STRUCTURED_KINDS, generate
from scenes.geometry import quat_to_mat, ray_primitives, sdf_primitives
from scenes.registry import ACCEPTED_FORMS, GENERATED_KINDS, WorldSpec, WorldSpecError, parse_world_spec
from scenes.sampling import episode_rng, sample_random_episode
from scenes.scene import load_scene
from scenes.show import default_z
from scenes.structured import DEFAULT_STRUCTURED as CFG
from scenes.structured import StructuredConfig
from scenes.world import Box, World

BUILDINGS = ("rooms", "rooms2", "corridors")
SLICE_STEP_M = 0.05
FREE_MARGIN_M = 0.05   # a slice cell is free if it is this far from every surface


def _clutter(w: World):
    return w.primitives[: w.meta["n_obstacle_boxes"]]


def _interior_structure(w: World):
    """Everything but the six closing walls (listed last)."""
    return w.primitives[: len(w.primitives) - w.meta["n_walls"]]


def _slice(w: World, z_m: float, prims=None):
    """(xs, ys, free mask) of the plane z = ``z_m`` on a ``SLICE_STEP_M`` raster of the bounds."""
    hi = w.bounds_max_m
    xs = np.arange(SLICE_STEP_M / 2, hi[0], SLICE_STEP_M)
    ys = np.arange(SLICE_STEP_M / 2, hi[1], SLICE_STEP_M)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    pts = np.stack([X.ravel(), Y.ravel(), np.full(X.size, z_m)], -1)
    d = sdf_primitives(pts, w.primitives if prims is None else prims).reshape(X.shape)
    return xs, ys, d > FREE_MARGIN_M


def _disconnected_rooms(w: World) -> list[int]:
    """Rooms (indices into ``meta['rooms']``) with free cells, 1 m above their floor, outside the largest
    4-connected free component of their storey's slice (or with no free cell at all)."""
    bad = []
    for k, z0 in enumerate(w.meta["storey_z0_m"]):
        xs, ys, free = _slice(w, z0 + 1.0)
        lab, _ = ndimage.label(free)
        main = 1 + int(np.argmax(np.bincount(lab.ravel())[1:]))
        for i, (s, x0, y0, x1, y1, _) in enumerate(w.meta["rooms"]):
            if s != k:
                continue
            inside = np.ix_((xs > x0 + 0.15) & (xs < x1 - 0.15), (ys > y0 + 0.15) & (ys < y1 - 0.15))
            cells = lab[inside][free[inside]]
            if len(cells) == 0 or (cells != main).any():
                bad.append(i)
    return bad


def _door_point(d: dict, z_above_floor_m: float, normal_offset_m: float = 0.0) -> np.ndarray:
    p = np.zeros(3)
    p[d["axis"]], p[1 - d["axis"]] = d["coord_m"] + normal_offset_m, d["center_m"]
    p[2] = d["z0_m"] + z_above_floor_m
    return p


def _measured_door(w: World, d: dict) -> tuple[float, float]:
    """(width, height) of a doorway by ray casts: along the wall at 1 m, and up from the floor."""
    along = np.zeros(3)
    along[1 - d["axis"]] = 1.0
    width = ray_primitives(_door_point(d, 1.0), np.stack([along, -along]), w.primitives).sum()
    up = ray_primitives(_door_point(d, 0.01), np.array([[0.0, 0.0, 1.0]]), w.primitives)[0] + 0.01
    return float(width), float(up)


def _clear_zone_points(d: dict, cfg: StructuredConfig = CFG) -> np.ndarray:
    """Points filling the clear zone in front of and behind a door, floor to door height."""
    half = 0.5 * d["width_m"] + cfg.door_clear_side_m
    a = np.linspace(d["center_m"] - half, d["center_m"] + half, 9)
    n = np.linspace(d["coord_m"] - cfg.door_clear_m, d["coord_m"] + cfg.door_clear_m, 13)
    z = d["z0_m"] + np.array([0.02, 0.4, 0.75, 1.2, 1.9])
    A, N, Z = np.meshgrid(a, n, z, indexing="ij")
    pts = np.zeros(A.shape + (3,))
    pts[..., 1 - d["axis"]], pts[..., d["axis"]], pts[..., 2] = A, N, Z
    return pts.reshape(-1, 3)


def _check_building(w: World) -> None:
    """Every structural claim about a rooms/rooms2/corridors world, measured from its geometry."""
    assert _disconnected_rooms(w) == []
    for d in w.meta["doors"]:
        width, height = _measured_door(w, d)
        assert CFG.door_width_m[0] - 1e-6 <= width <= CFG.door_width_m[1] + 1e-6
        assert CFG.door_height_m[0] - 0.002 <= height <= CFG.door_height_m[1] + 1e-6
        assert width == pytest.approx(d["width_m"], abs=2e-3)
        clutter = _clutter(w)
        if clutter:  # no furniture in the clear zone on either side of a door
            assert (sdf_primitives(_clear_zone_points(d), clutter) > 0).all()
    assert all(CFG.storey_height_m[0] <= h <= CFG.storey_height_m[1] for h in w.meta["storey_heights_m"])
    _check_ceilings(w)  # ... and those heights are the geometry's
    trees = w.meta["room_count"] - len(w.meta["storey_z0_m"]) - w.meta["corridor_count"]  # spanning trees'
    assert w.meta["door_count"] == len(w.meta["doors"]) >= trees  # edges, less open corridor junctions


def _check_ceilings(w: World) -> None:
    """Storey heights measured by up-rays from each door's clear zone (outside the shaft)."""
    shaft = w.meta.get("shaft")
    for d in w.meta["doors"]:
        for off in (-0.6, 0.6):
            p = _door_point(d, 0.5, off)
            if shaft and shaft[0] - 0.1 < p[0] < shaft[2] + 0.1 and shaft[1] - 0.1 < p[1] < shaft[3] + 0.1:
                continue
            h = ray_primitives(p, np.array([[0.0, 0.0, 1.0]]), w.primitives)[0] + 0.5
            assert h == pytest.approx(w.meta["storey_heights_m"][d["storey"]], abs=1e-6)


# ---------------------------------------------------------------- determinism and primitives


@pytest.mark.parametrize("kind", STRUCTURED_KINDS)
def test_determinism(kind):
    a, b = generate(kind, 8, 5), generate(kind, 8, 5)
    assert a.to_json() == b.to_json() and a.primitives == b.primitives
    assert a.content_hash() != generate(kind, 8, 6).content_hash()


@pytest.mark.parametrize("kind", STRUCTURED_KINDS)
def test_boxes_only_inside_closed_bounds(kind):
    w = generate(kind, 10, 2)
    assert all(isinstance(p, Box) for p in w.primitives)
    lo, hi = np.asarray(w.bounds_min_m), np.asarray(w.bounds_max_m)
    assert (lo == 0).all() and hi[0] >= 10 and hi[1] >= 10
    for p in w.primitives:
        q = np.asarray(p.quat_wxyz)
        assert np.linalg.norm(q) == pytest.approx(1.0) and q[1] == q[2] == 0  # yaw only
    for p in _interior_structure(w):  # every box's corners lie inside the bounds (no overhang)
        corners = np.array(np.meshgrid(*[[-0.5, 0.5]] * 3)).reshape(3, -1).T * p.size_m
        world = corners @ quat_to_mat(p.quat_wxyz).T + p.center_m
        assert (world >= lo - 0.06).all() and (world <= hi + 0.06).all()
    # the closing walls seal the bounds: a point just outside any face is in a wall, none inside is
    walls = w.primitives[-w.meta["n_walls"]:]
    c = 0.5 * (lo + hi)
    for axis in range(3):
        for side in (lo[axis] - 0.1, hi[axis] + 0.1):
            p = c.copy()
            p[axis] = side
            assert sum(sdf_primitives(p[None], [b])[0] < 0 for b in walls) == 1
    inner = np.random.default_rng(0).uniform(lo + 0.01, hi - 0.01, (300, 3))
    assert (sdf_primitives(inner, walls) > 0).all()
    assert default_z(SimpleNamespace(world=w, spec=parse_world_spec(w.name))) == 1.0


@pytest.mark.parametrize("kind", BUILDINGS)
def test_clutter_rests_on_the_floor(kind):
    w = generate(kind, 40, 3)
    z0s, hs = w.meta["storey_z0_m"], w.meta["storey_heights_m"]
    assert 0 < w.meta["n_obstacles"] <= 40 and w.meta["n_obstacles"] == len(_clutter(w))
    for b in _clutter(w):
        bottom, top = b.center_m[2] - b.size_m[2] / 2, b.center_m[2] + b.size_m[2] / 2
        k = int(np.argmin([abs(bottom - z) for z in z0s]))
        assert bottom == pytest.approx(z0s[k], abs=1e-3) and top < z0s[k] + hs[k]
        assert 0.3 <= max(b.size_m[:2]) <= 2.0 and 0.7 <= b.size_m[2] <= 2.2  # furniture sizes


# ---------------------------------------------------------------- floor plans


@pytest.mark.parametrize("kind", BUILDINGS)
@pytest.mark.parametrize("seed", [0, 1])
def test_building_is_connected_with_valid_doors(kind, seed):
    w = generate(kind, 15, seed)
    assert w.meta["room_count"] >= 3 and w.meta["door_count"] >= 2
    _check_building(w)


def test_connectivity_oracle_sees_a_blocked_door():
    """Negative control: filling the only door of a room disconnects it in the slice flood fill."""
    for seed in range(20):
        w = generate("rooms", 0, seed)
        for i, (_, x0, y0, x1, y1, kind) in enumerate(w.meta["rooms"]):
            mine = [d for d in w.meta["doors"] if d["coord_m"] in ((x0, x1) if d["axis"] == 0 else (y0, y1))
                    and ((y0, y1) if d["axis"] == 0 else (x0, x1))[0] < d["center_m"]
                    < ((y0, y1) if d["axis"] == 0 else (x0, x1))[1]]
            if kind == "room" and len(mine) == 1:
                d = mine[0]
                size = [0.0, 0.0, d["height_m"]]
                size[d["axis"]], size[1 - d["axis"]] = 0.3, d["width_m"] + 0.02
                plug = Box(tuple(_door_point(d, d["height_m"] / 2)), tuple(size))
                blocked = World(w.name, w.bounds_min_m, w.bounds_max_m, w.primitives + (plug,), meta=w.meta)
                assert _disconnected_rooms(w) == [] and i in _disconnected_rooms(blocked)
                return
    pytest.fail("no room with a single door in 20 seeds")


def test_building_oracle_sees_bad_doors_heights_and_clutter():
    """Negative controls: ``_check_building`` rejects doors too wide, a storey too high, and a
    cabinet dropped into a door's clear zone."""
    for bad_cfg in (replace(CFG, door_width_m=(1.3, 1.5), room_min_m=3.0, office_m=(3.0, 6.0)),
                    replace(CFG, storey_height_m=(3.2, 3.4))):
        with pytest.raises(AssertionError):
            _check_building(generate("rooms", 5, 0, cfg=bad_cfg))
    w = generate("rooms", 5, 0)
    d = w.meta["doors"][0]
    cabinet = Box(tuple(_door_point(d, 0.5, 0.8)), (0.5, 0.5, 1.0))
    meta = w.meta | {"n_obstacle_boxes": w.meta["n_obstacle_boxes"] + 1}
    _check_building(w)
    with pytest.raises(AssertionError):
        _check_building(World(w.name, w.bounds_min_m, w.bounds_max_m, (cabinet,) + w.primitives, meta=meta))


def test_corridors_have_corridors_and_side_offices():
    counts = [generate("corridors", 0, s).meta for s in range(10)]
    assert all(m["corridor_count"] >= 1 and m["room_count"] >= 5 for m in counts)
    assert sum(m["corridor_count"] >= 2 for m in counts) >= 3  # branches exist
    widths = []
    for s in range(10):
        for _, x0, y0, x1, y1, kind in generate("corridors", 0, s).meta["rooms"]:
            if kind == "corridor":
                widths.append(min(x1 - x0, y1 - y0))
    assert CFG.corridor_m[0] - 1e-9 <= min(widths) and max(widths) <= CFG.corridor_m[1] + 1e-9


def test_two_storeys_joined_by_the_shaft():
    w = generate("rooms2", 10, 4)
    h1, slab_top = w.meta["storey_heights_m"][0], w.meta["storey_z0_m"][1]
    assert slab_top - h1 == pytest.approx(CFG.slab_m)
    x0, y0, x1, y1 = w.meta["shaft"]
    assert CFG.shaft_m[0] <= x1 - x0 <= CFG.shaft_m[1] and CFG.shaft_m[0] <= y1 - y0 <= CFG.shaft_m[1]
    c = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.5])
    up = ray_primitives(c, np.array([[0.0, 0.0, 1.0]]), w.primitives)[0]
    assert up == pytest.approx(w.bounds_max_m[2] - 0.5)  # through the opening up to the roof
    beside = c + [0.0, y1 - c[1] + 0.3, 0.0]
    assert ray_primitives(beside, np.array([[0.0, 0.0, 1.0]]), w.primitives)[0] < h1


# ---------------------------------------------------------------- traps


def test_traps_are_open_cups_of_the_right_size():
    w = generate("traps", 6, 0)
    assert 4 <= w.meta["n_traps"] <= 6 and w.meta["n_obstacles"] == w.meta["n_traps"]
    hall = w.meta["storey_height_m"]
    assert CFG.hall_height_m[0] <= hall <= CFG.hall_height_m[1]
    for t in w.meta["traps"]:
        assert all(CFG.trap_side_m[0] <= t[k] <= CFG.trap_side_m[1] for k in ("width_m", "depth_m"))
        c, yaw, z = np.asarray(t["center_m"]), t["yaw_rad"], min(1.0, t["height_m"] / 2)
        o = np.array([c[0], c[1], z])
        ex, ey = np.array([np.cos(yaw), np.sin(yaw), 0.0]), np.array([-np.sin(yaw), np.cos(yaw), 0.0])
        hits = ray_primitives(o, np.stack([-ey, ex, -ex, ey]), w.primitives)
        inner = np.array([t["depth_m"] / 2 - t["wall_m"], t["width_m"] / 2 - t["wall_m"],
                          t["width_m"] / 2 - t["wall_m"]])
        assert hits[:3] == pytest.approx(inner, abs=1e-3)  # back and side walls close it ...
        assert hits[3] > t["depth_m"] / 2 + CFG.trap_gap_m - 1e-3  # ... the front is open
        up = ray_primitives(o, np.array([[0.0, 0.0, 1.0]]), w.primitives)[0] + z
        assert up == pytest.approx(t["height_m"] - t["wall_m"] if t["cup"] else hall, abs=1e-3)
    _, _, free = _slice(w, 1.0)
    lab, n = ndimage.label(free)
    assert n == 1  # traps never touch each other or the walls: the hall floor is one free region


def test_trap_hall_grows_with_the_count():
    assert generate("traps", 2, 0).bounds_max_m[:2] == (10.0, 10.0)
    big = generate("traps", 12, 0)
    assert big.bounds_max_m[0] == pytest.approx(np.sqrt(12 * CFG.trap_area_m2), abs=1e-3)
    assert big.meta["n_traps"] >= 9


# ---------------------------------------------------------------- start/goal keep-out


@settings(max_examples=15, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(STRUCTURED_KINDS), seed=st.integers(0, 10**6),
       xy=st.lists(st.floats(0.3, 9.7), min_size=4, max_size=4), z=st.lists(st.floats(0.3, 2.4), min_size=2,
                                                                             max_size=2))
def test_keepout_never_puts_structure_on_start_or_goal(kind, seed, xy, z):
    start, goal = np.array([xy[0], xy[1], z[0]]), np.array([xy[2], xy[3], z[1]])
    w = generate(kind, 12, seed, start_m=start, goal_m=goal)
    d = sdf_primitives(np.stack([start, goal]), _interior_structure(w))
    assert (d >= CFG.keepout_m - 1e-6).all()


@pytest.mark.parametrize("kind", STRUCTURED_KINDS)
def test_start_goal_outside_the_building_is_refused(kind):
    with pytest.raises(ValueError, match="outside the structured world's free bounds"):
        generate(kind, 5, 0, start_m=(1.0, 1.0, 1.0), goal_m=(9.0, 9.0, 9.0))  # the paper's fixed pair


# ---------------------------------------------------------------- specs


def test_spec_forms_and_caps():
    assert parse_world_spec("rooms:12:3") == WorldSpec("rooms", "rooms:12:3", 12, 3)
    assert parse_world_spec("corridors:5") == WorldSpec("corridors", "corridors:5:0", 5, 0)
    assert parse_world_spec("traps:6:1") == WorldSpec("traps", "traps:6:1", 6, 1)
    assert parse_world_spec("rooms2:4").kind == "rooms2" and parse_world_spec("traps:0").is_generated
    assert set(STRUCTURED_KINDS) <= set(GENERATED_KINDS)
    assert all(f"{k}:N[:SEED]" in ACCEPTED_FORMS for k in STRUCTURED_KINDS)
    for bad in ("sphere_box:99999999", "sb2001", "planes:2001:1", "rooms:201", "traps:26", "rooms2:100000"):
        with pytest.raises(WorldSpecError, match=r"must be in 0\.\.\d+") as e:
            parse_world_spec(bad)
        assert "\n" not in str(e.value)
    assert parse_world_spec("sphere_box:2000").n_obstacles == MAX_COUNT["sphere_box"]
    for bad in ("rooms:-1", "rooms:x", "room:3", "traps:1:2:3"):
        with pytest.raises(WorldSpecError, match="accepted forms"):
            parse_world_spec(bad)
    with pytest.raises(ValueError, match="must be in 0..25"):
        generate("traps", 10**8, 0)


# ---------------------------------------------------------------- scenes: MuJoCo, ESDF, sampling


@pytest.mark.parametrize("spec", ["rooms:8:0", "rooms2:6:1", "corridors:6:2", "traps:3:3"])
def test_scene_builds_connects_and_samples(spec):
    scene = load_scene(spec, use_cache=False)
    assert scene.model.ngeom == len(scene.world.primitives)
    start, goal, geo = sample_random_episode(scene.esdf, scene.geodesic, episode_rng(0, 0))
    lo, hi = np.asarray(scene.world.bounds_min_m), np.asarray(scene.world.bounds_max_m)
    assert (start > lo).all() and (start < hi).all() and (goal > lo).all() and (goal < hi).all()
    assert np.isfinite(geo.distance(start[None])[0])
    # 3-D connectivity: the whole free volume (both storeys, every room) reaches the goal
    assert reachable_fraction(scene.esdf, geo) >= 0.99


# ---------------------------------------------------------------- property test over seeds


@settings(max_examples=12, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
@given(kind=st.sampled_from(BUILDINGS), seed=st.integers(0, 2**32 - 1), n=st.integers(0, 30))
def test_any_seed_gives_a_valid_connected_building(kind, seed, n):
    w = generate(kind, n, seed)
    assert w.meta["n_obstacles"] <= n
    _check_building(w)
