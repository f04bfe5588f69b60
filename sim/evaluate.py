"""``python -m sim.evaluate``: N episodes on the paper's protocols, in parallel, to a resumable CSV.

One CSV row per episode, appended and flushed as each finishes, so a killed run loses nothing that
was written; re-running skips the episodes already in the file. Episode ``i`` is the same world and
start/goal for every planner (see ``sim.episodes``), so planners compare on identical runs.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import multiprocessing as mp
import os
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from tqdm import tqdm

from planner.registry import planner_identity
from sim.config import RunConfig, add_run_arguments, config_from_args
from sim.episodes import make_episode
from sim.loop import EpisodeConfig, Outcome
from sim.run import fly, resolve_planner, result_record
from sim.sensing.rays import SensorConfig

COLUMNS = ("world", "planner", "weights", "dynamics", "protocol", "seed", "noise_std", "n_rays", "max_steps",
           "episode",
           "start_x", "start_y", "start_z", "goal_x", "goal_y", "goal_z", "outcome", "steps", "sim_time_s",
           "path_length_m", "min_clearance_m", "query_ms_mean", "query_ms_p95", "query_ms_max", "wall_s")
# must match to resume into a file; "weights" (planner_identity) is "" for planners without weights
# and in files written before the column existed
IDENTITY = ("planner", "weights", "dynamics", "protocol", "seed", "noise_std", "n_rays", "max_steps")
# settings that change outcomes; a file written before their columns existed ran with these defaults
SETTING_DEFAULTS = {"weights": "", "noise_std": str(SensorConfig().noise_std),
                    "n_rays": str(SensorConfig().n_rays), "max_steps": str(EpisodeConfig().max_steps)}


def run_one(cfg: RunConfig, index: int) -> dict:
    """Fly episode ``index`` without a log; the CSV row."""
    t0 = time.perf_counter()
    cfg = replace(cfg, episode=index)
    episode = make_episode(cfg.world, cfg.protocol, cfg.seed, index, cfg.data_dir)
    rec = result_record(cfg, episode, fly(cfg, episode))
    row = {k: rec[k] for k in COLUMNS if k in rec}
    row |= dict(zip(("start_x", "start_y", "start_z"), rec["start"], strict=True))
    row |= dict(zip(("goal_x", "goal_y", "goal_z"), rec["goal"], strict=True))
    return row | {"wall_s": round(time.perf_counter() - t0, 3)}


def _worker(job: tuple[RunConfig, int]) -> dict:
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    return run_one(*job)


def read_rows(path: Path) -> list[dict]:
    """Complete rows of an evaluation CSV; a torn last line (killed mid-write) is dropped.

    A complete row ends with its line terminator: a tear inside the last field (``wall_s``) still
    has every column, so the unterminated tail is cut before parsing.
    """
    if not path.exists():
        return []
    with path.open(newline="") as f:
        text = f.read()
    if not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = csv.DictReader(io.StringIO(text, newline=""))
    return [{**r, **{k: v for k, v in SETTING_DEFAULTS.items() if not r.get(k)}}
            for r in rows if None not in r.values() and r.get("wall_s")]


def _check_identity(rows: list[dict], cfg: RunConfig, path: Path) -> None:
    want = {"planner": cfg.planner, "weights": planner_identity(cfg.planner), "dynamics": cfg.dynamics,
            "protocol": cfg.protocol, "seed": str(cfg.seed), "noise_std": str(cfg.sensor.noise_std),
            "n_rays": str(cfg.sensor.n_rays), "max_steps": str(cfg.loop.max_steps)}
    for r in rows:
        got = {k: r.get(k) or SETTING_DEFAULTS.get(k, "") for k in IDENTITY}
        if got != want:
            raise ValueError(f"{path} holds rows of another run ({got}, this run: {want}); use another --out")


def _rewrite_clean(path: Path, rows: list[dict]) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(centre - half), float(centre + half))


def summarise(rows: list[dict]) -> dict:
    """Success rate with its 95% interval, outcome counts, and mean length/time of successes."""
    n = len(rows)
    counts = {o.value: sum(r["outcome"] == o.value for r in rows) for o in Outcome}
    ok = [r for r in rows if r["outcome"] == Outcome.SUCCESS.value]
    lo, hi = wilson_interval(counts["success"], n)
    mean = lambda key, rs: float(np.mean([float(r[key]) for r in rs])) if rs else float("nan")  # noqa: E731
    return {"episodes": n, "success_rate": counts["success"] / n if n else float("nan"),
            "success_ci95": [lo, hi], "outcomes": counts,
            "success_path_length_m": mean("path_length_m", ok), "success_sim_time_s": mean("sim_time_s", ok),
            "query_ms_mean": mean("query_ms_mean", rows)}


def evaluate(cfg: RunConfig, runs: int, out: Path, jobs: int) -> dict:
    rows = read_rows(out)
    _check_identity(rows, cfg, out)
    _rewrite_clean(out, rows)
    done = {int(r["episode"]) for r in rows}
    todo = [(cfg, i) for i in range(runs) if i not in done]
    ctx = mp.get_context("spawn")
    with out.open("a", newline="") as f, ctx.Pool(max(jobs, 1)) as pool:
        writer = csv.DictWriter(f, COLUMNS)
        for row in tqdm(pool.imap_unordered(_worker, todo), total=len(todo), initial=0,
                        desc=f"{cfg.planner}/{cfg.dynamics} {cfg.world}", unit="ep"):
            writer.writerow(row)
            f.flush()
            os.fsync(f.fileno())
            rows.append({k: str(v) for k, v in row.items()})
    return summarise([r for r in rows if int(r["episode"]) < runs])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim.evaluate", description=__doc__.splitlines()[0])
    add_run_arguments(ap, single=False)
    ap.add_argument("--runs", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--out", type=Path, required=True, help="CSV file (appended, resumable)")
    args = ap.parse_args(argv)
    try:
        cfg = resolve_planner(config_from_args(args))
        args.out.parent.mkdir(parents=True, exist_ok=True)
        summary = evaluate(cfg, args.runs, args.out, args.jobs)
    except (ValueError, KeyError, FileNotFoundError) as e:
        print(f"sim.evaluate: error: {e}", file=sys.stderr)
        return 2
    lo, hi = summary["success_ci95"]
    print(f"{cfg.planner}/{cfg.dynamics} on {cfg.world} ({cfg.protocol}): success "
          f"{summary['success_rate']:.3f} [{lo:.3f}, {hi:.3f}] over {summary['episodes']} episodes; "
          f"{summary['outcomes']}")
    print(json.dumps({"world": cfg.world, "planner": cfg.planner, "dynamics": cfg.dynamics,
                      "protocol": cfg.protocol, "seed": cfg.seed, **summary}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
