"""CLI: draw a horizontal slice of a world with its ESDF obstacles and geodesic field to a PNG.

    python -m scenes.show WORLD --out FILE.png [--z HEIGHT] [--goal x,y,z] [--data-dir D]

The slice is the grid plane nearest to ``--z`` (default: the world's ``meta['slice_z_m']`` where it
has one, as the structured indoor worlds do (1.0 m); else mid-height of the bounds for generated
worlds, 1.0 m clipped to the bounds otherwise). Obstacles (ESDF <= 0) are dark grey; the thin layer
the geodesic field also blocks (surface closure and inflation, ``scenes.fields.geodesic_blocked``) is
mid grey; free space is coloured by the geodesic distance to the goal (colourbar, metres); free space
the goal cannot be reached from is hatched red; arrows show the in-plane part of the unit geodesic
direction (short arrows: the path leaves the plane); the goal is a red star. The exact geometry's cut
by the plane (primitives and meshes) is outlined in white, so the voxel field can be checked against it.

Default goal: ``scenes.summary.representative_goal`` (the fixed (9, 9, 9) m for generated worlds if
free, else a cell of the largest free component). Bad input: one line on stderr, exit status 1.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh
from matplotlib.collections import LineCollection
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure  # rendered by Agg: no GUI backend, no global pyplot state

from scenes.fields import GeodesicField, Grid, geodesic_blocked
from scenes.geometry import quat_to_mat
from scenes.scene import Scene, load_scene
from scenes.summary import error_line, representative_goal
from scenes.world import Box, Sphere, World

SCAN_SLICE_Z_M = 1.0


@dataclass(frozen=True)
class ShowConfig:
    arrows_per_axis: int = 28       # quiver subsampling
    dpi: int = 130
    figsize_in: tuple[float, float] = (8.5, 7.5)


DEFAULT_SHOW = ShowConfig()


@dataclass(frozen=True, eq=False)
class Slice:
    """A z-plane of the scene's grid: ``x_m`` (nx,), ``y_m`` (ny,), fields (nx, ny)."""

    z_m: float
    x_m: np.ndarray
    y_m: np.ndarray
    esdf_m: np.ndarray
    blocked: np.ndarray             # nodes the geodesic field treats as obstacle (ESDF <= 0 included)
    geodesic_m: np.ndarray
    direction_xy: np.ndarray        # (nx, ny, 2) in-plane part of the unit direction


def default_z(scene: Scene) -> float:
    """The world's ``meta['slice_z_m']`` if it names one (structured worlds: 1.0 m, inside the first
    storey), else mid-height for generated worlds and ``SCAN_SLICE_Z_M`` clipped to the bounds otherwise."""
    lo, hi = scene.world.bounds_min_m[2], scene.world.bounds_max_m[2]
    if "slice_z_m" in scene.world.meta:
        return float(np.clip(scene.world.meta["slice_z_m"], lo, hi))
    return 0.5 * (lo + hi) if scene.spec.is_generated else float(np.clip(SCAN_SLICE_Z_M, lo, hi))


def slice_index(grid: Grid, z_m: float) -> int:
    """Index of the grid's z-plane nearest to ``z_m``; raises ValueError outside the grid."""
    k = int(round((z_m - grid.origin_m[2]) / grid.voxel_m))
    if not 0 <= k < grid.shape[2]:
        top = grid.origin_m[2] + grid.voxel_m * (grid.shape[2] - 1)
        raise ValueError(f"slice height {z_m} m is outside the grid's z range "
                         f"[{grid.origin_m[2]:.2f}, {top:.2f}] m")
    return k


def take_slice(scene: Scene, geo: GeodesicField, z_m: float) -> Slice:
    """The grid plane nearest to ``z_m``."""
    g = scene.esdf.grid
    k = slice_index(g, z_m)
    x = g.origin_m[0] + g.voxel_m * np.arange(g.shape[0])
    y = g.origin_m[1] + g.voxel_m * np.arange(g.shape[1])
    blocked = geodesic_blocked(scene.esdf, scene.field_cfg)[:, :, k]
    return Slice(float(g.origin_m[2] + g.voxel_m * k), x, y, scene.esdf.distance_m[:, :, k], blocked,
                 geo.distance_m[:, :, k], geo.direction[:, :, k, :2])


def _box_mesh(b: Box) -> trimesh.Trimesh:
    tf = np.eye(4)
    tf[:3, :3], tf[:3, 3] = quat_to_mat(b.quat_wxyz), b.center_m
    return trimesh.creation.box(extents=b.size_m, transform=tf)


def outline_segments(world: World, z_m: float) -> np.ndarray:
    """Segments (S, 2, 2) of the exact geometry cut by the plane z = ``z_m`` (circles as polygons)."""
    segs = []
    for p in world.primitives:
        if isinstance(p, Sphere):
            r2 = p.radius_m**2 - (z_m - p.center_m[2]) ** 2
            if r2 > 0:
                a = np.linspace(0, 2 * np.pi, 49)
                ring = np.asarray(p.center_m[:2]) + np.sqrt(r2) * np.stack([np.cos(a), np.sin(a)], -1)
                segs.append(np.stack([ring[:-1], ring[1:]], 1))
        else:
            segs.append(_plane_cut(_box_mesh(p), z_m))
    segs += [_plane_cut(trimesh.Trimesh(m.vertices_m, m.faces, process=False), z_m) for m in world.meshes]
    segs = [s for s in segs if len(s)]
    return np.concatenate(segs) if segs else np.zeros((0, 2, 2))


def _plane_cut(mesh: trimesh.Trimesh, z_m: float) -> np.ndarray:
    lines = trimesh.intersections.mesh_plane(mesh, plane_normal=[0, 0, 1], plane_origin=[0, 0, z_m])
    return np.asarray(lines).reshape(-1, 2, 3)[:, :, :2]


def _draw_fields(fig: Figure, ax, sl: Slice) -> None:
    v = sl.x_m[1] - sl.x_m[0]
    ext = [sl.x_m[0] - v / 2, sl.x_m[-1] + v / 2, sl.y_m[0] - v / 2, sl.y_m[-1] + v / 2]
    obstacle = sl.esdf_m <= 0
    layer = sl.blocked & ~obstacle
    reach = ~sl.blocked & np.isfinite(sl.geodesic_m)
    unreach = ~sl.blocked & ~reach
    geo = np.ma.masked_where(~reach, sl.geodesic_m)
    im = ax.imshow(geo.T, origin="lower", extent=ext, cmap="viridis", interpolation="nearest")
    for mask, colour in ((obstacle, "#3a3a3a"), (layer, "#8c8c8c")):
        ax.imshow(np.ma.masked_where(~mask, mask).T, origin="lower", extent=ext,
                  cmap=ListedColormap([colour]), interpolation="nearest")
    if unreach.any():
        ax.imshow(np.ma.masked_where(~unreach, unreach).T, origin="lower", extent=ext,
                  cmap=ListedColormap(["#f4c7c3"]), interpolation="nearest")
        ax.contourf(sl.x_m, sl.y_m, unreach.T.astype(float), levels=[0.5, 1.5], colors="none",
                    hatches=["///"])
    fig.colorbar(im, ax=ax, label="geodesic distance to goal [m]", shrink=0.85)


def _draw_arrows(ax, sl: Slice, cfg: ShowConfig) -> None:
    step = max(1, len(sl.x_m) // cfg.arrows_per_axis)
    s = (slice(step // 2, None, step), slice(step // 2, None, step))
    ok = np.isfinite(sl.geodesic_m[s]) & ~sl.blocked[s]
    xx, yy = np.meshgrid(sl.x_m[s[0]], sl.y_m[s[1]], indexing="ij")
    d = sl.direction_xy[s]
    ax.quiver(xx[ok], yy[ok], d[..., 0][ok], d[..., 1][ok], color="white", angles="xy",
              scale_units="xy", scale=1.4 / (step * (sl.x_m[1] - sl.x_m[0])), width=0.0025, alpha=0.9)


def draw(scene: Scene, geo: GeodesicField, z_m: float, out: Path, cfg: ShowConfig = DEFAULT_SHOW) -> Path:
    """Render the slice at ``z_m`` of ``scene`` with geodesic field ``geo`` to the PNG ``out``."""
    sl = take_slice(scene, geo, z_m)
    fig = Figure(figsize=cfg.figsize_in)
    ax = fig.subplots()
    _draw_fields(fig, ax, sl)
    ax.add_collection(LineCollection(outline_segments(scene.world, sl.z_m), colors="white", linewidths=0.6))
    _draw_arrows(ax, sl, cfg)
    gx, gy, gz = geo.goal_m
    ax.plot(gx, gy, marker="*", ms=18, color="red", mec="black", ls="none",
            label=f"goal ({gx:.1f}, {gy:.1f}, {gz:.1f}) m")
    ax.legend(loc="upper right", fontsize=8, framealpha=0.8)
    ax.set(xlim=(sl.x_m[0], sl.x_m[-1]), ylim=(sl.y_m[0], sl.y_m[-1]), xlabel="x [m]", ylabel="y [m]",
           aspect="equal", title=f"{scene.spec.name}   slice z = {sl.z_m:.2f} m\n"
           "dark grey: ESDF <= 0   grey: blocked surface layer   hatched: unreachable\n"
           "colour: geodesic distance   arrows: geodesic direction   white: exact geometry")
    ax.title.set_fontsize(9)
    fig.tight_layout()
    fig.savefig(out, dpi=cfg.dpi)
    return out


def parse_goal(text: str) -> np.ndarray:
    """``"x,y,z"`` -> (3,) m; raises ValueError otherwise."""
    try:
        goal = np.array([float(t) for t in text.split(",")])
    except ValueError as e:
        raise ValueError(f"--goal must be x,y,z in metres, got {text!r}") from e
    if goal.shape != (3,) or not np.isfinite(goal).all():
        raise ValueError(f"--goal must be three finite numbers x,y,z in metres, got {text!r}")
    return goal


def checked_goal(scene: Scene, goal_m: np.ndarray) -> np.ndarray:
    """``goal_m`` if it lies in free space inside the bounds; raises ValueError otherwise."""
    lo, hi = np.asarray(scene.world.bounds_min_m), np.asarray(scene.world.bounds_max_m)
    if ((goal_m < lo) | (goal_m > hi)).any():
        raise ValueError(f"goal {goal_m.tolist()} is outside the world bounds {lo.tolist()} .. {hi.tolist()}")
    d = scene.esdf(goal_m[None])[0]
    if d <= 0:
        raise ValueError(f"goal {goal_m.tolist()} is inside an obstacle (ESDF {d:.2f} m)")
    return goal_m


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m scenes.show", description=__doc__.splitlines()[0])
    p.add_argument("world", help="world spec, e.g. sb120, planes:50:0, rooms:12:0, bf, PATH.ply, PATH.xml")
    p.add_argument("--out", required=True, type=Path, help="PNG file to write")
    p.add_argument("--z", type=float, default=None, help="slice height in metres")
    p.add_argument("--goal", default=None, help="goal x,y,z in metres")
    p.add_argument("--data-dir", default=None, help="raw scan data directory (default $SCAN_DATA_DIR)")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.out.suffix.lower() != ".png":
            raise ValueError(f"--out must be a .png file, got {args.out}")
        scene = load_scene(args.world, data_dir=args.data_dir, progress=True)
        goal = representative_goal(scene) if args.goal is None else checked_goal(scene, parse_goal(args.goal))
        z = default_z(scene) if args.z is None else args.z
        slice_index(scene.esdf.grid, z)  # fail before the geodesic field is computed
        out = draw(scene, scene.geodesic(goal), z, args.out)
    except (ValueError, FileNotFoundError) as e:  # WorldSpecError and ScanDataError included
        print(error_line(e), file=sys.stderr)
        return 1
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
