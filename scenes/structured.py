"""Structured indoor worlds (issue 12 §2): office floor plans, corridor networks and trap halls.

Kinds (``STRUCTURED_KINDS``), each drawn from ``np.random.default_rng(seed)`` only, each made of
``Box`` primitives only (trap walls are yawed, MuJoCo ``[w, x, y, z]`` quaternions):

- ``rooms``: a footprint split into rooms by a recursive BSP (optionally around a corridor strip),
  every room connected by a random spanning tree of doorways plus a few extra; N furniture boxes.
- ``rooms2``: two such storeys joined by a stairwell shaft (an opening in the intermediate slab).
- ``corridors``: a main corridor with rows of side offices and dead-end branch corridors; N clutter.
- ``traps``: an open hall with N U-shaped (three walls) or cup-shaped (three walls and a roof) traps
  of random size and yaw: the classic local minimum of a reactive planner.

Frames and bounds: world frame, metres, z up. The footprint is ``[0, X] x [0, Y]``, storey k's free
space is ``z0_k <= z <= z0_k + H_k``. The bounds are exactly the building's free interior; the floor,
ceiling and exterior walls are the six ``closing_walls`` just outside them, as ``boundary_walls``
closes the sphere-box cube, so the ESDF grid (whose border counts as obstacle) covers the building.

The trap hall is the footprint, grown to a square of ``sqrt(N * trap_area_m2)`` m side (capped at
``hall_max_m``) when N traps need more room. ``meta['n_obstacles']`` counts the furniture items or
traps actually placed: an item or trap that finds no free place is skipped, so it may be below N.

Primitive order: the clutter or trap boxes first (``meta['n_obstacle_boxes']``), then the interior
structure (partitions, lintels, intermediate slab; ``meta['n_structure']``), then the six closing
walls last (``meta['n_walls']``), as in every generated world. ``meta`` also records the storey
heights, room/door counts, every door and room, the shaft and the traps.

Start/goal keep-out: clutter and traps within ``keepout_m`` of a given start/goal are skipped (not
resampled). Walls are never removed; instead every wall line (and ``rooms2``'s intermediate slab) is
drawn clear of the points, so no interior structure comes within ``keepout_m`` of them (the closing
walls, like the sphere-box boundary walls, are not moved). Hence the same seed may give a different
layout with and without a keep-out. A point outside the bounds, or one at slab height for every
possible first storey, cannot be kept free and raises ``ValueError``: the caller's start/goal must lie
in the free interior (the paper's fixed goal (9, 9, 9) m is above every storey: for these worlds the
``fixed`` protocol raises; use the ``random`` one).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.floorplan import (
    CORRIDOR,
    Rect,
    Storey,
    draw,
    draw_coord,
    rect_of,
    round_m,
    storey,
)
from scenes.geometry import closing_walls, sdf_primitive
from scenes.world import Box, World

STRUCTURED_KINDS = ("rooms", "rooms2", "corridors", "traps")


@dataclass(frozen=True)
class StructuredConfig:
    """Layout distributions. Every length in metres; ranges are uniform ``(min, max)``."""

    footprint_m: tuple[float, float] = (10.0, 10.0)  # issue 12: ~10 x 10 m, the paper's 10 m cube
    storey_height_m: tuple[float, float] = (2.5, 3.0)  # issue 12; office clear heights 2.5-3.0 m
    hall_height_m: tuple[float, float] = (3.0, 4.0)    # halls/atria are taller than office storeys
    closing_wall_m: float = 0.2        # = GeneratorConfig.wall_thickness_m (floor, ceiling, facade)
    slab_m: float = 0.25               # intermediate floor slab; RC slabs are 0.2-0.3 m thick
    wall_m: tuple[float, float] = (0.1, 0.2)  # issue 12: partitions 0.1-0.2 m (drywall to masonry)
    room_min_m: float = 2.5            # issue 12: BSP minimum room side (a small single office)
    room_max_m: float = 5.0            # BSP always splits a room with a longer side
    bsp_stop_prob: float = 0.35        # chance a splittable room <= room_max_m stays whole
    corridor_strip_prob: float = 0.5   # chance a ``rooms`` plan has a corridor strip
    corridor_m: tuple[float, float] = (1.2, 2.0)  # issue 12; 1.2 m is the usual minimum escape width
    office_m: tuple[float, float] = (2.5, 5.0)    # office widths along a corridor (max >= 2 * min)
    branch_prob: float = 0.6           # chance a side of the main corridor has a branch corridor
    deep_split_prob: float = 0.5       # chance an office >= 2 room_min_m deep splits front/back
    door_width_m: tuple[float, float] = (0.8, 1.2)    # issue 12; DIN 18101 leaves 0.885-1.135 m
    door_height_m: tuple[float, float] = (2.0, 2.2)   # issue 12; DIN 18101 leaf height 2.01-2.13 m
    door_jamb_m: float = 0.25          # door edge to a wall junction: half a wall plus a frame
    extra_door_prob: float = 0.25      # chance a non-tree adjacency gets a door too (loops)
    door_clear_m: float = 1.2          # clear depth each side of a door: the widest leaf's swing
    door_clear_side_m: float = 0.3     # clear zone beyond each jamb
    furniture_gap_m: float = 0.7       # free aisle around furniture; ~0.7 m office passage widths
    placement_tries: int = 40          # rejection-sampling tries per clutter item or trap
    shaft_m: tuple[float, float] = (1.2, 2.0)     # stair/lift shaft opening sides
    trap_side_m: tuple[float, float] = (1.5, 4.0)  # issue 12: traps of 1.5-4 m
    trap_height_min_m: float = 1.5     # a trap at least as tall as a person; up to the hall height
    trap_cup_prob: float = 0.5         # chance a trap has a roof (cup) instead of being a U
    trap_gap_m: float = 0.8            # free passage between traps and to the hall walls
    trap_area_m2: float = 36.0         # hall area per trap: random packing of 1.5-4 m traps jams early
    hall_max_m: float = 30.0           # hall side cap (a sports hall is 27 x 45 m)
    trap_tries: int = 200              # placement tries per trap (cheap: one 2-D overlap test each)
    keepout_m: float = 0.5             # = GeneratorConfig.keepout_m (the paper's rule)
    slice_z_m: float = 1.0             # default slice height for ``scenes.show`` (inside a storey)
    # (name, width, depth, height, placement): office furniture catalogue sizes; desks EN 527-1.
    furniture: tuple = (
        ("desk", (1.2, 1.8), (0.6, 0.9), (0.72, 0.76), "wall_or_free"),
        ("table", (0.8, 2.0), (0.8, 1.0), (0.72, 0.76), "free"),
        ("shelf", (0.8, 1.2), (0.3, 0.45), (1.8, 2.2), "wall"),
        ("cabinet", (0.4, 1.0), (0.4, 0.6), (0.7, 1.3), "wall"),
        ("chair", (0.45, 0.6), (0.45, 0.6), (0.8, 1.1), "yaw"),
    )


DEFAULT_STRUCTURED = StructuredConfig()


Keepout = list[np.ndarray]
_EPS = 1e-6  # m: float slack of the fit tests, so that uniform() never sees high < low


def _keep(p: Box, keepout: Keepout, margin_m: float) -> bool:
    return all(sdf_primitive(pt[None], p)[0] >= margin_m for pt in keepout)


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (float(np.cos(yaw / 2)), 0.0, 0.0, float(np.sin(yaw / 2)))


# ---------------------------------------------------------------- clutter (furniture)


def _footprint(rng, mode: str, w: float, d: float, inner: Rect, g: float):
    """(footprint AABB, yaw) of an item in room interior ``inner``; None if it cannot fit.

    Against a wall: flush with one side, ``g`` from the others. Free: ``g`` from every side."""
    if mode == "wall" or (mode == "wall_or_free" and rng.random() < 0.5):
        side = int(rng.integers(4))
        axis, o = side // 2, 1 - side // 2
        if inner.side(axis) < d + g + _EPS or inner.side(o) < w + 2 * g + _EPS:
            return None
        n0 = inner.hi(axis) - d if side % 2 else inner.lo(axis)
        u = round_m(draw(rng, inner.lo(o) + g, inner.hi(o) - g - w))
        return rect_of(axis, 0.0, u, round_m(u + w), n0, round_m(n0 + d)), 0.0
    yaw = float(rng.uniform(0, np.pi)) if mode == "yaw" else 0.0
    if mode != "yaw" and rng.random() < 0.5:
        w, d = d, w
    hx = 0.5 * (abs(np.cos(yaw)) * w + abs(np.sin(yaw)) * d)
    hy = 0.5 * (abs(np.sin(yaw)) * w + abs(np.cos(yaw)) * d)
    if inner.side(0) < 2 * (hx + g) + _EPS or inner.side(1) < 2 * (hy + g) + _EPS:
        return None
    cx = draw(rng, inner.x0 + g + hx, inner.x1 - g - hx)
    cy = draw(rng, inner.y0 + g + hy, inner.y1 - g - hy)
    return Rect(cx - hx, cy - hy, cx + hx, cy + hy), yaw


def _item(rng, item, inner: Rect, z0: float, cfg: StructuredConfig):
    """One furniture ``item`` (a ``cfg.furniture`` row) in ``inner``: (Box, footprint) or None."""
    _, w_m, d_m, h_m, mode = item
    w, d, h = (round_m(rng.uniform(*r)) for r in (w_m, d_m, h_m))
    got = _footprint(rng, mode, w, d, inner, cfg.furniture_gap_m)
    if got is None:
        return None
    fp, yaw = got
    center = (round_m(0.5 * (fp.x0 + fp.x1)), round_m(0.5 * (fp.y0 + fp.y1)), round_m(z0 + h / 2))
    if mode == "yaw":
        return Box(center, (w, d, h), _yaw_quat(yaw)), fp
    return Box(center, (round_m(fp.side(0)), round_m(fp.side(1)), h)), fp


def _clutter(rng, n: int, storeys, zones, cfg: StructuredConfig, keep: Keepout) -> list[Box]:
    """``n`` furniture items on the floors, rooms drawn by area, outside every clear zone and
    ``furniture_gap_m`` apart; an item that finds no place in ``placement_tries`` tries, or comes
    within the keep-out, is skipped."""
    slots = [(s, i) for s, st in enumerate(storeys) for i in range(len(st.rooms))]
    area = np.array([storeys[s].interiors[i].area for s, i in slots])
    placed: list[list[Rect]] = [[] for _ in storeys]
    out = []
    for _ in range(n):
        item = cfg.furniture[int(rng.integers(len(cfg.furniture)))]
        for _ in range(cfg.placement_tries):
            s, i = slots[int(rng.choice(len(slots), p=area / area.sum()))]
            got = _item(rng, item, storeys[s].interiors[i], storeys[s].z0_m, cfg)
            if got is not None and not any(got[1].overlaps(z) for z in zones[s]) and not any(
                    got[1].overlaps(q.grown(cfg.furniture_gap_m)) for q in placed[s]):
                if _keep(got[0], keep, cfg.keepout_m):
                    placed[s].append(got[1])
                    out.append(got[0])
                break
    return out


# ---------------------------------------------------------------- traps


def _corners(center, half, yaw: float) -> np.ndarray:
    """Corners (4, 2) of a rectangle with half sides ``half`` (2,) rotated by ``yaw``."""
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.asarray(half)
    return np.asarray(center) + local @ np.array([[c, s], [-s, c]])


def _separated(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex quadrilaterals (4, 2)."""
    for poly in (a, b):
        for k in range(2):
            e = poly[k + 1] - poly[k]
            n = np.array([-e[1], e[0]])
            pa, pb = a @ n, b @ n
            if pa.max() <= pb.min() or pb.max() <= pa.min():
                return True
    return False


def _trap_boxes(center, w: float, d: float, t: float, h: float, yaw: float, cup: bool) -> list[Box]:
    """A U of three walls (open towards local +y), with a roof if ``cup``, yawed about ``center``."""
    pieces = [((0, -d / 2 + t / 2, h / 2), (w, t, h)), ((-w / 2 + t / 2, 0, h / 2), (t, d, h)),
              ((w / 2 - t / 2, 0, h / 2), (t, d, h))] + ([((0, 0, h - t / 2), (w, d, t))] if cup else [])
    c, s = np.cos(yaw), np.sin(yaw)
    return [Box((round_m(center[0] + c * x - s * y), round_m(center[1] + s * x + c * y), round_m(z)),
                tuple(round_m(v) for v in size), _yaw_quat(yaw)) for (x, y, z), size in pieces]


def _trap_shape(rng, h_max: float, cfg: StructuredConfig) -> dict:
    w, d = (round_m(v) for v in rng.uniform(*cfg.trap_side_m, 2))
    t, h = round_m(rng.uniform(*cfg.wall_m)), round_m(rng.uniform(cfg.trap_height_min_m, h_max))
    return {"width_m": w, "depth_m": d, "height_m": h, "wall_m": t,
            "cup": bool(rng.random() < cfg.trap_cup_prob), "yaw_rad": round_m(rng.uniform(0, 2 * np.pi))}


def _traps(rng, n: int, hall: Rect, h_max: float, cfg: StructuredConfig, keep: Keepout):
    """``n`` traps in ``hall``, largest first, ``trap_gap_m`` apart and from the walls; a trap with
    no place after ``trap_tries`` tries, or in the keep-out, is skipped. (boxes, descriptions)."""
    inner, g = hall.grown(-cfg.trap_gap_m), cfg.trap_gap_m
    shapes = sorted((_trap_shape(rng, h_max, cfg) for _ in range(n)),
                    key=lambda t: -t["width_m"] * t["depth_m"])
    feet, boxes, info = [], [], []
    for t in shapes:
        half, yaw = np.array([t["width_m"], t["depth_m"]]) / 2, t["yaw_rad"]
        reach = np.abs(_corners((0.0, 0.0), half, yaw)).max(0)  # half sides of the footprint's AABB
        if (2 * reach > [inner.side(0), inner.side(1)]).any():
            continue
        for _ in range(cfg.trap_tries):
            c = rng.uniform((inner.x0, inner.y0) + reach, (inner.x1, inner.y1) - reach)
            grown = _corners(c, half + g / 2, yaw)
            if all(_separated(grown, f) for f in feet):
                trap = _trap_boxes(c, t["width_m"], t["depth_m"], t["wall_m"], t["height_m"], yaw, t["cup"])
                if all(_keep(b, keep, cfg.keepout_m) for b in trap):
                    feet.append(grown)
                    boxes += trap
                    info.append({"center_m": [round_m(v) for v in c]} | t)
                break
    return boxes, info


# ---------------------------------------------------------------- storeys, shaft, assembly


def _shaft(rng, a: Storey, b: Storey, cfg: StructuredConfig) -> Rect | None:
    """A shaft opening inside one room of each storey (``door_jamb_m`` from its walls), or None."""
    m, lo = cfg.door_jamb_m, cfg.shaft_m[0]
    pairs = [ia.meet(ib).grown(-m) for ia in a.interiors for ib in b.interiors]
    pairs = [p for p in pairs if p.side(0) >= lo and p.side(1) >= lo]
    if not pairs:
        return None
    r = pairs[int(rng.integers(len(pairs)))]
    sx, sy = (float(np.floor(1000 * draw(rng, lo, min(cfg.shaft_m[1], r.side(k)))) / 1000) for k in (0, 1))
    x0, y0 = round_m(draw(rng, r.x0, r.x1 - sx)), round_m(draw(rng, r.y0, r.y1 - sy))
    return Rect(x0, y0, round_m(x0 + sx), round_m(y0 + sy))


def _slab(fp: Rect, hole: Rect, z0: float, t: float) -> list[Box]:
    """A floor slab over ``fp`` at ``z0 .. z0 + t`` with the opening ``hole``: four boxes."""
    parts = [Rect(fp.x0, fp.y0, hole.x0, fp.y1), Rect(hole.x1, fp.y0, fp.x1, fp.y1),
             Rect(hole.x0, fp.y0, hole.x1, hole.y0), Rect(hole.x0, hole.y1, hole.x1, fp.y1)]
    return [Box((0.5 * (r.x0 + r.x1), 0.5 * (r.y0 + r.y1), z0 + t / 2), (r.side(0), r.side(1), t))
            for r in parts if r.area > 0]


def _check_points(pts, lo, hi) -> None:
    """Start/goal must lie in the free bounds ``[lo, hi]`` (3,) m."""
    for p in pts:
        if (np.asarray(p) < lo).any() or (np.asarray(p) > hi).any():
            raise ValueError(f"start/goal {list(p)} m lies outside the structured world's free bounds "
                             f"{list(lo)} .. {list(hi)} m; pass a start/goal inside the building")


def _storey_heights(rng, n: int, pts, cfg: StructuredConfig) -> list[float]:
    """Storey heights; with two storeys the first is drawn so the slab keeps ``keepout_m`` from the
    start/goal (raises ValueError if a point sits at slab height whatever the draw)."""
    if n == 1:
        return [round_m(rng.uniform(*cfg.storey_height_m))]
    t = cfg.slab_m
    h1 = draw_coord(rng, *cfg.storey_height_m, [p[2] - t / 2 for p in pts], cfg.keepout_m + t / 2)
    if h1 is None:
        raise ValueError(f"start/goal {pts} m: a z within {cfg.keepout_m} m of every possible "
                         f"intermediate slab (top of storey 1 in {list(cfg.storey_height_m)} m)")
    return [h1, round_m(rng.uniform(*cfg.storey_height_m))]


def _storeys(rng, kind: str, pts, cfg: StructuredConfig):
    """The storeys of ``rooms``/``rooms2``/``corridors``, the extra structure (slab) and clear zones
    of the shaft, and the shaft opening (None for one storey)."""
    n = 2 if kind == "rooms2" else 1
    hs = _storey_heights(rng, n, pts, cfg)
    z0s = [0.0, round_m(hs[0] + cfg.slab_m)][:n]
    fp = Rect(0.0, 0.0, *cfg.footprint_m)
    _check_points(pts, (0.0, 0.0, 0.0), (fp.x1, fp.y1, z0s[-1] + hs[-1]))
    plan_kind = "rooms" if kind == "rooms2" else kind
    st = [storey(rng, plan_kind, cfg, z0s[0], hs[0], pts)]
    if n == 1:
        return st, [], None
    top = storey(rng, plan_kind, cfg, z0s[1], hs[1], pts)
    hole = _shaft(rng, st[0], top, cfg)
    if hole is None:  # no room of one storey overlaps one of the other enough: repeat the plan
        top = storey(rng, plan_kind, cfg, z0s[1], hs[1], pts, plan=(st[0].rooms, st[0].kinds))
        hole = _shaft(rng, st[0], top, cfg)
    return st + [top], _slab(fp, hole, hs[0], cfg.slab_m), hole


def _door_meta(storeys) -> list[dict]:
    return [{"storey": k, "axis": d.axis, "coord_m": d.coord_m, "center_m": d.center_m,
             "width_m": d.width_m, "height_m": d.height_m, "z0_m": s.z0_m}
            for k, s in enumerate(storeys) for d in s.doors]


def _building(kind: str, n: int, rng, pts, keep: Keepout, cfg: StructuredConfig):
    """(clutter, structure, bounds max (3,), meta) of ``rooms``, ``rooms2`` or ``corridors``."""
    storeys, slab, hole = _storeys(rng, kind, pts, cfg)
    zones = [[d.clear_zone(cfg) for d in s.doors] for s in storeys]
    if hole is not None:
        zones = [z + [hole.grown(cfg.furniture_gap_m)] for z in zones]
    clutter = _clutter(rng, n, storeys, zones, cfg, keep)
    structure = [b for s in storeys for b in s.walls] + slab
    hi = (*cfg.footprint_m, storeys[-1].z0_m + storeys[-1].height_m)
    meta = {"n_obstacles": len(clutter), "storey_height_m": storeys[0].height_m,
            "storey_heights_m": [s.height_m for s in storeys],
            "storey_z0_m": [s.z0_m for s in storeys], "room_count": sum(len(s.rooms) for s in storeys),
            "corridor_count": sum(s.kinds.count(CORRIDOR) for s in storeys),
            "door_count": sum(len(s.doors) for s in storeys), "doors": _door_meta(storeys),
            "rooms": [[k, r.x0, r.y0, r.x1, r.y1, s.kinds[i]] for k, s in enumerate(storeys)
                      for i, r in enumerate(s.rooms)],
            "shaft": None if hole is None else [hole.x0, hole.y0, hole.x1, hole.y1]}
    return clutter, structure, hi, meta


def _trap_hall(n: int, rng, pts, keep: Keepout, cfg: StructuredConfig):
    """(traps, no structure, bounds max, meta) of ``traps``: one open hall of height
    ``hall_height_m``, its square side grown beyond the footprint to give ``trap_area_m2`` per trap."""
    h = round_m(rng.uniform(*cfg.hall_height_m))
    side = min(cfg.hall_max_m, np.sqrt(n * cfg.trap_area_m2))
    fx, fy = (round_m(max(f, side)) for f in cfg.footprint_m)
    _check_points(pts, (0.0, 0.0, 0.0), (fx, fy, h))
    boxes, info = _traps(rng, n, Rect(0.0, 0.0, fx, fy), h, cfg, keep)
    meta = {"storey_height_m": h, "storey_heights_m": [h], "storey_z0_m": [0.0], "room_count": 1,
            "corridor_count": 0, "door_count": 0, "doors": [], "traps": info, "n_traps": len(info),
            "n_obstacles": len(info)}
    return boxes, [], (fx, fy, h), meta


def generate_structured(kind: str, n: int, seed: int, start_m=None, goal_m=None,
                        cfg: StructuredConfig = DEFAULT_STRUCTURED) -> World:
    """The structured world ``kind:n:seed`` (see the module docstring for kinds and keep-out)."""
    if kind not in STRUCTURED_KINDS:
        raise ValueError(f"unknown structured kind {kind!r}; expected one of {STRUCTURED_KINDS}")
    if n < 0:
        raise ValueError(f"clutter/trap count must be >= 0, got {n}")
    rng = np.random.default_rng(seed)
    pts = [tuple(float(v) for v in p) for p in (start_m, goal_m) if p is not None]
    keep = [np.asarray(p) for p in pts]
    build = _trap_hall if kind == "traps" else lambda *a: _building(kind, *a)
    obstacles, structure, hi, meta = build(n, rng, pts, keep, cfg)
    lo, hi = (0.0, 0.0, 0.0), tuple(float(v) for v in hi)
    walls = closing_walls(lo, hi, cfg.closing_wall_m)
    meta = {"kind": kind, "n_requested": n, "seed": seed, "n_obstacle_boxes": len(obstacles),
            "n_structure": len(structure), "n_walls": len(walls), "slice_z_m": cfg.slice_z_m} | meta
    return World(name=f"{kind}:{n}:{seed}", bounds_min_m=lo, bounds_max_m=hi,
                 primitives=tuple(obstacles) + tuple(structure) + walls, meta=meta)
