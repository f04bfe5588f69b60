"""Inspect an episode log: ``python -m sim.inspect LOG.mcap [--plot OUT.png] [--json]``.

Prints the ``sim.logs.reader.LogSummary`` (``--json``: one JSON object on stdout). ``--plot`` draws a
top-down view of the trajectory over the world (obstacle outlines, the scan mesh as a light shadow,
start/goal) coloured by ``/planner/lstm_influence`` when logged, with speed and clearance over time.

Exit status: 0 on success, also for a truncated log that was partly recovered (a warning goes to
stderr); 2 when the file is missing or unreadable (one line on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from scenes.geometry import quat_to_mat
from sim.logs.reader import EpisodeLog, LogReadError, LogSummary, read_episode, summarize

_CORNERS = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])


def _fmt(v: float | None, unit: str, digits: int = 3) -> str:
    return "n/a" if v is None or not np.isfinite(v) else f"{v:.{digits}g} {unit}"


def format_summary(s: LogSummary) -> str:
    """The human-readable summary (several lines)."""
    lines = [f"log        {s.path}{'  (RECOVERED: truncated/corrupt)' if s.recovered else ''}",
             f"outcome    {s.outcome or 'n/a'}",
             f"duration   {_fmt(s.duration_s, 's', 4)}",
             f"path       {_fmt(s.path_length_m, 'm', 4)}",
             f"clearance  min {_fmt(s.min_clearance_m, 'm')}",
             f"query      mean {_fmt(s.query_time_ms_mean, 'ms')}  p95 {_fmt(s.query_time_ms_p95, 'ms')}"
             f"  max {_fmt(s.query_time_ms_max, 'ms')}",
             f"lstm       influence mean {_fmt(s.lstm_influence_mean, '')}"
             f"  max {_fmt(s.lstm_influence_max, '')}",
             f"messages   {s.n_messages}"]
    width = max((len(t) for t in s.topics), default=0)
    lines += [f"  {t:<{width}}  {info.schema:<24} {info.count:>7}" for t, info in s.topics.items()]
    for name, record in s.metadata.items():
        lines.append(f"metadata [{name}]")
        for k, v in record.items():
            lines.append(f"  {k}: {v if len(v) <= 100 else v[:97] + '...'}")
    return "\n".join(lines)


def _box_outline(center: np.ndarray, size: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """Top-down (x, y) convex outline (K, 2) of an oriented box."""
    from scipy.spatial import ConvexHull

    xy = (center + (_CORNERS * size) @ quat_to_mat(quat_wxyz).T)[:, :2]
    hull = ConvexHull(xy)
    return xy[hull.vertices]


def _draw_mesh_shadow(ax, verts: np.ndarray, faces: np.ndarray, max_polys: int = 50_000) -> None:
    """A scan mesh seen from above: filled triangles, or a triangle-density image when large."""
    from matplotlib.collections import PolyCollection

    lo, hi = verts[:, :2].min(axis=0), verts[:, :2].max(axis=0)
    if len(faces) <= max_polys:
        ax.add_collection(PolyCollection(verts[faces][:, :, :2], facecolors="0.75", edgecolors="none",
                                         alpha=0.5, zorder=0))
    else:
        cxy = verts[faces].mean(axis=1)[:, :2]
        h, _, _ = np.histogram2d(cxy[:, 0], cxy[:, 1], bins=400, range=[[lo[0], hi[0]], [lo[1], hi[1]]])
        ax.imshow(np.ma.masked_equal(h.T, 0), origin="lower", extent=(lo[0], hi[0], lo[1], hi[1]),
                  cmap="Greys", alpha=0.45, vmin=0, vmax=max(1.0, np.percentile(h[h > 0], 90)),
                  interpolation="nearest", aspect="auto", zorder=0)
    ax.update_datalim([lo, hi])


def _draw_world(ax, log: EpisodeLog) -> None:
    from matplotlib.patches import Circle, Polygon

    g = log.world
    if g is None:
        return
    for verts, faces in g.meshes:
        _draw_mesh_shadow(ax, verts, faces)
    for center, size, quat, wall in g.boxes:
        style = dict(ls=":", ec="0.7", lw=0.6) if wall else dict(ec="0.25", lw=0.9)
        ax.add_patch(Polygon(_box_outline(center, size, quat), closed=True, fill=False, zorder=1, **style))
    for center, radius, wall in g.spheres:
        ax.add_patch(Circle(center[:2], radius, fill=False, ec="0.7" if wall else "0.25", lw=0.9, zorder=1))


def _draw_trajectory(fig, ax, log: EpisodeLog) -> None:
    from matplotlib.collections import LineCollection

    xy = log.pose_m[:, :2]
    influence = log.scalars.get("/planner/lstm_influence")
    if influence is not None and len(influence[0]) and len(xy) > 1:
        c = np.interp(log.pose_t_s, influence[0], influence[1])
        segs = np.stack([xy[:-1], xy[1:]], axis=1)
        lc = LineCollection(segs, array=0.5 * (c[:-1] + c[1:]), cmap="viridis", lw=2.0, zorder=3)
        ax.add_collection(lc)
        fig.colorbar(lc, ax=ax, label="LSTM influence", shrink=0.8)
    elif len(xy):
        ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:orange", lw=2.0, zorder=3, label="trajectory")
    for p, marker, color, label in ((log.start_m, "o", "tab:green", "start"),
                                    (log.goal_m, "*", "tab:red", "goal")):
        if p is not None:
            ax.plot(p[0], p[1], marker, color=color, ms=11, mec="k", zorder=4, label=label)


def _draw_series(ax, log: EpisodeLog, name: str, label: str) -> None:
    t, v = log.metric(name)
    if len(t):
        ax.plot(t, v, lw=1.2)
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)


def plot(log: EpisodeLog, out: Path, summary: LogSummary) -> None:
    """Write the top-down + time-series figure of ``log`` to ``out`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(13, 7), constrained_layout=True)
    grid = fig.add_gridspec(2, 2, width_ratios=(1.6, 1.0))
    ax = fig.add_subplot(grid[:, 0])
    _draw_world(ax, log)
    _draw_trajectory(fig, ax, log)
    ax.set_aspect("equal")
    ax.autoscale_view()
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{Path(log.path).name}: {summary.outcome or 'n/a'}, "
                 f"path {_fmt(summary.path_length_m, 'm', 4)}")
    ax.legend(loc="upper right", fontsize=8)
    ax_speed = fig.add_subplot(grid[0, 1])
    _draw_series(ax_speed, log, "speed_mps", "speed [m/s]")
    ax_clear = fig.add_subplot(grid[1, 1], sharex=ax_speed)
    _draw_series(ax_clear, log, "clearance_m", "clearance [m]")
    ax_clear.axhline(0.0, color="tab:red", lw=0.8)
    ax_clear.set_xlabel("sim time [s]")
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)
    plt.close(fig)


def run_config(log: EpisodeLog) -> dict:
    """``{"config": tree, "config_hash": h}`` of the run that wrote ``log`` (its MCAP metadata)."""
    run = log.metadata.get("run", {})
    try:
        tree = json.loads(run.get("config", "null"))
    except json.JSONDecodeError:
        tree = None
    return {"config": tree, "config_hash": run.get("config_hash")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.inspect", description=__doc__.splitlines()[0])
    ap.add_argument("log", type=Path, help="episode log (.mcap)")
    ap.add_argument("--plot", type=Path, metavar="OUT.png", help="write a top-down plot")
    ap.add_argument("--json", action="store_true",
                    help="print the summary, the run's whole config tree and its hash as one JSON object")
    args = ap.parse_args(argv)
    try:
        log = read_episode(args.log, geometry=args.plot is not None)
    except LogReadError as e:
        print(f"error: cannot read log: {e}", file=sys.stderr)
        return 2
    summary = summarize(log)
    if summary.warning:
        print(f"warning: {summary.warning}", file=sys.stderr)
    print(json.dumps(summary.to_dict() | run_config(log), sort_keys=True) if args.json
          else format_summary(summary))
    if args.plot is not None:
        plot(log, args.plot, summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
