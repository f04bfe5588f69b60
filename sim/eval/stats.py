"""Statistics of evaluation rows: success rates with Wilson intervals, the exact McNemar test."""

from __future__ import annotations

import math

import numpy as np

from sim.loop import Outcome


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (float(centre - half), float(centre + half))


def mean_interval(d: np.ndarray, z: float = 1.96) -> tuple[float, float]:
    """Mean of the paired samples ``d`` (n,) and the half-width of its 95 % normal-approximation
    interval, ``z s / sqrt(n)`` with the sample standard deviation ``s`` (NaN below two samples)."""
    n = len(d)
    mean = float(np.mean(d)) if n else float("nan")
    half = z * float(np.std(d, ddof=1)) / math.sqrt(n) if n > 1 else float("nan")
    return mean, half


def _mean(key: str, rows: list[dict]) -> float:
    return float(np.mean([float(r[key]) for r in rows])) if rows else float("nan")


def success_summary(rows: list[dict]) -> dict:
    """Success rate with its 95% interval, outcome counts, and mean length/time of successes."""
    n = len(rows)
    counts = {o.value: sum(r["outcome"] == o.value for r in rows) for o in Outcome}
    ok = [r for r in rows if r["outcome"] == Outcome.SUCCESS.value]
    lo, hi = wilson_interval(counts["success"], n)
    return {"episodes": n, "success_rate": counts["success"] / n if n else float("nan"),
            "success_ci95": [lo, hi], "outcomes": counts,
            "success_path_length_m": _mean("path_length_m", ok),
            "success_sim_time_s": _mean("sim_time_s", ok),
            "query_ms_mean": _mean("query_ms_mean", rows)}


def mcnemar_exact(b: int, c: int) -> float:
    """Exact two-sided McNemar p-value for ``b`` and ``c`` discordant pairs (binomial, p = 1/2)."""
    n = b + c
    if n == 0:
        return 1.0
    tail = sum(math.comb(n, i) for i in range(min(b, c) + 1)) / 2.0 ** n
    return min(1.0, 2.0 * tail)
