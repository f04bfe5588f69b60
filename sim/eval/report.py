"""``python -m sim.report``: tables and figures from evaluation CSVs, beside the paper's numbers.

- ``table CSV... --out F.md``: success rate (95% Wilson interval), outcomes, mean path length and
  time of successful runs and query time per CSV, with the paper's success rate where it reports one.
- ``density CSV... --out F.png``: success rate against obstacle count (fixed protocol), one line
  per planner, with 95% intervals; a markdown table is written next to the figure, each point paired
  with the ``--ref`` planner's episodes at the same count.
- ``noise CSV... --out F.png``: the same against the ray noise σ (one world), each point paired
  with the planner's lowest-noise run on the same episodes: does noise cost the planner episodes?
- ``paired CSV... --ref baseline --out F.md``: every planner against the reference planner on the
  same episodes (same world, protocol and seed): the episodes only one of them solved, and the exact
  two-sided McNemar p-value of the difference. Paired episodes separate planners that overlapping
  per-planner intervals cannot.
- ``compare CSV... --out F.md``: the planners side by side as in the paper's comparison with the
  map-based planners (``rrt_star``, ``chomp``): success, length and time of successful runs, mean
  query per step, the slowest query (a map-based planner's planning step) and the memory each
  planner holds (its weights or its map, ``RmpPlanner.memory_bytes`` after a reset in the world).
- ``table2 CSV... --out F.md``: the paper's Table II as the paper computes it (``sim.eval.table2``):
  success over all runs; length, time to the full answer and query time over the episodes every
  planner of the world solved; memory; the paper's value beside each.
- ``agree REF.csv CSV... --out F.md``: the same episodes flown another way (a batch backend, a
  precision, a device) against ``REF.csv``'s episode by episode: same outcome, same step count, the
  largest path-length difference, and the episodes whose outcome differs.
- ``direction CSV... --axis y --out F.md``: success split by the direction of travel, the sign of
  (goal - start) along one world axis. In a small scan the random protocol's pairs (>= 3 m apart, no
  line of sight) fall at the two ends of the room, so its episodes are mostly one route flown both
  ways, and a trap on one way shows as one half failing.

Paper numbers (Meijer et al., Table I / text) are quoted for comparison only; nothing is fitted to
them.
"""

from __future__ import annotations

import argparse
import re
import sys
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from scenes.registry import GENERATED_KINDS  # noqa: E402
from sim.eval.runner import read_rows  # noqa: E402
from sim.eval.stats import mcnemar_exact, success_summary  # noqa: E402

# (world, planner) -> success rate the paper reports, random protocol, point mass.
PAPER_SUCCESS = {("sphere_box:120", "baseline"): 0.75, ("sphere_box:120", "ffn"): 0.88,
                 ("sphere_box:120", "rnn"): 0.91, ("sun3d", "baseline"): 0.56, ("sun3d", "ffn"): 0.68,
                 ("bundlefusion_apt0", "baseline"): 0.60, ("bundlefusion_apt0", "ffn"): 0.74}


_FAMILY = re.compile(rf"^({'|'.join(GENERATED_KINDS)}):(\d+):\d+$")


def world_family(world: str) -> str:
    """``sphere_box:120:7`` -> ``sphere_box:120``, ``rooms:12:503`` -> ``rooms:12`` (episodes fly
    successive seeds of a generated kind); scans and files unchanged."""
    return _FAMILY.sub(r"\1:\2", world)


def _fmt(x: float, nd: int = 2) -> str:
    return "–" if x != x else f"{x:.{nd}f}"


def _runs(csvs: list[Path]):
    """(rows, summary, first row, "rate [lo, hi]") of every CSV that has rows."""
    for path in csvs:
        rows = read_rows(path)
        if rows:
            s = success_summary(rows)
            lo, hi = s["success_ci95"]
            yield rows, s, rows[0], f"{s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}]"


def table(csvs: list[Path]) -> str:
    lines = ["| world | planner | dynamics | episodes | success [95% CI] | paper | collision | timeout "
             "| length (m) | time (s) | query (ms) |", "|" + "---|" * 11]
    for _, s, r0, rate in _runs(csvs):
        world = world_label(r0)
        paper = PAPER_SUCCESS.get((world, r0["planner"])) if r0["dynamics"] == "pointmass" else None
        lines.append(f"| {world} | {r0['planner']} | {r0['dynamics']} | {s['episodes']} | {rate} | "
                     f"{_fmt(paper) if paper else '–'} | {s['outcomes']['collision']} | "
                     f"{s['outcomes']['timeout']} | "
                     f"{_fmt(s['success_path_length_m'])} | {_fmt(s['success_sim_time_s'])} | "
                     f"{_fmt(s['query_ms_mean'], 3)} |")
    return "\n".join(lines) + "\n"


def planner_memory_mb(planner: str, row: dict) -> float:
    """MB ``planner`` holds after a reset in the world and towards the goal of evaluation ``row``."""
    from planner.registry import make_planner
    from scenes.scene import load_scene

    p = make_planner(planner)
    p.reset(load_scene(row["world"]), np.array([float(row[k]) for k in ("goal_x", "goal_y", "goal_z")]))
    return p.memory_bytes() / 1e6


def compare(csvs: list[Path]) -> str:
    lines = ["| world | planner | episodes | success [95% CI] | length (m) | time (s) | query per step (ms) "
             "| slowest query (ms) | memory (MB) |", "|" + "---|" * 9]
    for rows, s, r0, rate in _runs(csvs):
        slowest = [float(r["query_ms_max"]) for r in rows if r.get("query_ms_max")]
        lines.append(f"| {world_label(r0)} | {r0['planner']} | {s['episodes']} | {rate} | "
                     f"{_fmt(s['success_path_length_m'])} | {_fmt(s['success_sim_time_s'])} | "
                     f"{_fmt(s['query_ms_mean'], 3)} | "
                     f"{_fmt(float(np.mean(slowest)) if slowest else float('nan'), 1)} | "
                     f"{planner_memory_mb(r0['planner'], r0):.2f} |")
    return "\n".join(lines) + "\n"


def world_label(row: dict) -> str:
    """``world_family`` plus the ray noise when there is any: runs at other noise never pair."""
    noise = float(row["noise_std"])   # read_rows fills it for files older than the column
    return world_family(row["world"]) + (f" (noise {noise:g})" if noise else "")


class SweepAxis(NamedTuple):
    """How a sweep reads its x value and series name off a CSV's first row, its axis labels, and
    what each point is paired with: ``"ref"`` the reference planner at the same x (other x are
    other worlds), ``"lowest"`` the series' own lowest-x point (same episodes, other setting)."""

    x: Callable[[dict], float]
    series: Callable[[dict], str]
    xlabel: str
    ylabel: str
    paired_with: str


SWEEPS = {
    "density": SweepAxis(lambda r: int(re.match(r"^\w+:(\d+)", r["world"]).group(1)),
                         lambda r: f"{r['planner']} ({r['world'].split(':')[0]})",
                         "obstacles in the 10 × 10 × 10 m world", "success rate (fixed start/goal)", "ref"),
    "noise": SweepAxis(lambda r: float(r["noise_std"]),
                       lambda r: f"{r['planner']} ({world_family(r['world'])}, {r['dynamics']})",
                       "ray noise σ (reading d · (1 + N(0, σ²)))", "success rate", "lowest"),
}


class SweepPoint(NamedTuple):
    x: float
    planner: str
    summary: dict
    episodes: dict[int, dict]


def sweep_series(csvs: list[Path], axis: SweepAxis) -> dict[str, list[SweepPoint]]:
    """series -> its points sorted by x; one CSV is one point."""
    series: dict[str, list] = defaultdict(list)
    for path in csvs:
        rows = read_rows(path)
        if rows:
            pt = SweepPoint(axis.x(rows[0]), rows[0]["planner"], success_summary(rows),
                            {int(r["episode"]): r for r in rows})
            series[axis.series(rows[0])].append(pt)
    return {k: sorted(v, key=lambda t: t.x) for k, v in series.items()}


def _paired_cells(point: dict, other: dict | None) -> str:
    """Episodes in common, only-here / only-there successes and McNemar p against ``other``."""
    if other is None:
        return "– | – | –"
    common = [i for i in sorted(point) if i in other and point[i]["world"] == other[i]["world"]]
    ok = [(point[i]["outcome"] == "success", other[i]["outcome"] == "success") for i in common]
    b, c = sum(x and not y for x, y in ok), sum(y and not x for x, y in ok)
    return f"{len(common)} | +{b} / −{c} | {mcnemar_exact(b, c):.3g}"


def _partner(series: dict[str, list[SweepPoint]], name: str, pt: SweepPoint, axis: SweepAxis,
             ref: str) -> SweepPoint | None:
    if axis.paired_with == "lowest":
        first = series[name][0]
        return None if first is pt else first
    ref_name = _ref_series(name, pt.planner, ref)
    return None if ref_name is None else next((q for q in series.get(ref_name, ()) if q.x == pt.x), None)


def _ref_series(name: str, planner: str, ref: str) -> str | None:
    """The name of the ``ref`` planner's series of the same family as ``name``; None for ref itself."""
    ref_name = name.replace(f"{planner} (", f"{ref} (", 1)
    return None if ref_name == name else ref_name


def _sweep_row(name: str, q: SweepPoint, other: SweepPoint | None) -> str:
    s = q.summary
    lo, hi = s["success_ci95"]
    return (f"| {name} | {q.x:g} | {s['episodes']} | {s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] | "
            f"{_paired_cells(q.episodes, other and other.episodes)} |")


def _by_x(pts: list[SweepPoint]) -> dict[tuple[float, int], dict]:
    """Every point's episodes keyed (x, episode index)."""
    return {(q.x, i): r for q in pts for i, r in q.episodes.items()}


def _pooled(pts: list[SweepPoint]) -> dict:
    return success_summary(list(_by_x(pts).values()))


def pooled_rows(series: dict[str, list[SweepPoint]], ref: str) -> list[str]:
    """Markdown rows, one per series: every point's episodes pooled (the overall success rate the
    paper prints in Fig. 9's legend), paired with the ``ref`` planner's series of the same family
    over the (x, episode) pairs both flew."""
    rows = []
    for name, pts in series.items():
        s = _pooled(pts)
        lo, hi = s["success_ci95"]
        ref_name = _ref_series(name, pts[0].planner, ref)
        other = _by_x(series[ref_name]) if ref_name in series else None
        rows.append(f"| {name} | {len(pts)} | {s['episodes']} | {s['success_rate']:.3f} "
                    f"[{lo:.3f}, {hi:.3f}] | {_paired_cells(_by_x(pts), other)} |")
    return rows


def sweep_plot(csvs: list[Path], out: Path, kind: str, ref: str = "baseline") -> None:
    """Success against the sweep's x, one line per series with 95% intervals (the legend gives its
    pooled rate); ``out``.md beside it tabulates the points, each paired as
    ``SweepAxis.paired_with`` says, then each series pooled over its points (``pooled_rows``)."""
    axis = SWEEPS[kind]
    series = sweep_series(csvs, axis)
    against = f"{ref} at the same {kind}" if axis.paired_with == "ref" else f"the lowest {kind}"
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    md = [f"| series | {kind} | episodes | success [95% CI] | paired with {against}: episodes | "
          "only here / only there | McNemar p |", "|---|---|---|---|---|---|---|"]
    for name, pts in series.items():
        rate = [q.summary["success_rate"] for q in pts]
        # clipped at 0: at a rate of 1 (or 0) the Wilson bound can land an ulp inside the rate
        lo = [max(0.0, q.summary["success_rate"] - q.summary["success_ci95"][0]) for q in pts]
        hi = [max(0.0, q.summary["success_ci95"][1] - q.summary["success_rate"]) for q in pts]
        ax.errorbar([q.x for q in pts], rate, yerr=[lo, hi], marker="o", capsize=3,
                    label=f"{name}: {_pooled(pts)['success_rate']:.2f}")
        md += [_sweep_row(name, q, _partner(series, name, q, axis, ref)) for q in pts]
    md += ["", f"Pooled over every {kind} of the series (paired with {ref}'s series over the "
           f"({kind}, episode) pairs both flew):", "",
           f"| series | {kind} points | episodes | success [95% CI] | paired episodes | "
           "only here / only there | McNemar p |", "|---|---|---|---|---|---|---|", *pooled_rows(series, ref)]
    ax.set_xlabel(axis.xlabel)
    ax.set_ylabel(axis.ylabel)
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    out.with_suffix(".md").write_text("\n".join(md) + "\n")


def _paired_key(row: dict) -> tuple:
    return (world_label(row), row["dynamics"], row["protocol"], row["seed"])


def paired(csvs: list[Path], ref: str) -> str:
    """Markdown table: each CSV's planner against the ``ref`` planner's CSV of the same key."""
    runs = {}
    for path in csvs:
        rows = read_rows(path)
        if rows:
            runs[(_paired_key(rows[0]), rows[0]["planner"])] = {int(r["episode"]): r for r in rows}
    lines = [f"| world | dynamics | planner | vs | paired episodes | success | {ref} success | "
             f"only planner | only {ref} | McNemar p |", "|" + "---|" * 10]
    for (key, planner), eps in sorted(runs.items()):
        base = runs.get((key, ref))
        if planner == ref or base is None:
            continue
        common = [i for i in sorted(eps) if i in base and eps[i]["world"] == base[i]["world"]]
        pairs = [(eps[i]["outcome"] == "success", base[i]["outcome"] == "success") for i in common]
        b = sum(x and not y for x, y in pairs)           # only the planner solved it
        c = sum(y and not x for x, y in pairs)           # only the reference solved it
        lines.append(f"| {key[0]} | {key[1]} | {planner} | {ref} | {len(common)} | "
                     f"{sum(x for x, _ in pairs)} | {sum(y for _, y in pairs)} | {b} | {c} | "
                     f"{mcnemar_exact(b, c):.3g} |")
    return "\n".join(lines) + "\n"


def agree(csvs: list[Path]) -> str:
    """Markdown table: each later CSV's episodes against the first CSV's, episode by episode (the same
    episodes flown by another backend or precision; issue 13 asks that at least 97 of 100 keep the
    loop's outcome in float32 or on a GPU): same outcome, same step count, the largest path-length
    difference (m), and the episodes whose outcome differs."""
    ref = {int(r["episode"]): r for r in read_rows(csvs[0])}
    lines = ["| run | vs | episodes | same outcome | same steps | max path-length difference (m) "
             "| outcome differs in |", "|" + "---|" * 7]
    for path in csvs[1:]:
        rows = [r for r in read_rows(path) if int(r["episode"]) in ref
                and r["world"] == ref[int(r["episode"])]["world"]]
        pairs = [(r, ref[int(r["episode"])]) for r in sorted(rows, key=lambda r: int(r["episode"]))]
        differ = [int(r["episode"]) for r, q in pairs if r["outcome"] != q["outcome"]]
        steps = sum(r["steps"] == q["steps"] for r, q in pairs)
        dlen = max((abs(float(r["path_length_m"]) - float(q["path_length_m"])) for r, q in pairs),
                   default=0.0)
        lines.append(f"| {path.stem} | {csvs[0].stem} | {len(pairs)} | {len(pairs) - len(differ)} | "
                     f"{steps} | {dlen:.4g} | {', '.join(map(str, differ)) or '–'} |")
    return "\n".join(lines) + "\n"


AXES = {"x": 0, "y": 1, "z": 2}


def direction(csvs: list[Path], axis: str) -> str:
    """Markdown table: per CSV, episodes and successes with goal - start < 0 and >= 0 along ``axis``."""
    a = "xyz"[AXES[axis]]
    lines = [f"| world | planner | dynamics | toward -{a}: episodes | success | toward +{a}: episodes | "
             "success |", "|" + "---|" * 7]
    for path in csvs:
        rows = read_rows(path)
        if not rows:
            continue
        halves = ([], [])
        for r in rows:
            halves[float(r[f"goal_{a}"]) >= float(r[f"start_{a}"])].append(r["outcome"] == "success")
        r0 = rows[0]
        lines.append(f"| {world_label(r0)} | {r0['planner']} | {r0['dynamics']} | "
                     + " | ".join(f"{len(h)} | {sum(h)}" for h in halves) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.report", description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("table", "compare", "table2", "paired", "agree", "direction", *SWEEPS))
    ap.add_argument("csv", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--ref", default="baseline", help="reference planner of 'paired' and 'density'")
    ap.add_argument("--axis", choices=tuple(AXES), default="y", help="world axis of 'direction'")
    a = ap.parse_args(argv)
    missing = [p for p in a.csv if not p.is_file()]
    if missing:
        print(f"sim.report: error: no such CSV: {missing[0]}", file=sys.stderr)
        return 2
    if a.kind == "table":
        a.out.write_text(table(a.csv))
    elif a.kind == "compare":
        a.out.write_text(compare(a.csv))
    elif a.kind == "table2":
        from sim.eval.table2 import table2

        a.out.write_text(table2(a.csv, world_label, planner_memory_mb))
    elif a.kind == "paired":
        a.out.write_text(paired(a.csv, a.ref))
    elif a.kind == "agree":
        a.out.write_text(agree(a.csv))
    elif a.kind == "direction":
        a.out.write_text(direction(a.csv, a.axis))
    else:
        sweep_plot(a.csv, a.out, a.kind, a.ref)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
