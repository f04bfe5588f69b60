"""The paper's Table II from evaluation CSVs, computed as the paper computes it (``sim.report table2``).

Meijer et al., Table II (``../shared/paper/tables.md``): 100 runs per world, random protocol. Success is
over all of a planner's runs; length, TTA (time to the full answer) and QT (query time) are means
over the episodes that *every* planner of that world solved; memory is what the planner holds.

- A reactive planner (baseline, sFFN, FFN, RNN) answers every step: QT is its mean query per step
  (``query_ms_mean``) and TTA the planning time of the whole flight, QT x steps (the paper's baseline:
  169 ms = 0.4 ms x ~420 steps).
- A map-based planner (``planner.mapbased.MAP_PLANNERS``: CHOMP, RRT*) answers once: TTA = QT = its
  planning call, the episode's slowest query (``query_ms_max``).

Each cell is ours with the paper's value in brackets. Times are of the machine that flew the CSVs,
single thread; the paper's are an AMD EPYC 7742 thread and an RTX 2080 Ti (its networks).
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from planner.mapbased import MAP_PLANNERS
from sim.eval.runner import read_rows

# (world, planner) -> (success, length m, TTA ms, QT ms, memory MB): Table II of the paper, quoted for
# comparison only (the paper's CHOMP is CHMP40; its RRT* ran with a 0.1 s budget).
PAPER_TABLE2 = {
    ("sphere_box:120", "chomp"): (0.78, 7.67, 113, 113, 3.9), ("sphere_box:120", "rrt_star"): (0.98, 7.54, 100, 100, 3.9),
    ("sphere_box:120", "baseline"): (0.75, 7.22, 169, 0.4, 0.1), ("sphere_box:120", "sffn"): (0.86, 7.21, 893, 2.6, 3.4),
    ("sphere_box:120", "ffn"): (0.88, 7.13, 939, 2.8, 7.8), ("sphere_box:120", "rnn"): (0.91, 7.17, 1900, 5.7, 9.9),
    ("sun3d", "chomp"): (0.65, 6.08, 279, 279, 159), ("sun3d", "rrt_star"): (0.95, 5.67, 100, 100, 165),
    ("sun3d", "baseline"): (0.56, 5.64, 153, 0.5, 0.1), ("sun3d", "sffn"): (0.69, 5.56, 718, 2.6, 3.4),
    ("sun3d", "ffn"): (0.68, 5.54, 760, 2.8, 7.8), ("sun3d", "rnn"): (0.68, 5.55, 1540, 5.6, 9.9),
    ("bundlefusion_apt0", "chomp"): (0.36, 4.08, 178, 178, 82), ("bundlefusion_apt0", "rrt_star"): (1.00, 3.75, 100, 100, 90),
    ("bundlefusion_apt0", "baseline"): (0.60, 3.63, 81, 0.5, 0.1), ("bundlefusion_apt0", "sffn"): (0.74, 3.64, 445, 2.6, 3.4),
    ("bundlefusion_apt0", "ffn"): (0.74, 3.64, 485, 2.8, 7.8), ("bundlefusion_apt0", "rnn"): (0.72, 3.64, 1011, 5.9, 9.9),
}


def answer_times_ms(planner: str, row: dict) -> tuple[float, float]:
    """(TTA, QT) in ms of one episode row (module doc)."""
    if planner in MAP_PLANNERS:
        plan = float(row["query_ms_max"])
        return plan, plan
    qt = float(row["query_ms_mean"])
    return qt * int(row["steps"]), qt


def _runs_by_world(csvs: list[Path], label) -> dict[str, dict[str, dict[int, dict]]]:
    """world label -> planner -> episode -> row (one CSV per world and planner)."""
    out: dict[str, dict[str, dict[int, dict]]] = defaultdict(dict)
    for path in csvs:
        rows = read_rows(path)
        if rows:
            out[label(rows[0])][rows[0]["planner"]] = {int(r["episode"]): r for r in rows}
    return out


def _cell(ours: float, paper: float | None, nd: int) -> str:
    """``ours [paper]``, both to ``nd`` decimals; "–" for no value."""
    ours_s = "–" if ours != ours else f"{ours:.{nd}f}"
    return ours_s if paper is None else f"{ours_s} [{paper:.{nd}f}]"


def table2(csvs: list[Path], label, memory_mb) -> str:
    """Markdown Table II: one block per world, one row per planner; ``label(row)`` names a row's
    world, ``memory_mb(planner, row)`` the MB the planner holds in it."""
    lines = ["| world | planner | needs map | success | length (m) | TTA (ms) | QT (ms) | memory (MB) |",
             "|" + "---|" * 8]
    notes = []
    for world, planners in _runs_by_world(csvs, label).items():
        episodes = set.intersection(*(set(eps) for eps in planners.values()))
        common = sorted(e for e in episodes if all(p[e]["outcome"] == "success" for p in planners.values()))
        notes.append(f"{world}: {len(common)} of {len(episodes)} common episodes solved by all of "
                     f"{', '.join(planners)}")
        for name, eps in planners.items():
            paper = PAPER_TABLE2.get((world, name), (None,) * 5)
            success = np.mean([r["outcome"] == "success" for r in eps.values()])
            times = np.array([answer_times_ms(name, eps[e]) for e in common]).reshape(-1, 2)
            length = np.mean([float(eps[e]["path_length_m"]) for e in common]) if common else float("nan")
            tta, qt = times.mean(0) if common else (float("nan"), float("nan"))
            row0 = next(iter(eps.values()))
            lines.append(f"| {world} | {name} | {'yes' if name in MAP_PLANNERS else 'no'} | "
                         f"{_cell(success, paper[0], 2)} | {_cell(length, paper[1], 2)} | "
                         f"{_cell(tta, paper[2], 0)} | {_cell(qt, paper[3], 1)} | "
                         f"{_cell(memory_mb(name, row0), paper[4], 1)} |")
    return "\n".join(lines) + "\n\n" + "\n".join(f"- {n}" for n in notes) + "\n"
