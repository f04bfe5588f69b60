"""Floor plans of structured worlds: room partitions, doorways and the wall boxes they make.

Used by ``scenes.structured`` (which holds the ``StructuredConfig`` every function here takes). The
footprint plane is the world's x-y plane, metres. A plan is a partition of the footprint into
axis-aligned rooms; its interior wall lines are the shared room edges, each drawn with one thickness
and cut by doorways (full-width openings with a lintel above). Every wall line is drawn clear of the
given keep-out points, so no wall sits on a caller's start or goal.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from scenes.world import Box

if TYPE_CHECKING:
    from scenes.structured import StructuredConfig

CORRIDOR, ROOM = "corridor", "room"


@dataclass(frozen=True)
class Rect:
    """An axis-aligned rectangle ``[x0, x1] x [y0, y1]`` (m) in the footprint plane."""

    x0: float
    y0: float
    x1: float
    y1: float

    def lo(self, a: int) -> float:
        return (self.x0, self.y0)[a]

    def hi(self, a: int) -> float:
        return (self.x1, self.y1)[a]

    def side(self, a: int) -> float:
        return self.hi(a) - self.lo(a)

    @property
    def area(self) -> float:
        return self.side(0) * self.side(1)

    def cut(self, a: int, c: float) -> tuple[Rect, Rect]:
        if a == 0:
            return Rect(self.x0, self.y0, c, self.y1), Rect(c, self.y0, self.x1, self.y1)
        return Rect(self.x0, self.y0, self.x1, c), Rect(self.x0, c, self.x1, self.y1)

    def grown(self, m: float) -> Rect:
        return Rect(self.x0 - m, self.y0 - m, self.x1 + m, self.y1 + m)

    def contains(self, o: Rect) -> bool:
        return self.x0 <= o.x0 and self.y0 <= o.y0 and o.x1 <= self.x1 and o.y1 <= self.y1

    def meet(self, o: Rect) -> Rect:
        return Rect(max(self.x0, o.x0), max(self.y0, o.y0), min(self.x1, o.x1), min(self.y1, o.y1))

    def overlaps(self, o: Rect) -> bool:
        return self.x0 < o.x1 and o.x0 < self.x1 and self.y0 < o.y1 and o.y0 < self.y1

    def swapped(self) -> Rect:
        return Rect(self.y0, self.x0, self.y1, self.x1)


def rect_of(axis: int, coord: float, a: float, b: float, lo: float, hi: float) -> Rect:
    """The rectangle ``coord`` in [lo, hi] along ``axis`` by [a, b] along the other axis."""
    return Rect(lo, a, hi, b) if axis == 0 else Rect(a, lo, b, hi)


@dataclass(frozen=True)
class Door:
    """A doorway in the wall line ``{p[axis] == coord_m}``, centred at ``center_m`` along the wall."""

    axis: int
    coord_m: float
    center_m: float
    width_m: float
    height_m: float

    def clear_zone(self, cfg: StructuredConfig) -> Rect:
        half = 0.5 * self.width_m + cfg.door_clear_side_m
        return rect_of(self.axis, 0.0, self.center_m - half, self.center_m + half,
                       self.coord_m - cfg.door_clear_m, self.coord_m + cfg.door_clear_m)


@dataclass(frozen=True)
class Storey:
    """One storey: rooms (a partition of the footprint), their kinds, doors, interiors and walls."""

    z0_m: float
    height_m: float
    rooms: tuple[Rect, ...]
    kinds: tuple[str, ...]
    doors: tuple[Door, ...]
    interiors: tuple[Rect, ...]   # rooms less the half thickness of their bounding partitions
    walls: tuple[Box, ...]


def round_m(x) -> float:
    """A length rounded to the millimetre (keeps layouts readable and exactly repeatable)."""
    return round(float(x), 3)


def draw(rng, lo: float, hi: float) -> float:
    """Uniform draw from ``[lo, hi]`` that tolerates ``hi`` a float's slack below ``lo`` (gives ``lo``)."""
    return lo + max(hi - lo, 0.0) * rng.random()


# ---------------------------------------------------------------- plans (room partitions)


def draw_coord(rng, lo: float, hi: float, forbidden, clear_m: float) -> float | None:
    """Uniform draw from ``[lo, hi]`` less ``clear_m`` around each forbidden coordinate; None if empty."""
    ivs = [(lo, hi)]
    for f in forbidden:
        ivs = [iv for a, b in ivs for iv in ((a, min(b, f - clear_m)), (max(a, f + clear_m), b))]
    ivs = [(a, b) for a, b in ivs if b >= a]
    if not ivs:
        return None
    lengths = np.array([b - a for a, b in ivs])
    u = rng.random() * lengths.sum()  # all intervals degenerate: the first one's point
    k = min(int(np.searchsorted(np.cumsum(lengths), u)), len(ivs) - 1)
    return round_m(ivs[k][0] + (u - lengths[:k].sum()))


def _forbidden(pts, r: Rect, axis: int, clear_m: float, offset_m: float = 0.0) -> list[float]:
    """Coordinates along ``axis`` a wall line across ``r`` must avoid (points over ``r``), shifted by
    ``-offset_m`` (for the far wall of a band of width ``offset_m``)."""
    b = 1 - axis
    return [p[axis] - offset_m for p in pts if r.lo(b) - clear_m < p[b] < r.hi(b) + clear_m]


def _band(rng, r: Rect, axis: int, width: float, min_side: float, pts, clear: float):
    """Cut ``r`` along ``axis`` into (before, band of ``width``, after), both sides >= ``min_side``."""
    forb = _forbidden(pts, r, axis, clear) + _forbidden(pts, r, axis, clear, width)
    c = draw_coord(rng, r.lo(axis) + min_side, r.hi(axis) - min_side - width, forb, clear)
    if c is None:
        return None
    before, rest = r.cut(axis, c)
    band, after = rest.cut(axis, round_m(c + width))
    return before, band, after


def _bsp(rng, r: Rect, cfg: StructuredConfig, pts, clear: float) -> list[Rect]:
    """Recursive binary space partition of ``r`` into rooms of side >= ``cfg.room_min_m``."""
    sides = np.array([r.side(0), r.side(1)])
    ok = sides >= 2 * cfg.room_min_m
    if not ok.any() or (sides.max() <= cfg.room_max_m and rng.random() < cfg.bsp_stop_prob):
        return [r]
    first = int(rng.choice(2, p=ok * sides / (ok * sides).sum()))
    for axis in (first, 1 - first):
        if ok[axis]:
            c = draw_coord(rng, r.lo(axis) + cfg.room_min_m, r.hi(axis) - cfg.room_min_m,
                            _forbidden(pts, r, axis, clear), clear)
            if c is not None:
                a, b = r.cut(axis, c)
                return _bsp(rng, a, cfg, pts, clear) + _bsp(rng, b, cfg, pts, clear)
    return [r]


def _plan_rooms(rng, cfg: StructuredConfig, fp: Rect, pts, clear: float):
    """Rooms of an office floor: BSP, around a corridor strip with ``corridor_strip_prob``."""
    if rng.random() < cfg.corridor_strip_prob:
        axis = int(rng.integers(2))
        cut = _band(rng, fp, axis, round_m(rng.uniform(*cfg.corridor_m)), cfg.room_min_m, pts, clear)
        if cut is not None:
            before, band, after = cut
            rooms = _bsp(rng, before, cfg, pts, clear) + _bsp(rng, after, cfg, pts, clear)
            return [band] + rooms, [CORRIDOR] + [ROOM] * len(rooms)
    rooms = _bsp(rng, fp, cfg, pts, clear)
    return rooms, [ROOM] * len(rooms)


def _row(rng, r: Rect, axis: int, cfg: StructuredConfig, pts, clear: float) -> list[Rect]:
    """Cut ``r`` along ``axis`` into offices of width ``cfg.office_m`` (the last may be wider if the
    keep-out points forbid every cut)."""
    out, lo, hi = [], cfg.office_m[0], cfg.office_m[1]
    while r.side(axis) > hi:
        top = min(r.lo(axis) + hi, r.hi(axis) - lo)
        c = draw_coord(rng, r.lo(axis) + lo, top, _forbidden(pts, r, axis, clear), clear)
        if c is None:
            break
        piece, r = r.cut(axis, c)
        out.append(piece)
    return out + [r]


def _offices(rng, strip: Rect, axis: int, cfg, pts, clear) -> list[Rect]:
    """Offices along ``axis`` in ``strip``; deep ones split into front and back offices."""
    out = []
    for o in _row(rng, strip, axis, cfg, pts, clear):
        b = 1 - axis
        if o.side(b) >= 2 * cfg.room_min_m and rng.random() < cfg.deep_split_prob:
            c = draw_coord(rng, o.lo(b) + cfg.room_min_m, o.hi(b) - cfg.room_min_m,
                            _forbidden(pts, o, b, clear), clear)
            out += list(o.cut(b, c)) if c is not None else [o]
        else:
            out.append(o)
    return out


def _plan_corridors(rng, cfg: StructuredConfig, fp: Rect, pts, clear: float):
    """A main corridor along x with office rows each side; each side, with ``branch_prob``, gets a
    dead-end branch corridor across it to the facade."""
    cut = _band(rng, fp, 1, round_m(rng.uniform(*cfg.corridor_m)), cfg.room_min_m, pts, clear)
    if cut is None:
        return None
    below, main, above = cut
    rooms, kinds = [main], [CORRIDOR]
    for strip in (below, above):
        parts = [strip]
        if rng.random() < cfg.branch_prob:
            br = _band(rng, strip, 0, round_m(rng.uniform(*cfg.corridor_m)), cfg.office_m[0], pts, clear)
            if br is not None:
                rooms.append(br[1])
                kinds.append(CORRIDOR)
                parts = [br[0], br[2]]
        for part in parts:
            offices = _offices(rng, part, 0, cfg, pts, clear)
            rooms += offices
            kinds += [ROOM] * len(offices)
    return rooms, kinds


def _plan(kind: str, rng, cfg: StructuredConfig, pts, clear: float):
    """(rooms, kinds) of one storey; ``corridors`` plans run along x or, transposed, along y."""
    fp = Rect(0.0, 0.0, *cfg.footprint_m)
    if kind != "corridors":
        return _plan_rooms(rng, cfg, fp, pts, clear)
    flip = bool(rng.random() < 0.5)
    for f in (flip, not flip):
        sw = [(p[1], p[0], p[2]) for p in pts] if f else pts
        plan = _plan_corridors(rng, cfg, fp.swapped() if f else fp, sw, clear)
        if plan is not None:
            return ([r.swapped() for r in plan[0]] if f else plan[0]), plan[1]
    raise ValueError("the start/goal keep-out leaves no place for the main corridor")


# ---------------------------------------------------------------- walls and doors


def _adjacency(rooms) -> list[tuple[int, int, int, float, float, float]]:
    """(i, j, axis, coord, lo, hi): rooms i and j share the wall line ``p[axis] == coord`` on [lo, hi]."""
    out = []
    for i, a in enumerate(rooms):
        for j in range(i + 1, len(rooms)):
            b = rooms[j]
            for axis in (0, 1):
                o = 1 - axis
                lo, hi = max(a.lo(o), b.lo(o)), min(a.hi(o), b.hi(o))
                for c in {a.hi(axis)} & {b.lo(axis)} | {a.lo(axis)} & {b.hi(axis)}:
                    if hi - lo > 1e-6:
                        out.append((i, j, axis, c, lo, hi))
    return out


def _door(rng, axis: int, coord: float, lo: float, hi: float, cfg: StructuredConfig) -> Door | None:
    """A door on the shared wall [lo, hi], kept ``door_jamb_m`` from its ends; None if too short."""
    room = hi - lo - 2 * cfg.door_jamb_m
    if room < cfg.door_width_m[0]:
        return None
    width = float(np.floor(1000 * min(rng.uniform(*cfg.door_width_m), room)) / 1000)  # never > room
    c = round_m(draw(rng, lo + cfg.door_jamb_m + width / 2, hi - cfg.door_jamb_m - width / 2))
    return Door(axis, coord, c, width, round_m(rng.uniform(*cfg.door_height_m)))


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _open(adj, kinds) -> list:
    """Adjacencies of two corridors: open junctions, with neither wall nor door."""
    return [e for e in adj if kinds[e[0]] == kinds[e[1]] == CORRIDOR]


def _doors(rng, rooms, kinds, adj, cfg: StructuredConfig) -> tuple[Door, ...]:
    """A random spanning tree of doors (corridor doors first, Kruskal), plus ``extra_door_prob`` loops;
    corridors joined by an open junction need no door."""
    weight = rng.random(len(adj)) + [0.0 if CORRIDOR in (kinds[e[0]], kinds[e[1]]) else 1.0 for e in adj]
    parent, doors = list(range(len(rooms))), []
    for i, j, *_ in _open(adj, kinds):
        parent[_find(parent, i)] = _find(parent, j)
    for k in np.argsort(weight, kind="stable"):
        i, j, axis, coord, lo, hi = adj[k]
        tree = _find(parent, i) != _find(parent, j)
        if kinds[i] == kinds[j] == CORRIDOR:
            continue
        if (tree or rng.random() < cfg.extra_door_prob) and (d := _door(rng, axis, coord, lo, hi, cfg)):
            doors.append(d)
            parent[_find(parent, i)] = _find(parent, j)
    if len({_find(parent, i) for i in range(len(rooms))}) != 1:
        raise RuntimeError("floor plan is not connected")  # cannot happen with room_min_m >= 2 jambs + door
    return tuple(doors)


def _minus(spans, lo: float, hi: float) -> list[tuple[float, float]]:
    """Intervals ``spans`` less the open interval (lo, hi)."""
    out = [iv for a, b in spans for iv in ((a, min(b, lo)), (max(a, hi), b))]
    return [(a, b) for a, b in out if b > a + 1e-9]


def _wall_lines(rooms, fp: Rect, open_=()) -> dict[tuple[int, float], list[tuple[float, float]]]:
    """Interior wall lines ``(axis, coord) -> merged [lo, hi] intervals`` of the room partition, less
    the open junctions ``open_`` (adjacencies)."""
    raw: dict[tuple[int, float], list[tuple[float, float]]] = {}
    for r in rooms:
        for axis in (0, 1):
            for c in (r.lo(axis), r.hi(axis)):
                if fp.lo(axis) < c < fp.hi(axis):
                    raw.setdefault((axis, c), []).append((r.lo(1 - axis), r.hi(1 - axis)))
    lines = {}
    for key in sorted(raw):
        merged = []
        for a, b in sorted(raw[key]):
            if merged and a <= merged[-1][1] + 1e-9:
                merged[-1] = (merged[-1][0], max(merged[-1][1], b))
            else:
                merged.append((a, b))
        lines[key] = merged
    for _, _, axis, coord, lo, hi in open_:
        lines[(axis, coord)] = _minus(lines[(axis, coord)], lo, hi)
    return {k: v for k, v in lines.items() if v}


def _line_boxes(key, spans, t: float, doors, z0: float, h: float, ext: float) -> list[Box]:
    """Wall pieces of one line between its doorways (ends grown by ``ext`` to close the junctions),
    and a lintel above each doorway."""
    axis, coord = key
    mine = sorted((d for d in doors if (d.axis, d.coord_m) == key), key=lambda d: d.center_m)

    def box(a: float, b: float, za: float, zb: float) -> Box:
        center, size = [0.0, 0.0, 0.5 * (za + zb)], [0.0, 0.0, zb - za]
        center[axis], center[1 - axis] = coord, 0.5 * (a + b)
        size[axis], size[1 - axis] = t, b - a
        return Box(tuple(center), tuple(size))

    out = []
    for lo, hi in spans:
        edges = [lo - ext]
        for d in (d for d in mine if lo < d.center_m < hi):
            edges += [d.center_m - d.width_m / 2, d.center_m + d.width_m / 2]
            out.append(box(edges[-2], edges[-1], z0 + d.height_m, z0 + h))
        edges.append(hi + ext)
        out += [box(a, b, z0, z0 + h) for a, b in zip(edges[::2], edges[1::2], strict=True)]
    return out


def _interior(r: Rect, thick: dict, fp: Rect) -> Rect:
    """``r`` less half the thickness of each partition bounding it (exterior sides stay)."""
    def half(axis, c):
        return 0.5 * thick.get((axis, c), 0.0) if fp.lo(axis) < c < fp.hi(axis) else 0.0
    return Rect(r.x0 + half(0, r.x0), r.y0 + half(1, r.y0), r.x1 - half(0, r.x1), r.y1 - half(1, r.y1))


def storey(rng, kind: str, cfg: StructuredConfig, z0: float, h: float, pts, plan=None) -> Storey:
    """One storey of ``kind`` at floor height ``z0``: plan, partitions, doors, walls."""
    clear = cfg.keepout_m + 0.5 * cfg.wall_m[1]
    mine = [p for p in pts if z0 - clear < p[2] < z0 + h + clear]
    rooms, kinds = plan if plan is not None else _plan(kind, rng, cfg, mine, clear)
    fp = Rect(0.0, 0.0, *cfg.footprint_m)
    adj = _adjacency(rooms)
    lines = _wall_lines(rooms, fp, _open(adj, kinds))
    thick = {k: round_m(rng.uniform(*cfg.wall_m)) for k in lines}
    doors = _doors(rng, rooms, kinds, adj, cfg)
    walls = [b for k, spans in lines.items()
             for b in _line_boxes(k, spans, thick[k], doors, z0, h, 0.5 * cfg.wall_m[0])]
    return Storey(z0, h, tuple(rooms), tuple(kinds), doors,
                  tuple(_interior(r, thick, fp) for r in rooms), tuple(walls))
