"""The fidelity study (issue 14): fly rungs x planners on the same episodes, pair every cell with
the paper rung, tabulate and plot.

Files: ``<out>/<rung>/<planner>.csv``, the resumable CSVs of ``sim.eval.runner.evaluate`` (each
row carries the rung's config hash, so a changed rung is refused, not mixed in), then
``<out>/fidelity.md`` (the table) and ``<out>/fidelity.png`` (success against rung).

Each cell is paired with the same planner on the paper rung over the episodes both flew:
``lost`` = solved on the paper rung only, ``gained`` = solved here only, the exact McNemar p of
the two, and the paired difference in success with its 95 % interval (normal approximation
of the mean of per-episode differences). Path length is the mean over successes, minimum
clearance the mean over episodes (ESDF at the body centre), tracking error the median over
episodes of each one's RMS body-to-reference distance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from planner.registry import planner_parameters  # noqa: E402
from sim.config import RunConfig, resolve_config  # noqa: E402
from sim.eval.rungs import PAPER, RUNGS, Rung  # noqa: E402
from sim.eval.runner import evaluate, read_rows  # noqa: E402
from sim.eval.stats import mcnemar_exact, mean_interval, wilson_interval  # noqa: E402


@dataclass(frozen=True)
class Study:
    """What every cell shares: the world, protocol, seed and step budget."""

    world: str
    protocol: str = "random"
    seed: int = 0
    max_steps: int = 2000
    extra: tuple[tuple[str, object], ...] = ()   # further overrides for every cell (--set)


def lever_applies(rung: Rung, planner: str) -> bool:
    """Whether ``planner`` has every planner section ``rung`` overrides (``planner.memory``: the
    learned planners' ray memory); a cell where it does not would repeat another rung's, unflown."""
    sections = planner_parameters(planner)
    return all(k.split(".")[1] in sections for k, _ in rung.overrides if k.startswith("planner."))


def cell_config(study: Study, rung: Rung, planner: str) -> RunConfig:
    """The resolved config of one cell: the study's world and budget, the rung, then ``study.extra``."""
    own = list(rung.overrides)
    base = [("world.spec", study.world), ("world.protocol", study.protocol), ("world.seed", study.seed),
            ("loop.max_steps", study.max_steps), ("planner.name", planner)]
    return resolve_config(base + own + list(study.extra))


def cell_csv(out: Path, rung: Rung, planner: str) -> Path:
    return out / rung.name.replace("+", "_plus_") / f"{planner}.csv"


def run_cells(study: Study, rungs: list[Rung], planners: list[str], runs: int, out: Path,
              jobs: int) -> None:
    """Fly every (rung, planner) cell's episodes 0..runs-1 not yet in its CSV (cells where a lever
    does not apply are skipped). Every cell's config resolves before anything is written, so that
    a bad override leaves no folder behind."""
    cells = [(cell_csv(out, rung, planner), cell_config(study, rung, planner))
             for rung in rungs for planner in planners if lever_applies(rung, planner)]
    for path, cfg in cells:
        path.parent.mkdir(parents=True, exist_ok=True)
        evaluate(cfg, runs, path, jobs)


def _float(rows: list[dict], key: str, stat=np.mean) -> float:
    vals = [float(r[key]) for r in rows if r.get(key) not in (None, "")]
    vals = [v for v in vals if math.isfinite(v)]
    return float(stat(vals)) if vals else float("nan")


def paired_delta(rows: dict[int, dict], ref: dict[int, dict]) -> dict:
    """Success difference ``rows`` - ``ref`` over their common episodes, with McNemar and a 95 % CI."""
    common = sorted(set(rows) & set(ref))
    x = np.array([rows[i]["outcome"] == "success" for i in common], float)
    y = np.array([ref[i]["outcome"] == "success" for i in common], float)
    n = len(common)
    gained, lost = int(((x == 1) & (y == 0)).sum()), int(((x == 0) & (y == 1)).sum())
    mean, half = mean_interval(x - y)
    return {"n": n, "gained": gained, "lost": lost, "delta": mean, "ci95": (mean - half, mean + half),
            "p": mcnemar_exact(gained, lost)}


EPISODE_KEYS = ("start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z")


def paired_files(path: Path, ref_path: Path) -> dict:
    """``paired_delta`` of two cell CSVs (m) from any folders or planners over their common episodes,
    with each side's success rate and collisions there (``rate``, ``collisions``: (this, ref)).
    ValueError if a common episode has another start or goal in the two files."""
    a = {int(r["episode"]): r for r in read_rows(path)}
    b = {int(r["episode"]): r for r in read_rows(ref_path)}
    common = sorted(set(a) & set(b))
    if any(abs(float(a[i][k]) - float(b[i][k])) > 1e-9 for i in common for k in EPISODE_KEYS):
        raise ValueError(f"{path} and {ref_path} fly different episodes")
    out = paired_delta({i: a[i] for i in common}, {i: b[i] for i in common})
    share = [[r[i]["outcome"] for i in common] for r in (a, b)]
    out["rate"] = tuple(o.count("success") / max(len(common), 1) for o in share)
    out["collisions"] = tuple(o.count("collision") for o in share)
    return out


def cell_summary(rows: list[dict], paper_rows: list[dict]) -> dict:
    """One cell's figures (module doc)."""
    n = len(rows)
    count = {o: sum(r["outcome"] == o for r in rows) for o in ("success", "collision", "timeout", "diverged")}
    ok = [r for r in rows if r["outcome"] == "success"]
    return {"n": n, **count, "success_rate": count["success"] / n if n else float("nan"),
            "ci95": wilson_interval(count["success"], n), "path_length_m": _float(ok, "path_length_m"),
            "min_clearance_m": _float(rows, "min_clearance_m"),
            # median: an episode's last step before a collision can command a near-contact repulsion
            # the body never follows (the reference leaps), which would swamp a mean
            "tracking_rms_m": _float(rows, "tracking_rms_m", np.median),
            "paired": paired_delta({int(r["episode"]): r for r in rows},
                                   {int(r["episode"]): r for r in paper_rows})}


def summarise(out: Path, rungs: list[Rung], planners: list[str],
              against: Rung = PAPER) -> dict[tuple[str, str], dict]:
    """(rung, planner) -> ``cell_summary`` of every cell with rows, paired with ``against``'s cell."""
    cells = {}
    for planner in planners:
        ref_rows = read_rows(cell_csv(out, against, planner))
        for rung in rungs:
            rows = read_rows(cell_csv(out, rung, planner))
            if rows:
                cells[(rung.name, planner)] = cell_summary(rows, ref_rows)
    return cells


def tabled_cells(path: Path) -> list[tuple[str, str]]:
    """The (rung, planner) rows of a table ``table`` wrote to ``path`` (none if there is no file),
    in its order; rows of rungs no longer registered are left out."""
    if not path.is_file():
        return []
    rows = [line.split("|") for line in path.read_text().splitlines() if line.startswith("| ")]
    return [(r[1].strip(), r[3].strip()) for r in rows[1:] if len(r) > 4 and r[1].strip() in RUNGS]


def merged_axes(path: Path, rungs: list[Rung], planners: list[str]) -> tuple[list[Rung], list[str]]:
    """The rungs and planners of a table at ``path`` that keeps every row it has (``tabled_cells``)
    and adds this run's: a subset of rungs flown later never drops a row. Rungs and planners in
    the order they first appear (the table's, then this run's)."""
    old = tabled_cells(path)
    names = dict.fromkeys([rung for rung, _ in old] + [r.name for r in rungs])
    return [RUNGS[n] for n in names], list(dict.fromkeys([planner for _, planner in old] + planners))


def _f(x: float, nd: int = 2) -> str:
    return "–" if not math.isfinite(x) else f"{x:.{nd}f}"


def table(cells: dict[tuple[str, str], dict], rungs: list[Rung], planners: list[str],
          against: Rung = PAPER) -> str:
    """The markdown table: one row per cell, rungs in ladder order, each paired with ``against``."""
    lines = ["| rung | change | planner | n | success [95 % CI] | coll. | t/o | "
             f"Δ vs {against.name} [paired 95 % CI] "
             "| lost / gained | McNemar p | path m | min clear. m | tracking RMS m (median) |",
             "|" + "---|" * 13]
    for rung in rungs:
        for planner in planners:
            c = cells.get((rung.name, planner))
            if c is None:
                continue
            p = c["paired"]
            lo, hi = max(c["ci95"][0], 0.0), min(c["ci95"][1], 1.0)
            delta = "–" if rung.name == against.name or not p["n"] else \
                f"{p['delta']:+.2f} [{_f(p['ci95'][0])}, {_f(p['ci95'][1])}] (n={p['n']})"
            lines.append(f"| {rung.name} | {rung.text} | {planner} | {c['n']} | {c['success_rate']:.2f} "
                         f"[{lo:.2f}, {hi:.2f}] | {_collisions(c)} | {c['timeout']} | {delta} | "
                         f"{p['lost']} / {p['gained']} | {p['p']:.3g} | {_f(c['path_length_m'])} | "
                         f"{_f(c['min_clearance_m'], 3)} | {_f(c['tracking_rms_m'], 3)} |")
    return "\n".join(lines) + "\n"


def _collisions(cell: dict) -> str:
    """The table's collision count, with the episodes whose planner state ran away beside it."""
    n = cell["diverged"]
    return f"{cell['collision']}" + (f" (+{n} diverged)" if n else "")


def plot(cells: dict[tuple[str, str], dict], rungs: list[Rung], planners: list[str], out: Path,
         title: str) -> None:
    """Success (95 % Wilson interval) against rung, one colour per planner; lines join the rungs of
    one ladder (dynamics, sensing; levers are alternatives, unjoined), dotted lines separate them."""
    fig, ax = plt.subplots(figsize=(max(6.0, 0.7 * len(rungs) + 2), 4.2))
    breaks = [i for i in range(1, len(rungs)) if rungs[i].ladder != rungs[i - 1].ladder]
    for k, planner in enumerate(planners):
        labelled = False
        for lo, hi in zip([0] + breaks, breaks + [len(rungs)], strict=True):
            xs = [i for i in range(lo, hi) if (rungs[i].name, planner) in cells]
            if not xs:
                continue
            cs = [cells[(rungs[i].name, planner)] for i in xs]
            y = np.array([c["success_rate"] for c in cs])
            err = np.clip([[c["success_rate"] - c["ci95"][0] for c in cs],
                           [c["ci95"][1] - c["success_rate"] for c in cs]], 0.0, None)
            ax.errorbar(np.array(xs) + 0.08 * (k - len(planners) / 2), y, yerr=err, marker="o", capsize=3,
                        color=f"C{k}", label=None if labelled else planner,
                        linestyle="none" if rungs[lo].ladder == "lever" else "-")  # levers: no sequence
            labelled = True
    for b in breaks:
        ax.axvline(b - 0.5, color="0.6", linestyle=":", linewidth=1)
    ax.set_xticks(range(len(rungs)), [r.name for r in rungs], rotation=35, ha="right")
    ax.set_ylabel("success rate")
    ax.set_ylim(0.0, 1.05)
    ax.grid(alpha=0.3)
    ax.set_title(title)
    ax.legend(fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=130)
    plt.close(fig)
