"""``python -m sim.report``: tables and figures from evaluation CSVs, beside the paper's numbers.

- ``table CSV... --out F.md``: success rate (95% Wilson interval), outcomes, mean path length and
  time of successful runs and query time per CSV, with the paper's success rate where it reports one.
- ``density CSV... --out F.png``: success rate against obstacle count (fixed protocol), one line
  per planner, with 95% intervals; a markdown table is written next to the figure.
- ``paired CSV... --ref baseline --out F.md``: every planner against the reference planner on the
  same episodes (same world, protocol and seed): the episodes only one of them solved, and the exact
  two-sided McNemar p-value of the difference. Paired episodes separate planners that overlapping
  per-planner intervals cannot.
- ``direction CSV... --axis y --out F.md``: success split by the direction of travel, the sign of
  (goal - start) along one world axis. In a small scan the random protocol's pairs (>= 3 m apart, no
  line of sight) fall at the two ends of the room, so its episodes are mostly one route flown both
  ways, and a trap on one way shows as one half failing.

Paper numbers (Meijer et al., Table I / text) are quoted for comparison only; nothing is fitted to
them.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from collections import defaultdict
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sim.evaluate import read_rows, summarise  # noqa: E402

# (world, planner) -> success rate the paper reports, random protocol, point mass.
PAPER_SUCCESS = {("sphere_box:120", "baseline"): 0.75, ("sphere_box:120", "ffn"): 0.88,
                 ("sphere_box:120", "rnn"): 0.91, ("sun3d", "baseline"): 0.56, ("sun3d", "ffn"): 0.68,
                 ("bundlefusion_apt0", "baseline"): 0.60, ("bundlefusion_apt0", "ffn"): 0.74}


def world_family(world: str) -> str:
    """``sphere_box:120:7`` -> ``sphere_box:120`` (episodes fly successive seeds); scans unchanged."""
    return re.sub(r"^(sphere_box|planes):(\d+):\d+$", r"\1:\2", world)


def _fmt(x: float, nd: int = 2) -> str:
    return "–" if x != x else f"{x:.{nd}f}"


def table(csvs: list[Path]) -> str:
    lines = ["| world | planner | dynamics | episodes | success [95% CI] | paper | collision | timeout "
             "| length (m) | time (s) | query (ms) |", "|" + "---|" * 11]
    for path in csvs:
        rows = read_rows(path)
        if not rows:
            continue
        s, r0 = summarise(rows), rows[0]
        world = world_family(r0["world"])
        paper = PAPER_SUCCESS.get((world, r0["planner"])) if r0["dynamics"] == "pointmass" else None
        lo, hi = s["success_ci95"]
        lines.append(f"| {world} | {r0['planner']} | {r0['dynamics']} | {s['episodes']} | "
                     f"{s['success_rate']:.2f} [{lo:.2f}, {hi:.2f}] | {_fmt(paper) if paper else '–'} | "
                     f"{s['outcomes']['collision']} | {s['outcomes']['timeout']} | "
                     f"{_fmt(s['success_path_length_m'])} | {_fmt(s['success_sim_time_s'])} | "
                     f"{_fmt(s['query_ms_mean'], 3)} |")
    return "\n".join(lines) + "\n"


def density_series(csvs: list[Path]) -> dict[str, list[tuple[int, dict]]]:
    """planner -> [(obstacle count, summary)] sorted by count."""
    series: dict[str, list] = defaultdict(list)
    for path in csvs:
        rows = read_rows(path)
        if rows:
            n = int(re.match(r"^\w+:(\d+)", rows[0]["world"]).group(1))
            series[f"{rows[0]['planner']} ({rows[0]['world'].split(':')[0]})"].append((n, summarise(rows)))
    return {k: sorted(v, key=lambda t: t[0]) for k, v in series.items()}


def density_plot(csvs: list[Path], out: Path) -> None:
    series = density_series(csvs)
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    md = ["| planner | obstacles | episodes | success [95% CI] |", "|---|---|---|---|"]
    for name, pts in series.items():
        ns = [n for n, _ in pts]
        rate = [s["success_rate"] for _, s in pts]
        lo = [s["success_rate"] - s["success_ci95"][0] for _, s in pts]
        hi = [s["success_ci95"][1] - s["success_rate"] for _, s in pts]
        ax.errorbar(ns, rate, yerr=[lo, hi], marker="o", capsize=3, label=name)
        md += [f"| {name} | {n} | {s['episodes']} | {s['success_rate']:.2f} [{s['success_ci95'][0]:.2f}, "
               f"{s['success_ci95'][1]:.2f}] |" for n, s in pts]
    ax.set_xlabel("obstacles in the 10 × 10 × 10 m world")
    ax.set_ylabel("success rate (fixed start/goal)")
    ax.set_ylim(0, 1.02)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    out.with_suffix(".md").write_text("\n".join(md) + "\n")


def mcnemar_exact(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value for ``b`` and ``c`` discordant pairs (binomial, p = 1/2)."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)


def _paired_key(row: dict) -> tuple:
    return (world_family(row["world"]), row["dynamics"], row["protocol"], row["seed"])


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
        lines.append(f"| {world_family(r0['world'])} | {r0['planner']} | {r0['dynamics']} | "
                     + " | ".join(f"{len(h)} | {sum(h)}" for h in halves) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.report", description=__doc__.splitlines()[0])
    ap.add_argument("kind", choices=("table", "density", "paired", "direction"))
    ap.add_argument("csv", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--ref", default="baseline", help="reference planner of 'paired'")
    ap.add_argument("--axis", choices=tuple(AXES), default="y", help="world axis of 'direction'")
    a = ap.parse_args(argv)
    missing = [p for p in a.csv if not p.is_file()]
    if missing:
        print(f"sim.report: error: no such CSV: {missing[0]}", file=sys.stderr)
        return 2
    if a.kind == "table":
        a.out.write_text(table(a.csv))
    elif a.kind == "paired":
        a.out.write_text(paired(a.csv, a.ref))
    elif a.kind == "direction":
        a.out.write_text(direction(a.csv, a.axis))
    else:
        density_plot(a.csv, a.out)
    print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
