"""Trace of one development-split episode: where the planner went and what its modes said.

    python results/transfer/dev/mode_trace.py WORLD EPISODE [PLANNER] [--every K] [--png FILE]

Flies episode EPISODE of WORLD (random protocol, seed 0, 2000 steps, as results/transfer/run.sh)
with PLANNER (default ffn_mix_trail, a mode-selection planner) and prints a markdown table every K
steps: position, the privileged geodesic direction's angle to the chosen mode and to each mode
(mass @ angle, heaviest first), and the trail's crumb count. The geodesic field is read for the
table only; the planner never sees it. A line before the table counts the chosen direction's jumps
and the stalled 3 s spans. ``--png`` also draws the path over the world's outline at
the flight's median height, beside the expert's path. Tenth session: ``corridors:6:500 5`` (a
doorway the network sends back down the corridor; then a sway between two modes).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT))

from scenes.show import outline_segments  # noqa: E402
from sim.config import RunConfig, resolve_config  # noqa: E402
from sim.eval.flight import build_planner, episode_of, fly  # noqa: E402


def config(world: str, episode: int, planner: str) -> RunConfig:
    return resolve_config([("world.spec", world), ("planner.name", planner), ("world.protocol", "random"),
                           ("world.seed", "0"), ("loop.max_steps", "2000")], RunConfig(episode=episode))


def recorded_flight(cfg: RunConfig):
    """(episode, result, records): each record (position (3,), modes (m, 3), masses (m,), chosen (3,),
    crumbs) of one decode call of the planner's mode decoder (wrapped on this instance only)."""
    planner = build_planner(cfg.planner)
    decoder, records = planner.direction_source._modes, []
    inner = decoder.decode

    def decode(probs, position_m=None):
        c = inner(probs, position_m)
        records.append((np.array(position_m), c.mode_dirs, c.mode_mass, c.direction, len(decoder._crumbs)))
        return c

    decoder.decode = decode
    episode = episode_of(cfg)
    return episode, fly(cfg, episode, planner=planner), records


def _deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.degrees(np.arccos(np.clip(a @ b, -1.0, 1.0)))


def table(episode, records, every: int) -> str:
    pos = np.array([r[0] for r in records])
    geo = episode.geodesic.direction_at(pos)
    lines = ["| step | position (m) | chosen vs geodesic (deg) | modes: mass @ deg from geodesic | crumbs |",
             "|---|---|---|---|---|"]
    for k in range(0, len(pos), every):
        _, dirs, mass, chosen, crumbs = records[k]
        modes = sorted(zip(mass, _deg(dirs, geo[k]), strict=True), reverse=True)[:3]
        lines.append(f"| {k} | {np.round(pos[k], 2).tolist()} | {_deg(chosen, geo[k]):.0f} | "
                     + ", ".join(f"{m:.2f} @ {a:.0f}" for m, a in modes) + f" | {crumbs} |")
    return "\n".join(lines)


def chatter(records, window: int = 75) -> str:
    """One line: how often the chosen direction jumps (> 20° between consecutive steps), how many
    steps apart, and the share of ``window``-step spans (3 s) in which the vehicle moved < 0.5 m."""
    pos = np.array([r[0] for r in records])
    chosen = np.array([r[3] for r in records])
    jumps = np.flatnonzero((chosen[1:] * chosen[:-1]).sum(1) < np.cos(np.radians(20.0)))
    gap = f"{np.median(np.diff(jumps)):.0f}" if len(jumps) > 1 else "-"
    stalled = np.linalg.norm(pos[window:] - pos[:-window], axis=1) < 0.5 if len(pos) > window else np.zeros(1)
    return (f"chosen direction jumps > 20°: {len(jumps)} (median {gap} steps apart); "
            f"{window}-step spans with < 0.5 m of progress: {100 * stalled.mean():.0f} %")


def draw(cfg: RunConfig, episode, result, out: Path) -> None:
    expert = fly(config(cfg.world.spec, cfg.episode, "expert"), episode)
    fig = Figure(figsize=(10, 5))
    for i, (name, res) in enumerate(((cfg.planner.name, result), ("expert", expert))):
        ax, p = fig.add_subplot(1, 2, i + 1), res.positions_m
        segs = outline_segments(episode.scene.world, float(np.median(p[:, 2])))
        ax.add_collection(LineCollection(segs, colors="k", linewidths=0.8))
        pts = np.concatenate([segs.reshape(-1, segs.shape[-1])[:, :2], p[:, :2]]) if len(segs) else p[:, :2]
        ax.scatter(p[:, 0], p[:, 1], c=np.arange(len(p)), s=2, cmap="viridis")
        ax.plot(*episode.start_m[:2], "go")
        ax.plot(*episode.goal_m[:2], "r*", ms=12)
        ax.set(title=f"{name}: {res.outcome.value}, {res.path_length_m:.0f} m", aspect="equal",
               xlim=(pts[:, 0].min(), pts[:, 0].max()), ylim=(pts[:, 1].min(), pts[:, 1].max()),
               xlabel="x (m)", ylabel="y (m)")
    fig.savefig(out, dpi=70)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("world")
    ap.add_argument("episode", type=int)
    ap.add_argument("planner", nargs="?", default="ffn_mix_trail")
    ap.add_argument("--every", type=int, default=40)
    ap.add_argument("--png", type=Path, default=None)
    a = ap.parse_args()
    cfg = config(a.world, a.episode, a.planner)
    episode, result, records = recorded_flight(cfg)
    print(f"{a.planner} on {a.world} episode {a.episode}: {result.outcome.value}, {result.steps} steps, "
          f"{result.path_length_m:.1f} m\n")
    print(chatter(records) + "\n")
    print(table(episode, records, a.every))
    if a.png:
        draw(cfg, episode, result, a.png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
